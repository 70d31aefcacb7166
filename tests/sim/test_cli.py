"""The ldmsim command line as a user runs it."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.cli import main
from tests.conftest import ROOT, S_CURVE_NET


def test_map_show_writes_a_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "map.png"
    assert main(["map", "show", str(S_CURVE_NET), "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in capsys.readouterr().out


def test_bad_net_is_one_line_of_error_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "broken.net.xml"
    bad.write_text("not xml at all")
    assert main(["map", "show", str(bad), "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ldmsim: error: ") and "broken.net.xml" in err
    assert "Traceback" not in err


def test_map_build_of_a_folder_without_map_toml(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["map", "build", str(tmp_path)]) == 2
    assert "map.toml: file not found" in capsys.readouterr().err


def test_version_and_a_help_line_for_every_option(capsys: pytest.CaptureFixture[str]) -> None:
    import argparse
    from importlib.metadata import version

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == f"ldmsim {version('ldmsim')}"  # then its parts': SUMO's may mix
    parts = dict(line.split(None, 1) for line in lines[1:])
    assert parts["python"].count(".") == 2
    assert parts["libsumo"] == version("libsumo") and parts["sumolib"] == version("sumolib")
    assert parts["netconvert"][0].isdigit() and parts["numpy"] == version("numpy")
    from sim.cli import build_parser

    def walk(parser: argparse.ArgumentParser, where: str) -> None:
        for action in parser._actions:  # argparse has no public walk
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, f"{where} {name}")
            elif not isinstance(action, argparse._HelpAction):
                assert action.help, f"{where}: {action.dest} has no help"

    walk(build_parser(), "ldmsim")


def test_check_takes_files_and_writes_junit_that_ci_tools_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from junitparser import Error, Failure, JUnitXml

    good = (ROOT / "scenarios" / "smoke" / "s_curve_midlane_lqr.toml").read_text()
    good = good.replace('map = "../../maps', f'map = "{ROOT}/maps')
    (tmp_path / "a.toml").write_text(good)
    (tmp_path / "b.toml").write_text(
        good.replace('rms_tracking_error_m = "<= 0.05"', 'rms_tracking_error_m = "<= 1e-9"')
    )
    (tmp_path / "c.toml").write_text(good.replace("[route]", "[route]\nstart = 2590.0"))
    junit = tmp_path / "out" / "check.xml"
    files = [str(tmp_path / n) for n in ("a.toml", "b.toml", "c.toml")]
    assert main(["check", *files, "--junit", str(junit)]) == 1
    xml = JUnitXml.fromfile(str(junit))
    assert len(list(xml)) == 3  # a suite per scenario file
    assert all(s.name == "s_curve_midlane_lqr" for s in xml)
    cases = [(s.name, c.name, c.result) for s in xml for c in s]
    # four bounds and the run each (completed: passed), and the run that raised
    assert len(cases) == 5 + 5 + 1
    broken = [(n, r[0]) for _, n, r in cases if r and isinstance(r[0], Failure)]
    assert [n for n, _ in broken] == ["rms_tracking_error_m <= 1e-09"]
    assert "breaks <= 1e-09" in broken[0][1].message
    assert sum(1 for _, _, r in cases if r and isinstance(r[0], Error)) == 1
    assert xml.tests == 11 and xml.failures == 1 and xml.errors == 1
    assert main(["check", str(tmp_path / "nope.toml")]) == 2
    assert "no such scenario file or folder" in capsys.readouterr().err


def test_run_folders_are_refused_or_replaced_whole(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scen = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"
    out = tmp_path / "run"
    assert main(["run", str(scen), "-o", str(out)]) == 0
    (out / "curve2.png").write_bytes(b"an old figure")
    assert main(["run", str(scen), "-o", str(out)]) == 2
    assert "holds a run already; use --force" in capsys.readouterr().err
    assert main(["run", str(scen), "-o", str(out), "--force"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "metrics.json",
        "scenario.json",
        "timeseries.parquet",
    ]  # the old figure went with the old run
    (tmp_path / "file").write_text("x")
    assert main(["run", str(scen), "-o", str(tmp_path / "file")]) == 2
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    assert main(["run", str(scen), "-o", str(other), "--force"]) == 2
    assert (other / "notes.txt").read_text() == "keep me"
    assert not list(tmp_path.glob(".run.*")) and not list(tmp_path.glob(".mine.*"))
    # a run folder that holds the scenario being run: --force deleted the scenario with it
    inside = out / "s.toml"
    inside.write_text(scen.read_text().replace("../../maps", str(ROOT / "maps")))
    capsys.readouterr()
    assert main(["run", str(inside), "-o", str(out), "--force"]) == 2
    assert "holds" in capsys.readouterr().err and inside.is_file()


def test_ctrl_c_inside_compiled_code_is_an_interrupt_and_other_system_errors_are_bugs(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import sim.cli as cli

    def interrupted(args: object) -> int:  # what numba hands back after a SIGINT
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("CPUDispatcher(...) returned a result with an exception set") from exc

    def broken(args: object) -> int:
        raise SystemError("something else")

    monkeypatch.setattr(cli.runs, "_plot", interrupted)
    assert cli.main(["plot", "nowhere"]) == 130
    assert capsys.readouterr().err.strip() == "ldmsim: interrupted"
    monkeypatch.setattr(cli.runs, "_plot", broken)
    assert cli.main(["plot", "nowhere"]) == 3
    assert "internal error: SystemError" in capsys.readouterr().err


def test_a_run_that_must_compile_the_kernels_first_says_so_unless_quiet(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from planner import jit
    from sim.cli import main

    monkeypatch.setattr(jit, "kernels_cached", lambda: False)
    monkeypatch.setenv("LDMSIM_JIT", "compiled")  # the foreground compile's notice
    smoke = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"
    assert main(["run", str(smoke), "-o", str(tmp_path / "a")]) == 0
    assert "compiling the simulation kernels" in capsys.readouterr().err
    assert main(["-q", "run", str(smoke), "-o", str(tmp_path / "b")]) == 0
    assert "compiling" not in capsys.readouterr().err
    # the auto tier on a machine without them: interpreted, and the log of the compile
    monkeypatch.setenv("LDMSIM_JIT", "auto")
    monkeypatch.setattr(jit, "kernel_folder", lambda: tmp_path / "kernels")
    monkeypatch.setattr(jit, "start_background", lambda folder: folder / jit.LOG)
    jit.use("interpreted")
    assert main(["run", str(smoke), "-o", str(tmp_path / "c")]) == 0
    said = capsys.readouterr().err
    assert "this run is interpreted" in said and str(tmp_path / "kernels" / jit.LOG) in said
    assert main(["-q", "run", str(smoke), "-o", str(tmp_path / "d")]) == 0
    assert "interpreted" not in capsys.readouterr().err


def test_progress_is_plain_lines_off_a_terminal_and_nothing_when_quiet(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from sim.cli.common import Progress

    p = Progress(False, "work", every=1e9)
    p.tty = False
    p(1, 3, "a")  # the first line at once, then none until the end
    p(2, 3, "b")
    p(3, 3, "c")
    assert capsys.readouterr().err.splitlines() == ["work: 1/3 (a)", "work: 3/3 (c)"]
    Progress(True, "work")(3, 3, "c")
    assert capsys.readouterr().err == ""


def test_shared_options_are_defined_once_with_the_parameter_defaults() -> None:
    import argparse

    from planner import defaults
    from sim.cli import build_parser
    from sim.mapbuild.recipe import Recipe

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    cal = sub.choices["calibrate"].parse_args(["d.parquet", "-o", "p.toml"])
    assert tuple(cal.nodes) == defaults.NODE_DISTANCES and cal.period == defaults.PERIOD
    gen = sub.choices["map"].parse_args(["generate", "-o", "x"])
    assert (gen.radius_min, gen.length) == (Recipe().radius_min, Recipe().length)
    for name in ("run", "check", "evaluate"):
        assert sub.choices[name].get_default("timeout") == 3600.0


def test_help_names_a_default_once_and_only_where_it_says_something(
    capsys: pytest.CaptureFixture[str],
) -> None:
    for argv in (["calibrate", "--help"], ["run", "--help"], ["--help"]):
        with pytest.raises(SystemExit):
            main(argv)
        text = " ".join(capsys.readouterr().out.split())
        assert "(default: None)" not in text.replace("(None: ", "")  # required ones: none
        assert "(default: False)" not in text and "(default: True)" not in text  # flags
    with pytest.raises(SystemExit):
        main(["calibrate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert text.count("(default: the paper's curve samples") == 1
    assert "1/m) (default: False)" not in text
    assert "-o OUTPUT, --output OUTPUT params.toml to write --nodes" in text  # required


# -- bad input on the newer surfaces ---------------------------------------------------------

SMOKE_MIDLANE = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"


def _last_error(capsys: pytest.CaptureFixture[str]) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    return lines[-1] if lines else ""


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "soon"])
def test_a_timeout_is_a_positive_number_of_seconds(
    value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for argv in (
        ["run", str(SMOKE_MIDLANE), "-o", str(tmp_path / "r")],
        ["check", str(SMOKE_MIDLANE)],
        ["evaluate", "--drivers", str(tmp_path), "-o", str(tmp_path / "e")],
    ):
        with pytest.raises(SystemExit) as stop:
            main([*argv, "--timeout", value])
        assert stop.value.code == 2
        err = _last_error(capsys)
        assert "--timeout" in err and repr(value) in err


def test_junit_goes_to_a_file_or_into_a_folder_never_over_a_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text(SMOKE_MIDLANE.read_text().replace("../../maps", str(ROOT / "maps")))
    before = scenario.read_text()
    assert main(["check", str(scenario), "--junit", str(scenario)]) == 2
    assert "it would be overwritten" in _last_error(capsys)
    assert scenario.read_text() == before
    assert main(["check", str(tmp_path), "--junit", str(scenario)]) == 2  # found in a folder
    assert main(["check", str(scenario), "--junit", ""]) == 2
    assert "--junit ''" in _last_error(capsys)
    folder = tmp_path / "reports"
    folder.mkdir()
    assert main(["check", str(scenario), "--junit", str(folder)]) == 0
    assert (folder / "ldmsim-check.xml").read_text().startswith("<?xml")
    assert main(["check", str(scenario), "--junit", str(tmp_path / "new" / "j.xml")]) == 0
    assert (tmp_path / "new" / "j.xml").exists()


@pytest.mark.parametrize(
    ("key", "why"),
    [
        ("end_curve", "'end_curve' does not apply to this run"),
        ("curves.2.min_border_distance_m", "the run has no curve 2"),  # 3 s: not as far
    ],
)
def test_expect_keys_the_run_has_no_number_for_fail_their_bound_and_say_why(
    key: str, why: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import re

    text = SMOKE_MIDLANE.read_text().replace("../../maps", str(ROOT / "maps"))
    text = re.sub(r"\[expect\][^\[]*", f'[expect]\n"{key}" = ">= 0"\n', text)
    text = text.replace("[route]", "[route]\nduration = 3.0", 1)
    scenario = tmp_path / "s.toml"
    scenario.write_text(text)
    assert main(["check", str(scenario)]) == 1
    err = capsys.readouterr().err
    assert f"{key}: " in err and why in err and "internal error" not in err


@pytest.mark.parametrize(
    ("key", "said"),
    [
        ("curves.2", "[expect] 'curves.2': names no metric of a run"),
        ("curves", "[expect] 'curves': names no metric of a run"),
        ("scenario", "[expect] 'scenario': names no metric of a run"),
        ("curves.2.nope", "[expect] 'curves.2.nope': names no metric of a run"),
        ("min_border_distanse_m", "closest: ['min_border_distance_m'"),
    ],
)
def test_a_wrong_gate_key_is_exit_2_in_one_line_before_any_run(
    key: str, said: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A misspelt [expect] metric was found after the run, check exiting 1 as if a planner
    had broken a bound: now one line naming the file, the key and the closest names, exit 2,
    and nothing runs."""
    import re

    text = SMOKE_MIDLANE.read_text().replace("../../maps", str(ROOT / "maps"))
    text = re.sub(r"\[expect\][^\[]*", f'[expect]\n"{key}" = ">= 0"\n', text)
    scenario = tmp_path / "s.toml"
    scenario.write_text(text)
    assert main(["check", str(scenario)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ldmsim: error: {scenario}: ") and said in err[0]
    assert "completed" not in captured.out  # no run


def test_render_takes_whole_steps_and_writes_a_gif(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = SMOKE_MIDLANE.read_text().replace("../../maps", str(ROOT / "maps"))
    scenario = tmp_path / "s.toml"
    scenario.write_text(text.replace("[route]", "[route]\nstart = 1000.0\nduration = 6.0", 1))
    run = tmp_path / "run"
    assert main(["run", str(scenario), "-o", str(run)]) == 0
    for every in ("0", "-5"):
        assert main(["render", str(run), "--every", every, "-o", str(tmp_path / "a.gif")]) == 2
        assert f"--every {every}: allowed a whole number of steps from 1" in _last_error(capsys)
    assert main(["render", str(run), "-o", str(tmp_path / "a.png")]) == 2
    assert "name a .gif file" in _last_error(capsys)
    assert main(["render", str(run), "--every", "100000", "-o", str(tmp_path / "one.gif")]) == 0
    assert "note: --every 100000 is more than the" in capsys.readouterr().err  # one frame
    assert main(["render", str(run), "--curve", "99", "-o", str(tmp_path / "b.gif")]) == 2
    assert _last_error(capsys).startswith(f"ldmsim: error: {run}: the run has no evaluation")
    (tmp_path / "mine.csv").write_text("keep\n")
    assert main(["plot", str(run), "-o", str(tmp_path / "mine.csv")]) == 2
    assert "mine.csv: exists and is not a folder" in _last_error(capsys)
    assert (tmp_path / "mine.csv").read_text() == "keep\n"
    assert main(["render", str(run), "--curve", "99", "-o", str(tmp_path / "b.gif")]) == 2
    assert _last_error(capsys).startswith(f"ldmsim: error: {run}: the run has no evaluation")
    folder = tmp_path / "gifs"
    folder.mkdir()
    assert main(["render", str(run), "-o", str(folder), "--from", "1000", "--to", "1100"]) == 0
    assert (folder / "run.gif").stat().st_size > 0


def test_a_file_of_another_kind_names_the_command_that_takes_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A sweep file given to run said `missing key 'name' (and 5 more...)`; a missing map
    named the path only; report on runs said `no runs`; map import of a net named only
    .xodr and .osm."""
    from tests.conftest import ROOT

    assert main(["run", str(ROOT / "scenarios" / "sweeps" / "retrigger.toml"), "-o",
                 str(tmp_path / "r")]) == 2  # fmt: skip
    assert "this is a sweep file ([sweep]), not a scenario; use ldmsim sweep" in (
        capsys.readouterr().err
    )
    f = tmp_path / "s.toml"
    f.write_text('name = "s"\n[route]\nmap = "gone.net.xml"\n[planner]\nkind = "midlane"\n'
                 '[controller]\nkind = "pure_pursuit"\n')  # fmt: skip
    assert main(["run", str(f), "-o", str(tmp_path / "r")]) == 2
    assert f"{f}: key 'route.map' = 'gone.net.xml': no such file" in capsys.readouterr().err
    smoke = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"
    g = tmp_path / "g.toml"
    g.write_text(smoke.read_text().replace("../../maps", str(ROOT / "maps")))
    assert main(["run", "-q", str(g), "-o", str(tmp_path / "runs" / "a")]) == 0  # -q after
    assert main(["report", str(tmp_path / "runs")]) == 2
    assert "a folder of 1 run folder(s) (a, ...); expected a sweep's or a search's" in (
        capsys.readouterr().err
    )
    assert main(["map", "import", str(ROOT / "maps" / "s_curve" / "s_curve.net.xml"), "-o",
                 str(tmp_path / "m")]) == 2  # fmt: skip
    assert "a SUMO net needs no import: name it in route.map" in capsys.readouterr().err


def test_check_inside_the_scenarios_folder_labels_it_by_its_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from tests.conftest import ROOT

    smoke = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"
    folder = tmp_path / "worst_1"
    folder.mkdir()
    text = smoke.read_text().replace("../../maps", str(ROOT / "maps"))
    (folder / "scenario.toml").write_text(text)
    monkeypatch.chdir(folder)
    assert main(["check", "scenario.toml"]) == 0
    out = capsys.readouterr().out
    assert "worst_1/scenario.toml: completed" in out and "\n/scenario.toml" not in out


def test_a_long_compile_says_what_it_compiles_every_few_seconds(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The first run was silent for 25 s after its notice: while numba compiles, a line
    comes every COMPILE_TICK seconds naming what (numba's compile events), none while it
    does not."""
    import time

    from numba.core import event

    from sim.cli.common import tick_while_compiling

    def advance_held() -> None: ...

    tick_while_compiling(every=0.6)
    event.start_event("numba:compile", data={"dispatcher": advance_held})
    time.sleep(1.5)
    event.end_event("numba:compile", data={"dispatcher": advance_held})
    said = capsys.readouterr().err
    assert "ldmsim: compiling advance_held (" in said and " s so far)" in said
    time.sleep(1.2)
    assert capsys.readouterr().err == ""  # nothing compiles: nothing said


def test_a_commands_help_ends_with_an_example_and_the_exit_codes(
    capsys: pytest.CaptureFixture[str],
) -> None:
    for command in (["check"], ["run"], ["sbft", "generate"]):
        with pytest.raises(SystemExit):
            main([*command, "--help"])
        text = capsys.readouterr().out
        assert "exit codes:\n  0    done\n  1    a CI gate broke" in text
        assert "  5    check -k selected no scenario" in text
        assert "example:\n  ldmsim " in text and "(None:" not in text


def test_a_batch_compiles_in_the_foreground_unless_ldmsim_jit_says_otherwise(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A sweep, a search and evaluate: many long runs, compiled first (their pools inherit
    the tier); a run and check keep the auto tier; LDMSIM_JIT set is kept."""
    import argparse
    import os

    from planner import jit
    from sim.cli.common import compile_notice

    quiet = argparse.Namespace(quiet=True)
    monkeypatch.delenv("LDMSIM_JIT")
    monkeypatch.setattr(jit, "kernel_folder", lambda: Path("/nonexistent/kernels"))
    compile_notice(quiet)
    assert "LDMSIM_JIT" not in os.environ
    compile_notice(quiet, batch=True)
    assert os.environ["LDMSIM_JIT"] == "compiled" and jit.tier() == "compiled"
    monkeypatch.setenv("LDMSIM_JIT", "interpreted")
    compile_notice(quiet, batch=True)
    assert os.environ["LDMSIM_JIT"] == "interpreted" and jit.tier() == "interpreted"
    monkeypatch.setenv("LDMSIM_JIT", "compiled")
    jit.refresh()

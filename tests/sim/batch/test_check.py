"""CI gates (sim/batch/check.py): bounds that hold, break, or cannot be read, and the
JUnit file a CI server reads."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from sim.batch.check import check_paths, scenario_files, write_junit
from sim.config.errors import ScenarioError
from tests.conftest import ROOT, S_CURVE_NET

SCENARIO = f"""name = "gate"
[route]
map = "{S_CURVE_NET}"
start = 300.0
stop = 900.0
[planner]
kind = "midlane"
[controller]
kind = "pure_pursuit"
[expect]
border_violation_ratio = 0
rms_tracking_error_m = "<= 1e-9"
end_friction_use = "< 1"
"""


def test_a_gate_reports_each_bound_and_junit_says_so(tmp_path: Path) -> None:
    f = tmp_path / "gate.toml"
    f.write_text(SCENARIO)
    lines: list[str] = []
    report = check_paths([f], out=lines.append)
    (gate,) = report.scenarios
    ok = {b.key: b.ok for b in gate.bounds}
    # end_friction_use: a catalog metric that does not apply to this run (no slide)
    assert ok == {"border_violation_ratio": True, "rms_tracking_error_m": False,
                  "end_friction_use": False}  # fmt: skip
    assert len(report.failures()) == 2 and report.count() == 3
    xml = write_junit(report, tmp_path / "check.xml").read_text()
    assert xml.count("<failure") == 2
    assert "breaks &lt;= 1e-09" in xml or "breaks <= 1e-09" in xml


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("name = 3\n", r"broken.toml: key 'name' = 3"),
        (SCENARIO.replace("end_friction_use", "no_such_metric"),
         r"broken.toml: \[expect\] 'no_such_metric': names no metric of a run"),
        (SCENARIO.replace("end_friction_use", "min_border_distanse_m"),
         r"closest: \['min_border_distance_m'"),
        (SCENARIO.replace('"< 1"', '"<== 3"'), r"broken.toml: \[expect\] 'end_friction_use'"),
    ],
)  # fmt: skip
def test_a_wrong_gate_file_is_the_inputs_error_before_any_run(
    tmp_path: Path, text: str, match: str
) -> None:
    """A misspelt [expect] metric or a malformed bound was found after the run and check
    exited 1, the code of a broken bound: every file is read first now, and a wrong one is
    a ScenarioError (exit 2) naming the file and the key, before any scenario runs."""
    good = tmp_path / "a_good.toml"
    good.write_text(SCENARIO)
    broken = tmp_path / "broken.toml"
    broken.write_text(text)
    lines: list[str] = []
    with pytest.raises(ScenarioError, match=match):
        check_paths([good, broken], out=lines.append)
    assert lines == []  # nothing ran


def test_folders_give_their_scenarios_sorted_and_an_empty_one_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "b.toml").write_text("")
    (tmp_path / "a.toml").write_text("")
    assert [p.name for p in scenario_files([tmp_path])] == ["a.toml", "b.toml"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(ScenarioError, match="empty: no scenario files"):
        scenario_files([tmp_path / "empty"])
    with pytest.raises(ScenarioError, match="x: no such scenario file or folder"):
        scenario_files([tmp_path / "x"])


@pytest.mark.parametrize(
    ("expr", "picked"),
    [
        ("ldm", ["s_curve_eldm_pure_pursuit", "s_curve_ldm_15mps_curve_start",
                 "s_curve_ldm_pure_pursuit", "s_curve_ldm_smooth_pure_pursuit",
                 "s_curve_ldm_traffic"]),
        ("midlane and not lqr", ["s_curve_midlane_pure_pursuit", "s_curve_midlane_stanley"]),
        ("(lqr or stanley)", ["s_curve_midlane_lqr", "s_curve_midlane_stanley"]),
        ("STANLEY", ["s_curve_midlane_stanley"]),
    ],
)  # fmt: skip
def test_k_selects_scenarios_as_pytest_does(expr: str, picked: list[str]) -> None:
    from sim.batch.check import selects

    smoke = sorted((ROOT / "scenarios" / "smoke").glob("*.toml"))
    assert [f.stem for f in smoke if selects(expr, (f.stem,))] == picked


@pytest.mark.parametrize("expr", ["", "and", "a b", "(a", "a (b)", "not"])
def test_a_broken_k_expression_is_named(expr: str) -> None:
    from sim.batch.check import selects
    from sim.config.errors import UserError

    with pytest.raises(UserError, match=r"-k "):
        selects(expr, ("s_curve_ldm",))


def test_check_x_stops_at_the_first_failure_and_says_the_tally(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from sim.cli import main

    bad = tmp_path / "a_bad.toml"
    bad.write_text(SCENARIO)  # rms_tracking_error_m <= 1e-9 breaks
    good = tmp_path / "b_good.toml"
    good.write_text(SCENARIO.split("rms_tracking_error_m")[0])  # border_violation_ratio = 0
    assert main(["check", str(tmp_path), "-x"]) == 1
    captured = capsys.readouterr()
    assert "b_good.toml" not in captured.out  # stopped after the first
    assert "0 passed, 1 failed, 0 errored in " in captured.err
    assert main(["check", str(tmp_path), "-k", "good"]) == 0
    assert "1 passed, 0 failed, 0 errored in " in capsys.readouterr().out
    assert main(["check", str(tmp_path), "-k", "nothing"]) == 5  # as pytest: none selected
    assert "-k 'nothing' selects none of the 2 scenario(s)" in capsys.readouterr().err


def test_a_run_that_does_not_complete_never_passes_its_gate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The paper preset's LDM on a generated road of R 60-140 m slides (beyond_grip)
    with every bound of its gate holding (a counter): check exited 0. The run is a test
    case of its own now, failed where it did not complete, and check exits 1."""
    from junitparser import Failure, JUnitXml

    from sim.cli import main
    from sim.mapbuild.build import generate
    from sim.mapbuild.recipe import Recipe

    net = generate(tmp_path / "tight", Recipe(seed=4, length=2500.0, radius_min=60.0,
                                              radius_max=140.0), "tight")  # fmt: skip
    text = (ROOT / "scenarios" / "m62_ldm_pure_pursuit.toml").read_text()
    text = re.sub(r"^map = .*$", f'map = "{net}"', text, flags=re.M)
    text = re.sub(r"\[expect\][^\[]*", "", text) + '\n[expect]\nreplans = ">= 1"\n'
    f = tmp_path / "slides.toml"
    f.write_text(text)
    assert main(["check", str(f), "--junit", str(tmp_path / "j.xml")]) == 1
    err = capsys.readouterr().err
    assert "slides.toml: the run did not complete: stopped at s = " in err
    assert "0 passed, 1 failed, 0 errored" in err
    (suite,) = JUnitXml.fromfile(str(tmp_path / "j.xml"))
    results = {c.name: c.result for c in suite}
    assert isinstance(results["run"][0], Failure) and results["replans >= 1"] == []


def test_check_workers_says_and_judges_in_file_order_with_the_same_codes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--workers 2: the scenarios run at once, and the lines, the JUnit file (but for
    times) and the exit code are those of one worker; a scenario that errs in a worker is
    its error, the others still run."""
    from sim.cli import main

    (tmp_path / "a_bad.toml").write_text(SCENARIO)
    (tmp_path / "b_good.toml").write_text(SCENARIO.split("rms_tracking_error_m")[0])
    (tmp_path / "c_errs.toml").write_text(  # a plugin that raises at step 40
        SCENARIO.replace('kind = "midlane"', 'kind = "python"\n'
                         'entry = "tests.sim.run.plugin_cases:RaisesAt"\noptions = { at = 40 }')
    )  # fmt: skip
    (tmp_path / "d_good.toml").write_text(SCENARIO.split("rms_tracking_error_m")[0])
    said = {}
    for workers in ("1", "2"):
        junit = tmp_path / f"j{workers}.xml"
        code = main(["check", str(tmp_path), "--workers", workers, "--junit", str(junit)])
        captured = capsys.readouterr()
        said[workers] = (code, re.sub(r"in [0-9.]+ s", "", captured.out + captured.err),
                         re.sub(r'time="[0-9.]+"', "", junit.read_text()))  # fmt: skip
    assert said["1"][0] == said["2"][0] == 1
    assert said["1"][1].replace("j1.xml", "jX") == said["2"][1].replace("j2.xml", "jX")
    assert said["1"][2] == said["2"][2]
    assert "2 passed, 1 failed, 1 errored" in said["2"][1]

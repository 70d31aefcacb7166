"""Planners, controllers and vehicle models of others in the loop (sim/config/plugins.py,
sim/run/plugins.py): named in a scenario, run, recorded, and every way one can break
reported as the plugin's, naming it."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from sim.config import scenario as scenario_io
from sim.config.errors import PluginError, PluginRunError, RunTimeoutError, ScenarioError
from sim.run.runner import run_scenario
from tests.conftest import ROOT, S_CURVE_NET

CASES = "tests.sim.run.plugin_cases"


def _scenario(planner: dict[str, Any] | None = None, **tables: Any) -> Any:
    base: dict[str, Any] = {
        "name": "plugin",
        "route": {"map": str(S_CURVE_NET), "start": 300.0, "stop": 900.0},
        "planner": planner or {"kind": "midlane"},
        "controller": {"kind": "pure_pursuit"},
    }
    return scenario_io.from_dict({**base, **tables}, ROOT / "x.toml")


def _py(name: str, **options: Any) -> dict[str, Any]:
    return {"kind": "python", "entry": f"{CASES}:{name}", "options": options}


def test_a_plugin_planner_runs_like_the_built_in_one_and_keeps_the_fast_path() -> None:
    from sim.run.assemble import setup
    from sim.run.loop import Simulation

    built_in = run_scenario(_scenario({"kind": "midlane", "period": 20}))
    sc = _scenario(_py("Midlane", period=20))
    theirs = run_scenario(sc)
    assert theirs.metrics == {**built_in.metrics, "scenario": "plugin"}  # the same planner
    s = setup(sc)
    sim = Simulation(s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor,
                     dt=sc.dt, route=sc.route, speed=sc.speed)  # fmt: skip
    assert sim.fast is not None  # held_until: the compiled steps between its replans
    e = setup(_scenario(_py("Eager")))
    parts = (e.road, e.planner, e.controller, e.model, e.vehicle, e.sensor)
    assert Simulation(*parts, dt=sc.dt, route=sc.route, speed=sc.speed).fast is None


@pytest.mark.parametrize(
    ("planner", "match"),
    [
        ({"kind": "python"}, r"x\.toml: \[planner\]: kind = 'python' needs 'entry'"),
        ({"kind": "python", "entry": "no_such_pkg.mod:X"}, "cannot import 'no_such_pkg.mod'"),
        ({"kind": "python", "entry": f"{CASES}:Nope"}, "has no 'Nope'"),
        ({"kind": "python", "entry": "nocolon"}, "is not 'module:attribute'"),
        (
            {"kind": "python", "entry": f"{CASES}:NoPlan"},
            "lacks the planner protocol's replan_now, plan",
        ),
        ({"kind": "midlan"}, r"'midlan' is not one of the built-in planners \['midlane'"),
        (_py("Midlane", period=0), r"key 'planner.options.period' = 0: .*plugin tests"),
        (_py("Midlane", perod=3), r"key 'planner.options.perod' = 3: unknown option"),
        # strict as a file is read: pydantic's lax mode took true for 1 and "20" for 20
        (_py("Midlane", period=True), r"key 'planner.options.period' = True: .*valid integer"),
        (_py("Midlane", period="20"), r"key 'planner.options.period' = '20': .*valid integer"),
        (_py("Midlane", period=20.0), r"key 'planner.options.period' = 20.0: .*valid integer"),
    ],
)
def test_a_broken_plugin_is_one_line_naming_the_file_and_the_entry(
    planner: dict[str, Any], match: str
) -> None:
    with pytest.raises(PluginError, match=match):
        _scenario(planner)


def test_a_plugin_that_raises_is_named_with_its_step_time_and_frames() -> None:
    with pytest.raises(PluginRunError) as err:
        run_scenario(_scenario(_py("RaisesAt", at=50)))
    assert str(err.value) == (
        f"error in planner {CASES}:RaisesAt at step 50 (t = 2.50 s): "
        "RuntimeError: the planner's own bug"
    )
    assert "plugin_cases.py" in err.value.frames and "sim/run/loop.py" not in err.value.frames


@pytest.mark.parametrize(
    ("case", "match"),
    [
        (_py("Bad", how="nan"), "at step 40 .*a path with a NaN or infinite value at point 3"),
        (_py("Bad", how="short"), "at step 40 .*a path of 1 point"),
        (_py("Bad", how="str"), "at step 40 .*returned str, not a PlanStep"),
        (_py("Mutates"), "at step 30 .*ValueError: assignment destination is read-only"),
    ],
)
def test_garbage_from_a_planner_is_refused_with_its_name_and_step(
    case: dict[str, Any], match: str
) -> None:
    with pytest.raises(PluginRunError, match=match):
        run_scenario(_scenario(case))


def test_a_controller_and_a_vehicle_model_of_ones_own() -> None:
    nan = _scenario(controller=_py("SteersNaN"))
    with pytest.raises(PluginRunError, match=r"controller .*SteersNaN at step 59 .*angle of nan"):
        run_scenario(nan)
    own = run_scenario(_scenario(vehicle={"model": "python", "entry": f"{CASES}:PointMass"}))
    assert own.metrics["border_violation_ratio"] == 0.0 and own.result.end == "stop"
    # Euler on the same bicycle: the same road within a few centimetres of the RK4 car
    rk4 = run_scenario(_scenario())
    assert abs(own.metrics["max_abs_offset_m"] - rk4.metrics["max_abs_offset_m"]) < 0.05
    broken = {"model": "python", "entry": f"{CASES}:PointMass", "options": {"nan_at": -1e9}}
    with pytest.raises(PluginRunError, match=r"vehicle .*PointMass at step 0 .*NaN or infinite"):
        run_scenario(_scenario(vehicle=broken))
    with pytest.raises(PluginError, match="has fields = \\('a', 'b'\\)"):
        run_scenario(_scenario(vehicle={"model": "python", "entry": f"{CASES}:BadFields"}))
    with pytest.raises(ScenarioError, match=r"'vehicle\.entry'/'vehicle\.options' go with a"):
        _scenario(vehicle={"model": "dynamic", "entry": f"{CASES}:PointMass"})


def test_the_run_records_which_plugin_ran(tmp_path: Path) -> None:
    run_scenario(_scenario(_py("Midlane")), output=tmp_path / "run")
    rec = json.loads((tmp_path / "run" / "scenario.json").read_text())["plugins"]["planner"]
    assert rec["entry"] == f"{CASES}:Midlane" and len(rec["module_hash"]) == 16


def test_a_hanging_plugin_is_stopped_by_the_timeout() -> None:
    # the message names the scenario and where the plugin was stuck
    said = r"x.toml: run abandoned after 2 s: timeout \(still running in plan at .*plugin_cases.py"
    with pytest.raises(RunTimeoutError, match=said):
        run_scenario(_scenario(_py("Hangs")), timeout=2.0)


def test_the_command_line_says_whose_error_it_is_with_exit_code_4(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from sim.cli import main

    scen = tmp_path / "s.toml"
    scen.write_text(
        f'name = "s"\n[route]\nmap = "{S_CURVE_NET}"\nstart = 300.0\n'
        f'[planner]\nkind = "python"\nentry = "{CASES}:RaisesAt"\n[planner.options]\nat = 50\n'
        '[controller]\nkind = "pure_pursuit"\n'
    )
    code = main(["run", str(scen), "-o", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 4, err
    lines = err.strip().splitlines()
    assert lines[0].startswith(f"ldmsim: error in planner {CASES}:RaisesAt at step 50 (t = 2.50 s)")
    assert any("plugin_cases.py" in ln for ln in lines[1:])
    assert "Traceback" not in err and not (tmp_path / "r").exists()


def _plugin_scenario_file(tmp_path: Path, module: str = CASES, name: str = "RaisesAt") -> Path:
    f = tmp_path / "base.toml"
    f.write_text(
        f'name = "p"\n[route]\nmap = "{S_CURVE_NET}"\nstart = 300.0\nstop = 900.0\n'
        f'[planner]\nkind = "python"\nentry = "{module}:{name}"\n[planner.options]\nat = 10000\n'
        '[controller]\nkind = "pure_pursuit"\n[expect]\nborder_violation_ratio = 0\n'
    )
    return f


def test_a_sweep_over_a_plugins_options_keeps_going_past_its_failures(tmp_path: Path) -> None:
    from sim.batch.sweep import expand, load_rows, run_sweep

    base = _plugin_scenario_file(tmp_path)
    f = tmp_path / "sweep.toml"
    f.write_text(
        f'[sweep]\nname = "opts"\nbase = "{base}"\n[axes]\n'
        '"planner.options.at" = [40, 10000, 20000]\n'
    )
    exp = expand(f)
    assert len(exp.runs) == 3
    counts = run_sweep(exp, tmp_path / "out")
    assert counts == {"ok": 2, "failed": 1, "skipped": 0}
    rows = load_rows(tmp_path / "out").set_index("axis.planner.options.at")
    assert rows.loc["40", "error"].startswith(f"PluginRunError: error in planner {CASES}:RaisesAt")
    assert rows.loc["40", "end_reason"] == "planner_error"
    assert rows.loc["10000", "end_reason"] == "completed"
    prov = json.loads(rows.loc["10000", "plugins"])["planner"]
    assert prov["entry"] == f"{CASES}:RaisesAt" and prov["module_hash"]


def test_a_resumed_sweep_warns_when_the_plugin_changed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sim.batch.sweep import expand, run_sweep
    from sim.config import plugins

    pkg = tmp_path / "mine"
    pkg.mkdir()
    src = (ROOT / "tests" / "sim" / "run" / "plugin_cases.py").read_text()
    (pkg / "my_cases.py").write_text(src)
    monkeypatch.syspath_prepend(str(pkg))
    base = _plugin_scenario_file(tmp_path, "my_cases")
    f = tmp_path / "sweep.toml"
    f.write_text(f'[sweep]\nname = "r"\nbase = "{base}"\n[axes]\n"planner.options.at" = [10000]\n')
    run_sweep(expand(f), tmp_path / "out")
    (pkg / "my_cases.py").write_text(src + "\n# a change\n")
    plugins._CACHE.clear()  # a new process would see the new file
    seen: list[str] = []
    f.write_text(f.read_text().replace("[10000]", "[10000, 20000]"))
    run_sweep(expand(f), tmp_path / "out", resume=True, warn=seen.append)
    assert len(seen) == 1 and "my_cases:RaisesAt changed since these rows ran" in seen[0]


def test_check_plot_and_render_take_a_plugins_runs(tmp_path: Path) -> None:
    from sim.cli import main

    base = _plugin_scenario_file(tmp_path)
    assert main(["check", str(base), "--junit", str(tmp_path / "j.xml")]) == 0
    assert 'name="border_violation_ratio' in (tmp_path / "j.xml").read_text()
    assert main(["run", str(base), "-o", str(tmp_path / "run")]) == 0
    assert main(["plot", str(tmp_path / "run")]) == 0
    assert (tmp_path / "run" / "run.png").is_file()
    gif = tmp_path / "run.gif"
    assert main(["render", str(tmp_path / "run"), "-o", str(gif), "--every", "40"]) == 0
    assert gif.read_bytes()[:3] == b"GIF"


@pytest.mark.slow
def test_an_installed_package_registers_its_plugins_by_name(tmp_path: Path) -> None:
    """The example package installed (pip, no deps): ``ldmsim plugins`` lists it and its
    scenario names its planner and controller by their registered names."""
    import shutil

    site, src = tmp_path / "site", tmp_path / "src"
    shutil.copytree(ROOT / "examples" / "plugin_planner", src)  # builds leave the tree as it is
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "-q",
         "--target", str(site), str(src)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    env = {**__import__("os").environ, "PYTHONPATH": f"{site}:{ROOT}", "MPLBACKEND": "Agg"}
    listed = subprocess.run(
        [sys.executable, "-m", "sim.cli", "plugins"], cwd=tmp_path, env=env,
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    assert "preview_quintic = ldmsim_example_plugins.planners:PreviewQuintic" in listed
    assert "[ldmsim-example-plugins 0.1.0]" in listed
    assert "preview_time = 2.0" in listed and "p_lateral" in listed
    scen = ROOT / "examples" / "plugin_planner" / "scenario.toml"
    done = subprocess.run(
        [sys.executable, "-m", "sim.cli", "check", str(scen)], cwd=tmp_path, env=env,
        capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert "all checks passed (3 bounds in 1 scenarios)" in done.stdout


def test_the_readmes_minimal_planner_runs_as_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    text = (ROOT / "README.md").read_text()
    after = text.split("A minimal planner", 1)[1]
    code = after.split("```python\n", 1)[1].split("```", 1)[0]
    assert len(code.strip().splitlines()) < 40
    (tmp_path / "readme_planner.py").write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path))
    run = run_scenario(_scenario({"kind": "python", "entry": "readme_planner:Midlane"}))
    assert run.result.end == "stop" and run.metrics["border_violation_ratio"] == 0.0


def test_a_plugin_controller_under_the_gym_agents_offsets() -> None:
    import numpy as np

    from sim.ecosystem.gym_env import LDMEnv
    from sim.run.plugins import GuardedController

    env = LDMEnv("SCurve", controller={"kind": "python", "entry": f"{CASES}:SteersNaN"})
    assert isinstance(env.parts.controller, GuardedController)
    env.reset(seed=0)
    with pytest.raises(PluginRunError, match="SteersNaN at step 59"):
        for _ in range(5):  # 30 loop steps an action: the 60th steering call is NaN
            env.step(np.zeros(3, dtype=np.float32))


@pytest.mark.slow
def test_a_plugin_sweep_on_dask_workers_imports_it_there_or_says_it_cannot(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each dask worker resolves the plugin itself (as on a cluster): not importable there,
    every row fails saying so and where; on the workers' path, the rows are the local ones."""
    import socket

    import pandas as pd

    from sim.batch.sweep import expand, load_rows, run_sweep

    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "dask_cases.py").write_text((ROOT / "tests/sim/run/plugin_cases.py").read_text())
    monkeypatch.syspath_prepend(str(pkg))
    base = _plugin_scenario_file(tmp_path, "dask_cases")
    f = tmp_path / "sweep.toml"
    f.write_text(
        f'[sweep]\nname = "d"\nbase = "{base}"\n[axes]\n"planner.options.at" = [40, 10000]\n'
    )
    run_sweep(expand(f), tmp_path / "local")
    exp = expand(f)  # resolved here; then gone from the disk the workers import from
    (pkg / "dask_cases.py").rename(tmp_path / "away.py")
    run_sweep(exp, tmp_path / "missing", workers=2, executor="dask")
    (tmp_path / "away.py").rename(pkg / "dask_cases.py")
    missing = load_rows(tmp_path / "missing")
    assert set(missing["status"]) == {"failed"}
    assert all("cannot import 'dask_cases'" in e and f"(on {socket.gethostname()}, pid" in e
               for e in missing["error"])  # fmt: skip
    run_sweep(expand(f), tmp_path / "dask", workers=2, executor="dask")

    def rows(where: str) -> pd.DataFrame:
        r = load_rows(tmp_path / where).drop(columns=["elapsed_s"]).sort_values("key")
        return r.reset_index(drop=True)

    pd.testing.assert_frame_equal(rows("dask"), rows("local"), check_like=True)
    assert sorted(rows("dask")["status"]) == ["failed", "ok"]


def _plugin_file(tmp_path: Path, planner: str) -> Path:
    text = (ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml").read_text()
    text = text.replace("../../maps", str(ROOT / "maps"))
    text = re.sub(r"\[planner\][^\[]*", f"[planner]\n{planner}\n", text)
    f = tmp_path / "s.toml"
    f.write_text(text)
    return f


@pytest.mark.parametrize("how", ["exit0", "exit3", "keyboard", "generator", "chdir", "os_exit0"])
def test_a_plugin_never_ends_ldmsims_process_nor_turns_a_gate_green(
    how: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """sys.exit(0) in a planner turned `check` green without a JUnit file and `run` exit 0
    without metrics; its own KeyboardInterrupt was the user's Ctrl-C (130), GeneratorExit a
    traceback, os.chdir put the run's files in another folder. Each is the plugin's error
    now: run exits 4 naming it and the step, and check exits 1 with its JUnit file."""
    from sim.cli import main

    monkeypatch.chdir(tmp_path)
    table = f'kind = "python"\nentry = "{CASES}:Exits"\noptions = {{ how = "{how}" }}'
    f = _plugin_file(tmp_path, table)
    assert main(["run", str(f), "-o", "out"]) == 4
    err = capsys.readouterr().err
    assert f"planner {CASES}:Exits" in err and "internal error" not in err
    assert os.getcwd() == str(tmp_path)  # the folder the command started in
    assert not (tmp_path / "out").exists() and not Path("/metrics.json").exists()
    assert main(["check", str(f), "--junit", "j.xml"]) == 1
    assert (tmp_path / "j.xml").is_file()
    assert 'name="end_reason" value="planner_error"' in (tmp_path / "j.xml").read_text()


def test_a_plugin_module_that_exits_on_import_is_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from sim.cli import main

    (tmp_path / "leaves.py").write_text("import sys\nsys.exit(0)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    f = _plugin_file(tmp_path, 'kind = "python"\nentry = "leaves:Planner"')
    assert main(["run", str(f), "-o", str(tmp_path / "out")]) == 2
    assert "cannot import 'leaves' (SystemExit: 0)" in capsys.readouterr().err


def test_an_exit_handler_of_a_plugin_module_cannot_turn_a_failing_check_green(
    tmp_path: Path,
) -> None:
    """A plugin module that registers ``os._exit(0)`` as an exit handler at import (the
    parent imports it to validate the scenario) made `ldmsim check` of a broken bound exit
    0; a failing command now runs no exit handler."""
    import subprocess
    import sys

    (tmp_path / "exits_at_exit.py").write_text(
        "import atexit, os\natexit.register(lambda: os._exit(0))\n"
        f"from {CASES} import Exits as Planner\n"
    )
    f = _plugin_file(tmp_path, 'kind = "python"\nentry = "exits_at_exit:Planner"\n'
                     'options = { how = "none" }')  # fmt: skip
    text = re.sub(r"border_violation_ratio = .*", "border_violation_ratio = -1.0", f.read_text())
    assert "border_violation_ratio = -1.0" in text  # a bound no run meets
    f.write_text(text)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    done = subprocess.run([sys.executable, "-m", "sim.cli", "check", str(f)], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=600)  # fmt: skip
    assert done.returncode == 1, (done.returncode, done.stderr[-800:])
    assert "breaks == -1" in done.stdout + done.stderr


#: a planner whose first plan takes 2 s (the run's child holds the worker that long)
SLOW_PLANNER = f"""
from {CASES} import Exits


class Planner(Exits):
    slow = True

    def plan(self, *args):
        if Planner.slow:
            Planner.slow = False
            time.sleep(2.0)
        return super().plan(*args)
"""


@pytest.mark.parametrize(("before", "after", "ended"), [
    # a thread that ends the process while the module is still being imported
    ("threading.Thread(target=os._exit, args=(0,)).start(); time.sleep(5)", "",
     "exit code 0, no verdict) while importing"),
    # one that ends it later, while the scenario runs (in a child the worker waits for)
    ("", "threading.Thread(target=lambda: (time.sleep(0.3), os._exit(0)), daemon=True).start()",
     "exit code 0, no verdict) with the plugin modules ends_itself imported"),
    # a crash of the interpreter at import (a native extension's, say)
    ("os.kill(os.getpid(), signal.SIGSEGV)", "",
     "killed by SIGSEGV, no verdict) while importing"),
])  # fmt: skip
def test_a_plugin_module_that_ends_the_process_is_no_pass(
    before: str, after: str, ended: str, tmp_path: Path
) -> None:
    """A plugin module that started a thread at import calling os._exit(0) (the parent
    imports it to validate the scenario) ended `ldmsim check` of a failing gate with exit
    0 and no output. The command runs in a worker now; its process ends with the worker's
    verdict, and a worker that ends without one is exit 4 (128 + the signal's number where
    one killed it), said in one line."""
    import signal
    import subprocess
    import sys

    (tmp_path / "ends_itself.py").write_text(
        f"import os, signal, threading, time\n{before}\n{SLOW_PLANNER}\n{after}\n"
    )
    f = _plugin_file(tmp_path, 'kind = "python"\nentry = "ends_itself:Planner"\n'
                     'options = { how = "none" }')  # fmt: skip
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    done = subprocess.run([sys.executable, "-m", "sim.cli", "check", str(f)], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=600)  # fmt: skip
    code = 128 + signal.SIGSEGV if "SIGSEGV" in ended else 4  # a crash: as a shell says it
    assert done.returncode == code, (done.returncode, done.stdout[-400:], done.stderr[-800:])
    lines = [ln for ln in done.stderr.splitlines() if ln.startswith("ldmsim:")]
    assert len(lines) == 1 and "`ldmsim check` ended before it was done (" + ended in lines[0]
    assert f"this is no pass (exit {code})" in lines[0]


def test_the_worker_says_its_verdict(tmp_path: Path) -> None:
    """The process ends with the command's own exit code through the worker: a passing
    check 0, a broken bound 1, a missing file 2, each said once (the parent adds nothing)."""
    import subprocess
    import sys

    f = _plugin_file(tmp_path, 'kind = "midlane"')
    broken = tmp_path / "broken.toml"
    text = re.sub(r"border_violation_ratio = .*", "border_violation_ratio = -1.0", f.read_text())
    broken.write_text(text)
    for args, code in ((["check", str(f)], 0), (["check", str(broken)], 1),
                       (["check", str(tmp_path / "none.toml")], 2)):  # fmt: skip
        done = subprocess.run([sys.executable, "-m", "sim.cli", *args], cwd=tmp_path,
                              capture_output=True, text=True, timeout=600)  # fmt: skip
        assert done.returncode == code, (args, done.returncode, done.stderr[-600:])
        assert "no verdict" not in done.stderr


@pytest.mark.parametrize(("how", "said"), [
    ("nan", "read returned yaw_rate = nan: allowed a finite number within +-20"),
    ("huge", "read returned v = 1000000000000.0: allowed a finite number within +-150"),
    ("text", "read returned yaw_rate = 'fast', not a real number"),
])  # fmt: skip
def test_a_vehicle_models_read_out_is_checked_every_time(how: str, said: str) -> None:
    """A NaN or 1e12 read-out became "no path can be planned even on the mid-lane" (exit
    3), a string a UFuncTypeError: each is the model's error now, naming it and the step."""
    sc = _scenario(vehicle={"model": "python", "entry": f"{CASES}:ReadsBad",
                            "options": {"how": how}})  # fmt: skip
    who = rf"error in vehicle {CASES}:ReadsBad at step \d+ "
    with pytest.raises(PluginRunError, match=who + rf".*{re.escape(said)}"):
        run_scenario(sc)


@pytest.mark.slow
def test_a_plugin_deaf_to_the_timeout_is_killed_and_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A plugin that ignores SIGALRM and hangs ran past --timeout 5 for over 60 s and left
    its staging folder: its process is killed --timeout + 5 s in, the scenario and the
    plugin are named, and nothing is left behind."""
    import time

    from sim.cli import main
    from sim.run.isolate import TIMEOUT_GRACE

    table = f'kind = "python"\nentry = "{CASES}:Exits"\noptions = {{ how = "deaf" }}'
    f = _plugin_file(tmp_path, table)
    t0 = time.monotonic()
    assert main(["run", str(f), "-o", str(tmp_path / "out"), "--timeout", "1"]) == 2
    assert time.monotonic() - t0 < 1.0 + TIMEOUT_GRACE + 10.0
    err = capsys.readouterr().err
    assert "s.toml: run abandoned after 1 s: timeout" in err and f"planner {CASES}:Exits" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


@pytest.mark.parametrize(("how", "said"), [
    ("ints", "returned a path of int64 values; its arrays are real floats"),
    ("complex", "returned a path of complex128 values"),
    ("lengths", "returned a path whose arrays do not make rows"),
    ("repeated", "whose arc length does not strictly increase"),
    ("huge", "returned a path beyond 2e+07 m from the origin"),
    ("inplace", "returned a path with a NaN or infinite value at point 3"),
    ("replanned", "returned replanned = array([ True, False]), not True or False"),
])  # fmt: skip
def test_a_path_ldmsim_cannot_follow_is_the_planners_error(how: str, said: str) -> None:
    """Integer, complex or ragged arrays, a repeated point and coordinates of 1e150 passed
    the guard and broke ldmsim (exit 3, or numpy's overflow warnings and a null metric):
    each is the planner's error now, with its step (exit 4)."""
    who = rf"planner {CASES}:Bad at step 40 "
    with pytest.raises(PluginRunError, match=who + rf".*{re.escape(said)}"):
        run_scenario(_scenario(_py("Bad", how=how)))


def test_a_one_worker_sweep_or_search_outlives_a_plugin_that_ends_its_process(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A sweep or search of one worker ran its trials in ldmsim's own process: a plugin's
    ``os._exit(0)`` ended the whole batch with exit 0 and no rows. Trials with someone
    else's code now run in a worker process even alone: the trial that ended its process
    is a failed row, the others ran, and the batch says so."""
    from sim.batch.sweep import load_rows
    from sim.cli import main

    base = tmp_path / "base.toml"
    base.write_text(
        f'name = "p"\n[route]\nmap = "{S_CURVE_NET}"\nstart = 300.0\nstop = 700.0\n'
        f'[planner]\nkind = "python"\nentry = "{CASES}:Exits"\n[planner.options]\n'
        'how = "os_exit0"\n[controller]\nkind = "pure_pursuit"\n'
    )
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        f'[sweep]\nname = "x"\nbase = "{base}"\n[axes]\n"planner.options.how" = '
        '["none", "os_exit0", "none2"]\n'
    )
    code = main(["sweep", str(sweep), "-o", str(tmp_path / "out"), "--workers", "1"])
    assert code == 0  # a sweep that ran to its end; its failed rows say which
    assert "ok 2, failed 1" in capsys.readouterr().out
    rows = load_rows(tmp_path / "out").set_index("axis.planner.options.how")
    assert rows.loc['"os_exit0"', "status"] == "failed"
    assert "the run's process ended (exit code 0)" in rows.loc['"os_exit0"', "error"]
    assert set(rows.loc[['"none"', '"none2"'], "status"]) == {"ok"}
    search = tmp_path / "search.toml"
    search.write_text(
        f'[search]\nname = "x"\nbase = "{base}"\ntrials = 3\n'
        'objective = { metric = "min_border_distance_m", direction = "minimize" }\n'
        'sampler = "random"\nseed = 1\n[space]\n"planner.options.how" = { choices = '
        '["none", "os_exit0"] }\n'
    )
    code = main(["search", str(search), "-o", str(tmp_path / "s"), "--workers", "1"])
    err = capsys.readouterr().err
    assert code in (0, 1), err  # the search ran to its end (1: a trial failed its gate)
    import pandas as pd

    trials = pd.concat(pd.read_parquet(f) for f in (tmp_path / "s" / "runs").glob("*.parquet"))
    assert len(trials) == 3  # every trial ran, the search's process lived on
    how = trials["axis.planner.options.how"]
    assert set(trials.loc[how == '"os_exit0"', "status"]) <= {"failed"}
    assert all("the run's process ended" in e for e in trials.loc[how == '"os_exit0"', "error"])
    assert set(trials.loc[how == '"none"', "status"]) <= {"ok"}

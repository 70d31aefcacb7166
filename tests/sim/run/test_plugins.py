"""Planners, controllers and vehicle models of others in the loop (sim/config/plugins.py,
sim/run/plugins.py): named in a scenario, run, recorded, and every way one can break
reported as the plugin's, naming it."""

from __future__ import annotations

import json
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
    with pytest.raises(RunTimeoutError, match="run abandoned after 2 s"):
        run_scenario(_scenario(_py("Hangs")), timeout=2.0)


def test_the_command_line_says_whose_error_it_is_with_exit_code_4(tmp_path: Path) -> None:
    scen = tmp_path / "s.toml"
    scen.write_text(
        f'name = "s"\n[route]\nmap = "{S_CURVE_NET}"\nstart = 300.0\n'
        f'[planner]\nkind = "python"\nentry = "{CASES}:RaisesAt"\n[planner.options]\nat = 50\n'
        '[controller]\nkind = "pure_pursuit"\n'
    )
    done = subprocess.run(
        [sys.executable, "-m", "sim.cli", "run", str(scen), "-o", str(tmp_path / "r")],
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 4, done.stderr
    lines = done.stderr.strip().splitlines()
    assert lines[0].startswith(f"ldmsim: error in planner {CASES}:RaisesAt at step 50 (t = 2.50 s)")
    assert any("plugin_cases.py" in ln for ln in lines[1:])
    assert "Traceback" not in done.stderr and not (tmp_path / "r").exists()

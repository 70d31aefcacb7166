"""Benchmark: plugins in the loop, on the 40 km M62.

- the example mid-lane planner as a plugin (``examples/plugin_planner``, with
  ``held_until``: the compiled steps between its replans) against the built-in mid-lane
  baseline, loop only, pure pursuit on the kinematic bicycle (target: within 15 %);
- a plugin controller (the example's P controller) and a plugin vehicle model (the tests'
  Euler bicycle): the per-step Python path, its cost per step;
- an FMU controller (the tests' P controller built with pythonfmu, stepped by fmpy): its
  cost per step over the per-step Python path;
- resolving a plugin: the first import and check of its entry in a fresh process
  (target: at most 50 ms added to a run).

Run as ``python -m bench.plugins``; writes JSON (``-o``). Not a test: nothing asserts a time.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from bench import machine, write_json
from sim.config import scenario as scenario_io
from sim.run.runner import run_scenario

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "plugin_planner"
MIDLANE = "ldmsim_example_plugins.planners:MidlanePlugin"


def _scenario(planner: dict[str, Any], controller: dict[str, Any], **more: Any) -> Any:
    base = scenario_io.load(ROOT / "scenarios" / "m62_midlane_pure_pursuit.toml")
    data = base.model_dump(mode="json", exclude={"source"})
    data.update(planner=planner, controller=controller, **more)
    return scenario_io.from_dict(data, base.source)


def _best(f: Any, repeat: int) -> dict[str, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return {"median": statistics.median(times), "min": min(times)}


def loops(repeat: int) -> dict[str, Any]:
    """Loop times of the built-in and plugin parts on the 40 km M62 (interleaved)."""
    pp = {"kind": "pure_pursuit"}
    cases = {
        "builtin_midlane": _scenario({"kind": "midlane"}, pp),
        "plugin_midlane": _scenario({"kind": "python", "entry": MIDLANE}, pp),
        "builtin_midlane_python_path": _scenario({"kind": "midlane"}, pp),
        "plugin_controller": _scenario(
            {"kind": "midlane"},
            {"kind": "python", "entry": "ldmsim_example_plugins.controllers:LateralP"},
        ),
        "plugin_vehicle": _scenario(
            {"kind": "midlane"},
            pp,
            vehicle={"model": "python", "entry": "tests.sim.run.plugin_cases:PointMass"},
        ),
    }
    import tempfile

    from pythonfmu.builder import FmuBuilder

    folder = Path(tempfile.mkdtemp())
    fmu = FmuBuilder.build_FMU(ROOT / "tests" / "sim" / "run" / "fmus" / "plateral.py", dest=folder)
    cases["fmu_controller"] = _scenario(
        {"kind": "midlane"},
        {"kind": "fmu", "fmu": str(fmu), "fmu_inputs": {"e": "heading_error"}},
    )
    road = run_scenario(cases["builtin_midlane"]).road
    out: dict[str, Any] = {}
    for name, sc in cases.items():
        fast = name != "builtin_midlane_python_path"
        run = run_scenario(sc, metrics=False, road=road, fast=fast)  # warm-up
        steps = int(run.result.t.size)
        out[name] = {
            "loop_s": _best(lambda sc=sc, fast=fast: run_scenario(
                sc, metrics=False, road=road, fast=fast), repeat),
            "steps": steps,
        }  # fmt: skip
        out[name]["per_step_us"] = 1e6 * out[name]["loop_s"]["min"] / steps
    # the ratio from interleaved runs: this machine's speed drifts over seconds
    pair = (cases["builtin_midlane"], cases["plugin_midlane"])
    times: tuple[list[float], list[float]] = ([], [])
    for _ in range(3 * repeat):
        for sc, acc in zip(pair, times, strict=True):
            t0 = time.perf_counter()
            run_scenario(sc, metrics=False, road=road)
            acc.append(time.perf_counter() - t0)
    out["plugin_midlane_vs_builtin"] = min(times[1]) / min(times[0])
    python_path = out["builtin_midlane_python_path"]["per_step_us"]
    for name in ("plugin_controller", "plugin_vehicle", "fmu_controller"):
        out[f"{name}_extra_per_step_us"] = out[name]["per_step_us"] - python_path
    return out


def resolution(repeat: int) -> dict[str, float]:
    """Seconds that resolving a plugin adds to loading a scenario, in fresh processes that
    have imported what a run imports anyway (the plugin's own import and check, the
    metadata look-up, the module's hash)."""
    code = (
        "import sys, time; sys.path.insert(0, {ex!r}); import sim.run.runner; "
        "from sim.config import scenario as s; p = {path!r}; "
        "import tomllib; data = tomllib.loads(open(p).read()); {edit}"
        "t = time.perf_counter(); s.from_dict(data, p); print(time.perf_counter() - t)"
    )
    path = str(ROOT / "scenarios" / "m62_midlane_pure_pursuit.toml")
    edit = f"data['planner'] = {{'kind': 'python', 'entry': {MIDLANE!r}}}; "
    times: dict[str, list[float]] = {"builtin": [], "plugin": []}
    for _ in range(repeat):
        for name, e in (("builtin", ""), ("plugin", edit)):
            done = subprocess.run(
                [sys.executable, "-c", code.format(ex=str(EXAMPLE), path=path, edit=e)],
                cwd=ROOT, capture_output=True, text=True, check=True,
            )  # fmt: skip
            times[name].append(float(done.stdout.strip()))
    out = {name: min(v) for name, v in times.items()}
    out["added_s"] = out["plugin"] - out["builtin"]
    return out


def isolation(repeat: int) -> dict[str, float]:
    """What a run with a plugin costs in a process of its own (``sim.run.isolate``: ``run``
    and ``check`` drive plugin scenarios so) against the same run in the process: the
    plugin mid-lane on 600 m of the S-curve, the fork and the pipe included."""
    from sim.config import scenario as scenario_io
    from sim.run.isolate import run_isolated
    from sim.run.runner import run_scenario

    net = ROOT / "maps" / "s_curve" / "s_curve.net.xml"
    sc = scenario_io.from_dict(
        {"name": "iso", "route": {"map": str(net), "start": 300.0, "stop": 900.0},
         "planner": {"kind": "python", "entry": MIDLANE}, "controller": {"kind": "pure_pursuit"}},
        ROOT / "iso.toml",
    )  # fmt: skip
    run_scenario(sc)
    run_isolated(sc)  # compiled and warm in both
    times: dict[str, list[float]] = {"in_process_s": [], "isolated_s": []}
    for _ in range(repeat):
        t0 = time.perf_counter()
        run_scenario(sc)
        times["in_process_s"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        run_isolated(sc)
        times["isolated_s"].append(time.perf_counter() - t0)
    out = {name: statistics.median(v) for name, v in times.items()}
    out["added_per_run_s"] = out["isolated_s"] - out["in_process_s"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_plugins.json")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    sys.path.insert(0, str(EXAMPLE))
    result = {
        "machine": machine(),
        "loops": loops(args.repeat),
        "resolution_s": resolution(args.repeat),
        "isolation": isolation(args.repeat),
        "targets": {"plugin_midlane_vs_builtin": 1.15, "resolution_added_s": 0.05},
    }
    write_json(args.output, result)


if __name__ == "__main__":
    main()

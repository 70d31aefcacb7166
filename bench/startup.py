"""Benchmark: whole-process start-up and run times of the command line.

``ldmsim --help``; ``ldmsim run`` of the 40 km mid-lane and LDM scenarios as fresh
processes (imports, road from the on-disk cache, the loop, metrics, files) with their peak
resident memory, and where the mid-lane run's imports go (``imports_run_midlane``, per
package); highway-env's ``lane-keeping-v0`` as a whole process (imports, the
environment, as many 20 Hz steps as the mid-lane run simulates).

First runs (``first_runs``), per law-model pair a shipped scenario uses, on the smoke
S-curve with an empty kernel cache: the first run as a user gets it (the ``auto`` tier of
:mod:`planner.jit`: interpreted while the kernels compile behind it), the wait for that
background compile (``ldmsim compile``), the warm run after it, and the first run
compiled in the foreground (``LDMSIM_JIT=compiled``: what compiling costs). Per-kernel
compile times (``kernel_compile_s``) come from numba's compile events in a process of
their own. Run as ``python -m bench.startup``; writes JSON (``-o``). Not a test: nothing
here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench import machine, write_json

ROOT = Path(__file__).resolve().parents[1]


def _timed(args: list[str], repeat: int, env: dict[str, str] | None = None) -> dict[str, float]:
    times, peaks = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, env=env)
        _, status, usage = os.wait4(proc.pid, 0)
        times.append(time.perf_counter() - t0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode:
            raise RuntimeError(f"{args}: exit {proc.returncode}")
        peaks.append(usage.ru_maxrss / 1024.0)  # KiB on Linux
    return {"median": statistics.median(times), "min": min(times), "peak_rss_mb": max(peaks)}


HIGHWAY = """
import gymnasium as gym, highway_env
env = gym.make("lane-keeping-v0", config={{"simulation_frequency": 20, "policy_frequency": 20}})
env.reset(seed=0)
a = env.action_space.sample() * 0.0
for _ in range({steps}):
    _, _, te, tr, _ = env.step(a)
    if te or tr:
        env.reset(seed=0)
"""
STEPS = 31879  # the 40 km mid-lane run's steps (1,594 simulated seconds at 20 Hz)
ROUNDS = 3  # whole processes of each, in turns


#: the law-model pairs of the shipped scenarios: a smoke scenario of each, and its --set
PAIRS = {
    "pure_pursuit/kinematic": ("s_curve_midlane_pure_pursuit", []),
    "stanley/kinematic": ("s_curve_midlane_stanley", []),
    "lqr/kinematic": ("s_curve_midlane_lqr", []),
    "lqr/dynamic": ("s_curve_midlane_lqr", ['vehicle.model="dynamic"']),
    "ldm+pure_pursuit/kinematic": ("s_curve_ldm_pure_pursuit", []),
}


def _empty_cache(folder: Path, tier: str | None = None) -> dict[str, str]:
    """The environment of a machine whose kernel cache (planner/numba_cache.py) is empty."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "LDMSIM_NUMBA_BASE", "LDMSIM_JIT")}  # fmt: skip
    env["NUMBA_CACHE_DIR"] = str(folder)
    if tier:
        env["LDMSIM_JIT"] = tier
    return env


def first_runs(cli: list[str], name: str, sets: list[str], work: Path) -> dict[str, Any]:
    """The first and the warm runs of one smoke scenario on an empty kernel cache."""
    smoke = str(ROOT / "scenarios" / "smoke" / f"{name}.toml")
    run = [*cli, "run", smoke, "-o", str(work / "r"), "--force",
           *(a for s in sets for a in ("--set", s))]  # fmt: skip
    env = _empty_cache(work / "numba")
    cold = _timed(run, 1, env)
    t0 = time.perf_counter()
    subprocess.run([*cli, "-q", "compile"], cwd=ROOT, env=env, check=True,
                   stdout=subprocess.DEVNULL)  # fmt: skip
    wait = time.perf_counter() - t0
    warm = _timed(run, 3, env)
    compiled = _timed(run, 1, _empty_cache(work / "numba-compiled", "compiled"))
    return {
        "scenario": name, "set": sets,
        "first_run_s": cold["median"],
        "background_compile_left_s": wait,
        "warm_run_s": warm["median"],
        "first_minus_warm_s": cold["median"] - warm["median"],
        "first_run_compiled_s": compiled["median"],
        "compiled_minus_warm_s": compiled["median"] - warm["median"],
        "peak_rss_mb": max(cold["peak_rss_mb"], warm["peak_rss_mb"]),
    }  # fmt: skip


EVENTS = """
import json, sys, time
from numba.core import event
from sim.config import scenario
from sim.run.runner import run_scenario
times, depth, t0 = {}, [0], [0.0]
class Top(event.Listener):
    def on_start(self, ev):
        if depth[0] == 0:
            t0[0] = time.perf_counter()
        depth[0] += 1
    def on_end(self, ev):
        depth[0] -= 1
        if depth[0] == 0:
            name = ev.data["dispatcher"].py_func.__qualname__.replace(".<locals>", "")
            times[name] = times.get(name, 0.0) + time.perf_counter() - t0[0]
event.register("numba:compile", Top())
for f, sets in json.loads(sys.argv[1]):
    run_scenario(scenario.load(f, [*sets, "route.duration=2.0"]))
print(json.dumps(times))
"""


def kernel_compile_times(work: Path) -> dict[str, dict[str, float]]:
    """Seconds each kernel (numba's top-level compiles, callees within) takes to compile,
    per pair's scenario, each on an empty cache after the pairs before it."""
    out: dict[str, dict[str, float]] = {}
    env = _empty_cache(work, "compiled")
    for pair, (name, sets) in PAIRS.items():
        arg = json.dumps([[str(ROOT / "scenarios" / "smoke" / f"{name}.toml"), sets]])
        done = subprocess.run([sys.executable, "-c", EVENTS, arg], cwd=ROOT, env=env,
                              check=True, capture_output=True, text=True)  # fmt: skip
        out[pair] = json.loads(done.stdout.strip().splitlines()[-1])
    return out


#: packages whose modules are ldmsim's own (one line of the import breakdown)
OWN = ("sim", "planner", "controllers")


def import_breakdown(run: list[str]) -> dict[str, Any]:
    """Seconds an ``ldmsim run`` process spends importing (``python -X importtime``, in
    the process: LDMSIM_SUPERVISE=0), per top-level package: each module's own time
    summed, so nothing counts twice. numba's includes the registries its target loads
    with the first compiled kernel; ``ldmsim`` is sim, planner and controllers."""
    env = {**os.environ, "LDMSIM_SUPERVISE": "0"}
    done = subprocess.run([sys.executable, "-X", "importtime", *run[1:]], cwd=ROOT, env=env,
                          capture_output=True, text=True, check=True)  # fmt: skip
    per: dict[str, float] = {}
    for line in done.stderr.splitlines():
        fields = line.removeprefix("import time:").split("|")
        if not line.startswith("import time:") or not fields[0].strip().isdigit():
            continue
        top = fields[2].strip().split(".")[0]
        top = "ldmsim" if top in OWN else top
        per[top] = per.get(top, 0.0) + int(fields[0]) / 1e6
    ranked = sorted(per.items(), key=lambda kv: -kv[1])
    return {
        "total_s": sum(per.values()),
        "by_package_s": dict(ranked[:12]),
        "other_s": sum(v for _, v in ranked[12:]),
    }


def main() -> None:
    """Run the benchmark and write its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_startup.json")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--first-runs", action=argparse.BooleanOptionalAction, default=True,
                        help="the first runs on an empty kernel cache (8 minutes)")  # fmt: skip
    args = parser.parse_args()
    cli = [sys.executable, "-m", "sim.cli"]
    out_dir = Path(tempfile.mkdtemp(prefix="ldmsim-bench-"))
    midlane = ROOT / "scenarios" / "m62_midlane_pure_pursuit.toml"
    ldm = ROOT / "scenarios" / "m62_ldm_pure_pursuit.toml"
    # warm caches: the kernels compiled (else the auto tier interprets), the roads cached
    subprocess.run([*cli, "-q", "compile"], check=True, stdout=subprocess.DEVNULL)
    subprocess.run([*cli, "run", str(ldm), "-o", str(out_dir / "w")], check=True)
    result: dict[str, Any] = {
        "benchmark": "startup",
        "machine": machine(),
        "help_s": _timed([*cli, "--help"], args.repeat),
        "run_midlane_s": _timed(
            [*cli, "run", str(midlane), "-o", str(out_dir / "m"), "--force"], args.repeat
        ),
        "run_ldm_s": _timed(
            [*cli, "run", str(ldm), "-o", str(out_dir / "l"), "--force"], args.repeat
        ),
        "imports_run_midlane": import_breakdown(
            [*cli, "run", str(midlane), "-o", str(out_dir / "m"), "--force"]
        ),
    }
    if args.first_runs:
        result["first_runs"] = {
            pair: first_runs(cli, name, sets, out_dir / pair.replace("/", "_"))
            for pair, (name, sets) in PAIRS.items()
        }
        result["kernel_compile_s"] = kernel_compile_times(out_dir / "events")
    try:
        import highway_env  # noqa: F401
    except ImportError:
        result["highway_env_process_s"] = None
    else:  # in turns with ldmsim's (a shared machine's speed comes and goes)
        ours, theirs = [], []
        for _ in range(ROUNDS):
            ours.append(_timed(
                [*cli, "run", str(midlane), "-o", str(out_dir / "m"), "--force"], 1)["median"])
            theirs.append(
                _timed([sys.executable, "-c", HIGHWAY.format(steps=STEPS)], 1)["median"])
        result["highway_env_process_s"] = {"median": statistics.median(theirs),
                                           "min": min(theirs), "rounds": theirs}
        result["run_midlane_in_turns_s"] = {"median": statistics.median(ours),
                                            "min": min(ours), "rounds": ours}
        result["speedup_run_midlane_vs_highway_env_process"] = statistics.median(
            t / o for t, o in zip(theirs, ours, strict=True))
        result["speedup_best_of_both"] = min(theirs) / min(ours)  # fmt: skip
    result["targets"] = {
        "help_s": 0.3,
        "speedup_run_midlane_vs_highway_env_process": 5.0,
        "peak_rss_mb": 200.0,
        "first_minus_warm_s": 3.0,
    }
    shutil.rmtree(out_dir, ignore_errors=True)
    write_json(args.output, result)


if __name__ == "__main__":
    main()

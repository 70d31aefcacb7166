"""Benchmark: the full 40 km M62 closed loop (ego only) in-process, per controller and
planner, on the compiled fast path and on the per-step Python path, against highway-env's
``lane-keeping-v0`` stepped at 20 Hz for the same simulated time (all of it, one run).

Per scenario: the loop alone (the road loaded, no metrics), one whole run (loop and
metrics, as ``ldmsim run`` does it), the metrics alone and the writing of the run's files
(Parquet and JSON). The ratios: medians against highway-env's whole run, and, on a shared
machine whose speed comes and goes, ldmsim's best run against highway-env's best stretch
(``*_best_of_both``), and *paired*: each loop timed right beside a stretch of highway-env
(``PAIRED_STEPS`` steps, its rate scaled to the same simulated time), the ratio of each
pair and their median (``loop_paired``: both sides on the machine as it was then).
Run as ``python -m bench.closed_loop``; writes JSON (``-o``). Not a test: nothing here
asserts a time.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from bench import machine, write_json
from sim.config import scenario as scenario_io
from sim.run.metrics import evaluate
from sim.run.runner import run_scenario, write_outputs

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = (
    "m62_midlane_pure_pursuit",
    "m62_midlane_stanley",
    "m62_midlane_lqr",
    "m62_ldm_pure_pursuit",  # the paper's: g1
    "m62_ldm_smooth_pure_pursuit",  # g2, lane bound
)
TARGETS = {"m62_midlane_pure_pursuit": 100.0, "m62_ldm_pure_pursuit": 80.0}
#: highway-env's steps timed beside each ldmsim loop (about as long as the loop)
PAIRED_STEPS = 400
#: highway-env's run is timed in this many stretches: on a shared machine the least
#: disturbed one gives its best rate, set beside ldmsim's best of ``--repeat`` runs
CHUNKS = 8


def _median(f: Any, repeat: int) -> dict[str, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return {"median": statistics.median(times), "min": min(times)}


def _lane_keeping() -> Any:
    """highway-env's lane-keeping-v0 at 20 Hz, reset and warm, with the action it is
    stepped with (None: not installed)."""
    try:
        import gymnasium as gym
        import highway_env  # noqa: F401  (registers the environments)
    except ImportError:
        return None
    env = gym.make(
        "lane-keeping-v0",
        config={"simulation_frequency": 20, "policy_frequency": 20},
    )
    env.reset(seed=0)
    action = env.action_space.sample() * 0.0
    for _ in range(50):  # warm-up
        env.step(action)
    return env, action


def _stretch(lane_keeping: Any, steps: int) -> float:
    """Wall time [s] of ``steps`` steps of highway-env (reset where an episode ends)."""
    env, action = lane_keeping
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset(seed=0)
    return time.perf_counter() - t0


def paired(name: str, repeat: int, env: Any) -> dict[str, Any] | None:
    """Each of ``repeat`` loops of scenario ``name`` beside a stretch of highway-env: the
    ratio of highway-env's time for the same simulated time to the loop's, per pair."""
    if env is None:
        return None
    sc = scenario_io.load(ROOT / "scenarios" / f"{name}.toml")
    first = run_scenario(sc)
    road, steps = first.road, int(first.result.t.size)
    ratios = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run_scenario(sc, metrics=False, road=road)
        loop = time.perf_counter() - t0
        same = _stretch(env, PAIRED_STEPS) * steps / PAIRED_STEPS
        ratios.append(same / loop)
    return {"ratios": ratios, "median": statistics.median(ratios), "best": max(ratios)}


def time_scenario(name: str, repeat: int) -> dict[str, Any]:
    """Loop, whole run, metrics and writing of one scenario, after one warm-up run."""
    sc = scenario_io.load(ROOT / "scenarios" / f"{name}.toml")
    first = run_scenario(sc)
    result, road = first.result, first.road
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        count = [0]

        def write() -> None:
            count[0] += 1
            write_outputs(folder / f"r{count[0]}", sc, first)

        out: dict[str, Any] = {
            "loop_s": _median(lambda: run_scenario(sc, metrics=False, road=road), repeat),
            "run_s": _median(lambda: run_scenario(sc, road=road), repeat),
            "metrics_s": _median(lambda: evaluate(result, road), repeat),
            "write_s": _median(write, repeat),
            "python_path_loop_s": _median(
                lambda: run_scenario(sc, metrics=False, road=road, fast=False), 1
            ),
        }
    simulated = float(result.t[-1] + result.dt)
    out.update(
        simulated_s=simulated,
        steps=int(result.t.size),
        route_m=float(result.s[-1] - result.s[0]),
        per_simulated_second_ms=1e3 * out["run_s"]["median"] / simulated,
    )
    return out


def time_highway_env(simulated: float, max_steps: int | None) -> dict[str, Any] | None:
    """Wall time of lane-keeping-v0 at 20 Hz (policy and simulation) for ``simulated``
    seconds, in one run (``max_steps`` caps it and extrapolates)."""
    env = _lane_keeping()
    if env is None:
        return None
    steps = int(simulated * 20)
    if max_steps is not None:
        steps = min(steps, max_steps)
    chunk = max(steps // CHUNKS, 1)
    chunks = []
    for first in range(0, steps, chunk):
        n = min(chunk, steps - first)
        chunks.append((_stretch(env, n), n))
    env[0].close()
    elapsed = sum(t for t, _ in chunks)
    per_second = elapsed / (steps / 20.0)
    best = min(t / n for t, n in chunks)  # [s a step] its least-disturbed stretch
    return {
        "steps_timed": steps,
        "elapsed_s": elapsed,
        "per_step_ms": 1e3 * elapsed / steps,
        "per_simulated_second_ms": 1e3 * per_second,
        "same_simulated_time_s": per_second * simulated,
        "best_same_simulated_time_s": best * 20.0 * simulated,
    }


def main() -> None:
    """Run the benchmark and write its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_closed_loop.json")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument(
        "--highway-steps", type=int, default=None, help="cap highway-env's steps (extrapolate)"
    )
    args = parser.parse_args()
    out: dict[str, Any] = {
        "benchmark": "closed_loop",
        "machine": machine(),
        "scenarios": {n: time_scenario(n, args.repeat) for n in SCENARIOS},
    }
    simulated = out["scenarios"]["m62_midlane_pure_pursuit"]["simulated_s"]
    hw = time_highway_env(simulated, args.highway_steps)
    out["highway_env_lane_keeping_v0"] = hw
    env = _lane_keeping()
    pairs = {n: paired(n, args.repeat, env) for n in SCENARIOS}
    if env is not None:
        env[0].close()
    if hw is not None:
        ref = hw["same_simulated_time_s"]
        best = hw["best_same_simulated_time_s"]
        out["speedup_vs_highway_env"] = {
            name: {
                "loop": ref / r["loop_s"]["median"],
                "run_with_metrics": ref / r["run_s"]["median"],
                "loop_best_of_both": best / r["loop_s"]["min"],
                "run_with_metrics_best_of_both": best / r["run_s"]["min"],
                "loop_paired": (pairs[name] or {}).get("median"),
                "loop_paired_best": (pairs[name] or {}).get("best"),
            }
            for name, r in out["scenarios"].items()
        }
        out["target_speedup"] = TARGETS
    write_json(args.output, out)


if __name__ == "__main__":
    main()

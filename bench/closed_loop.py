"""Benchmark: the full 40 km M62 closed loop (ego only, mid-lane planner) per controller,
against highway-env's ``lane-keeping-v0`` stepped at 20 Hz for the same simulated time.

Run as ``python -m bench.closed_loop``; writes JSON (``-o``). Not a test: nothing here
asserts a time.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

from bench import machine, write_json
from sim.config import scenario as scenario_io
from sim.run.runner import run_scenario

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = ("pure_pursuit", "stanley", "lqr")


def time_controller(name: str, repeat: int) -> dict[str, Any]:
    """Median and min wall time of full-route runs, after one warm-up run."""
    sc = scenario_io.load(ROOT / "scenarios" / f"m62_midlane_{name}.toml")
    first = run_scenario(sc, metrics=False)
    result, road = first.result, first.road
    times = []
    for _ in range(repeat):  # the loop only: the road is loaded, no metrics
        t0 = time.perf_counter()
        run_scenario(sc, metrics=False, road=road)
        times.append(time.perf_counter() - t0)
    simulated = float(result.t[-1] + result.dt)
    return {
        "run_s": {"median": statistics.median(times), "min": min(times)},
        "simulated_s": simulated,
        "steps": int(result.t.size),
        "route_m": float(result.s[-1] - result.s[0]),
        "per_simulated_second_ms": 1e3 * statistics.median(times) / simulated,
        "target_run_s": 0.5,
    }


def time_highway_env(simulated: float, max_steps: int) -> dict[str, Any] | None:
    """Wall time per simulated second of lane-keeping-v0 at 20 Hz (policy and simulation)."""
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
    steps = min(max_steps, int(simulated * 20))
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset(seed=0)
    elapsed = time.perf_counter() - t0
    env.close()
    per_second = elapsed / (steps / 20.0)
    return {
        "steps_timed": steps,
        "per_step_ms": 1e3 * elapsed / steps,
        "per_simulated_second_ms": 1e3 * per_second,
        "same_simulated_time_s_extrapolated": per_second * simulated,
    }


def main() -> None:
    """Run the benchmark and write its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_closed_loop.json")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--highway-steps", type=int, default=4000)
    args = parser.parse_args()
    out: dict[str, Any] = {
        "benchmark": "closed_loop",
        "machine": machine(),
        "controllers": {c: time_controller(c, args.repeat) for c in CONTROLLERS},
    }
    simulated = out["controllers"]["pure_pursuit"]["simulated_s"]
    hw = time_highway_env(simulated, args.highway_steps)
    out["highway_env_lane_keeping_v0"] = hw
    if hw is not None:
        ours = max(c["per_simulated_second_ms"] for c in out["controllers"].values())
        out["speedup_vs_highway_env"] = hw["per_simulated_second_ms"] / ours
        out["target_speedup"] = 10.0
    write_json(args.output, out)


if __name__ == "__main__":
    main()

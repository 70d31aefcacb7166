"""Benchmark: one LDM replan (curvature input, offsets, clothoids, sampling) and the full
40 km LDM closed loop (driver-8 P, pure pursuit).

Run as ``python -m bench.planner`` (as a script its name would hide the ``planner``
package). Writes JSON (``-o``). Not a test: nothing here asserts a time. A replan is timed from the
lane measurement to the sampled world-frame path; the lane camera is not included.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench import machine, write_json
from planner.ldm import LDMPlanner
from planner.types import LaneModel, PlannedPath, VehicleState
from sim.config import scenario as scenario_io
from sim.run.loop import run
from sim.run.runner import setup

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "m62_ldm_pure_pursuit.toml"


def main() -> None:
    """Run the benchmark and write its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_planner.json")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    s = setup(scenario_io.load(SCENARIO))
    assert isinstance(s.planner, LDMPlanner)
    planner = s.planner
    replans: list[float] = []
    calls: list[tuple[int, VehicleState, LaneModel]] = []
    inner = planner._replan

    def timed(
        k: int, state: VehicleState, lane: LaneModel, zero: bool = False
    ) -> PlannedPath | None:
        t0 = time.perf_counter()
        out = inner(k, state, lane, zero)
        replans.append(time.perf_counter() - t0)
        calls.append((k, state, lane))
        return out

    run(s.road, planner, s.controller, s.model, s.vehicle, s.sensor, s.loop)  # warm-up
    planner._replan = timed  # type: ignore[method-assign,assignment]
    result = run(s.road, planner, s.controller, s.model, s.vehicle, s.sensor, s.loop)
    planner._replan = inner  # type: ignore[method-assign]
    loops = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        run(s.road, planner, s.controller, s.model, s.vehicle, s.sensor, s.loop)
        loops.append(time.perf_counter() - t0)
    # the same replans again, back to back: the planner's own cost without the loop's
    # cache traffic between them (the origin comes from the path each replan made)
    replay: list[float] = []
    for _ in range(5):
        planner.reset()
        for k, state, lane in calls:
            if planner._path is not None:  # the loop has located the car on it each step
                planner._path.locate(state.x, state.y)
            t0 = time.perf_counter()
            planned = inner(k, state, lane, False)
            replay.append(time.perf_counter() - t0)
            planner._path = planned
    us = np.array(replans) * 1e6
    us_replay = np.array(replay) * 1e6
    out: dict[str, Any] = {
        "benchmark": "planner",
        "machine": machine(),
        "replan_us": {
            "count": int(us.size),
            "p50": float(np.percentile(us, 50)),
            "p99": float(np.percentile(us, 99)),
            "max": float(us.max()),
            "measured": "inside the closed loop, one timing per replan of a full-route run",
        },
        "replan_replay_us": {
            "count": int(us_replay.size),
            "p50": float(np.percentile(us_replay, 50)),
            "p99": float(np.percentile(us_replay, 99)),
            "measured": "the run's replans repeated back to back (5 times)",
        },
        "target_replan_us": {"p50": 50.0, "p99": 200.0},
        "closed_loop_s": {"median": statistics.median(loops), "min": min(loops)},
        "simulated_s": float(result.t[-1] + result.dt),
        "target_closed_loop_s": 0.5,
    }
    write_json(args.output, out)


if __name__ == "__main__":
    main()

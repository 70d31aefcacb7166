"""Benchmark: one LDM replan (curvature input, offsets, path, sampling) and the full 40 km
LDM closed loop (driver-8 P, pure pursuit), for the paper's G1 path and the smooth g2 one.

Run as ``python -m bench.planner`` (as a script its name would hide the ``planner``
package). Writes JSON (``-o``). Not a test: nothing here asserts a time. A replan is timed
by the planner's own log, from the lane measurement to the sampled world-frame path; the
lane camera is not included.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from bench import machine, write_json
from planner.clothoid import FitFailure
from planner.ldm import LDMPlanner
from planner.types import LaneModel, PlannedPath, PlanStep, VehicleState
from sim.config import scenario as scenario_io
from sim.config.scenario import Scenario
from sim.run.assemble import setup
from sim.run.loop import Simulation
from sim.run.runner import run_scenario
from sim.world.road import Road

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "m62_ldm_pure_pursuit.toml"  # the paper's: g1
SMOOTH = ROOT / "scenarios" / "m62_ldm_smooth_pure_pursuit.toml"  # g2, lane bound


class _Recording:
    """A planner that records the inputs of every replan of the planner it wraps."""

    def __init__(self, inner: LDMPlanner) -> None:
        self.inner = inner
        self.inputs: list[tuple[int, VehicleState, LaneModel]] = []

    def reset(self) -> None:
        self.inner.reset()
        self.inputs = []

    def replan_now(self) -> None:
        self.inner.replan_now()

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        seen: list[LaneModel] = []

        def remember() -> LaneModel:
            seen.append(measure())
            return seen[-1]

        step = self.inner.plan(k, state, remember)
        if step.replanned:
            self.inputs.append((k, state, seen[-1]))
        return step


def _replan_inputs(sc: Scenario, road: Road) -> list[tuple[int, VehicleState, LaneModel]]:
    s = setup(sc, road=road)
    assert isinstance(s.planner, LDMPlanner)
    rec = _Recording(s.planner)
    Simulation(
        s.road, rec, s.controller, s.model, s.vehicle, s.sensor,
        dt=sc.dt, route=sc.route, speed=sc.speed,
    ).run()  # fmt: skip
    return rec.inputs


def _preset(path: Path, repeat: int) -> dict[str, Any]:
    """Replan times (in the loop and replayed) and the loop time of one LDM scenario."""
    sc = scenario_io.load(path)
    road = run_scenario(sc, metrics=False).road  # warm-up: road, kernels
    s = setup(sc, road=road)
    assert isinstance(s.planner, LDMPlanner)
    planner = s.planner
    planner.record = True  # the log keeps each replan's wall time and inputs
    sim = Simulation(
        s.road, planner, s.controller, s.model, s.vehicle, s.sensor,
        dt=sc.dt, route=sc.route, speed=sc.speed,
    )  # fmt: skip
    result = sim.run()
    replans = [r.elapsed_s for r in planner.log]
    loops = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run_scenario(sc, metrics=False, road=road)
        loops.append(time.perf_counter() - t0)
    # the same replans again, back to back: the planner's own cost without the loop's
    # cache traffic between them (the origin comes from the path each replan made)
    inputs = _replan_inputs(sc, road)
    replay: list[float] = []
    for _ in range(5):
        planner.reset()
        previous: PlannedPath | None = None
        for k, state, lane in inputs:
            if previous is not None:  # the loop has located the car on it each step
                previous.locate(state.x, state.y)
            t0 = time.perf_counter()
            planned = planner.plan_path(k, state, lane, previous)
            replay.append(time.perf_counter() - t0)
            previous = None if isinstance(planned, FitFailure) else planned
    us = np.array(replans) * 1e6
    us_replay = np.array(replay) * 1e6
    return {
        "scenario": path.name,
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
        "closed_loop_s": {"median": statistics.median(loops), "min": min(loops)},
        "simulated_s": float(result.t[-1] + result.dt),
    }


def main() -> None:
    """Run the benchmark and write its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_planner.json")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    g1 = _preset(SCENARIO, args.repeat)
    g2 = _preset(SMOOTH, args.repeat)
    out: dict[str, Any] = {
        "benchmark": "planner",
        "machine": machine(),
        "g1": g1,
        "g2": g2,
        "g2_loop_over_g1": g2["closed_loop_s"]["median"] / g1["closed_loop_s"]["median"],
        "target_replan_us": {"g1_p50": 50.0, "g1_p99": 200.0, "g2_p99": 200.0},
        "target_g2_loop_over_g1": 1.5,
    }
    write_json(args.output, out)


if __name__ == "__main__":
    main()

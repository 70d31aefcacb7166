"""Benchmark: what a step of the 40 km M62 mid-lane run costs, by part.

The run's own record is replayed (each step from its recorded state, on the path it
followed) through the functions the loop's kernel calls, one part at a time, compiled:
the record (the state and where on the path), the loop's path search, the steering law,
the speed law (with the envelope's two look-ups), the grip demand, the model's step and,
every ``STOP_CHECK_EVERY`` steps, the road check; the empty replay is subtracted. Beside
them: the loop's kernels per step as the run calls them (the held-path kernel, and the
compiled replans: camera, plan and held steps, :mod:`sim.run.replans`), and the Python
work per replan left around them: the run's loop less its kernels. Run as
``python -m bench.step_parts``; writes JSON (``-o``). Not a test: nothing here asserts a
time.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

import numba
import numpy as np

from bench import least, machine, write_json
from controllers.laws import pure_pursuit_law, speed_law
from planner.kernels import locate_py
from sim.config import scenario as scenario_io
from sim.run import fast, replans
from sim.run.assemble import setup
from sim.run.held import check_lane
from sim.run.loop import Simulation
from sim.run.step import STOP_CHECK_EVERY, interp
from sim.world.polyline import locate_near_py
from sim.world.vehicle import kinematic_grip, kinematic_step

ROOT = Path(__file__).resolve().parents[1]
PARTS = ("record", "path search", "steering law", "speed law", "grip", "model step",
         "road check")  # fmt: skip


@numba.njit(cache=False)
def _replay(
    part: int, X: Any, which: Any, start: Any, rows: Any, ctl: Any, veh: Any, speed: Any,
    s_grid: Any, v_grid: Any, a_grid: Any, centre: Any, ds: float, lane: Any, out: Any,
) -> float:  # fmt: skip
    """The run's steps replayed through one part (-1: none); returns a checksum."""
    n = X.shape[0]
    memo, mi = np.zeros(5), np.zeros(1, dtype=np.int64)
    check = np.array([0.9, 0.0, -1e300])
    acc, last, hint = 0.0, -1, 0
    for k in range(n):
        p = which[k]
        if p != last:  # a new path: its search starts afresh
            memo[0], last, hint = 0.0, p, 0
        a, b = start[p], start[p + 1]
        px, py, ph, pk = rows[1, a:b], rows[2, a:b], rows[3, a:b], rows[4, a:b]
        x, y, yaw, v, steer = X[k, 0], X[k, 1], X[k, 2], X[k, 3], X[k, 4]
        if part == 0:
            for j in range(5):
                out[k, j] = X[k, j]
            out[k, 5], out[k, 6] = float(k), x
        elif part == 1:
            i, t, e = locate_py(px, py, x, y, hint, memo, mi)
            hint = i
            acc += t + e
        elif part == 2:
            command, hint = pure_pursuit_law(
                ctl, x, y, yaw, v, 0.0, 0.0, steer, px, py, ph, pk, 1.0, hint, memo, mi
            )
            acc += command
        elif part == 3:
            s = k * 1.25
            acc += speed_law(v, interp(s, s_grid, v_grid), interp(s, s_grid, a_grid),
                             speed[0], speed[1])  # fmt: skip
        elif part == 4:
            acc += kinematic_grip(X[k], 0.1, veh)
        elif part == 5:
            nxt = kinematic_step(X[k], 0.01, 0.1, veh, 0.05)
            acc += nxt[0]
        elif part == 6 and k % 20 == 0:
            s_new, d_new, found = locate_near_py(centre[0], centre[1], centre[2], centre[3],
                                                 ds, x, y, check[2] if k else 0.0)  # fmt: skip
            if found:
                acc += check_lane(s_new, d_new, 1e300, ds, lane, check)
    return acc


def main() -> None:
    """Run the benchmark and write its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_step_parts.json")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    sc = scenario_io.load(ROOT / "scenarios" / "m62_midlane_pure_pursuit.toml")
    s = setup(sc)
    kernel_s: list[float] = []
    held, fused = fast.held_kernel, replans.replan_kernel

    def timed(make: Any) -> Any:
        return lambda law, model: timed_kernel(make(law, model))

    def timed_kernel(k: Any) -> Any:

        def call(*a: Any) -> Any:
            t0 = time.perf_counter()
            out = k(*a)
            kernel_s.append(time.perf_counter() - t0)
            return out

        return call

    def loop() -> Simulation:
        sim = Simulation(s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor,
                         dt=sc.dt, route=sc.route, speed=sc.speed)  # fmt: skip
        sim.run()
        return sim

    sim = loop()  # warm
    loops, kernels = [], []
    fast.held_kernel, replans.replan_kernel = timed(held), timed(fused)
    try:
        for _ in range(args.repeat):
            kernel_s.clear()
            t0 = time.perf_counter()
            sim = loop()
            loops.append(time.perf_counter() - t0)
            kernels.append(sum(kernel_s))
    finally:
        fast.held_kernel, replans.replan_kernel = held, fused
    rec, fp = sim.record, sim.fast
    assert fp is not None
    n = sim.k
    sizes = np.array([p.s.size for p in sim.paths], dtype=np.int64)
    start = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
    rows = np.ascontiguousarray(np.concatenate([p.rows for p in sim.paths], axis=1))
    X = np.ascontiguousarray(rec.X[:n])
    which = np.ascontiguousarray(rec.path_no[:n])
    out = np.empty((n, 7))
    inputs = (X, which, start, rows, fp.ctl, fp.veh, fp.speed, fp.s_grid, fp.v_grid,
              fp.a_grid, fp.centre, fp.ds, fp.lane, out)  # fmt: skip
    for part in range(-1, len(PARTS)):
        _replay(part, *inputs)  # compiled once
    empty = least(lambda: _replay(-1, *inputs), args.repeat)[0]
    parts = {name: max(least(lambda i=i: _replay(i, *inputs), args.repeat)[0] - empty, 0.0)
             * 1e9 / n for i, name in enumerate(PARTS)}  # fmt: skip
    n_replans = int(np.sum(rec.new[:n]))
    loop_s, kernel_total = statistics.median(loops), statistics.median(kernels)
    write_json(args.output, {
        "benchmark": "step_parts",
        "machine": machine(),
        "scenario": "m62_midlane_pure_pursuit",
        "steps": n,
        "replans": n_replans,
        "part_ns_per_step": parts,
        "parts_sum_ns_per_step": sum(parts.values()),
        "replay_overhead_ns_per_step": empty * 1e9 / n,
        "loop_s": loop_s,
        "kernels_s": kernel_total,
        "kernels_ns_per_step": kernel_total * 1e9 / n,
        "per_replan_outside_kernels_us": (loop_s - kernel_total) * 1e6 / n_replans,
        "road_check_every_steps": STOP_CHECK_EVERY,
    })  # fmt: skip


if __name__ == "__main__":
    main()

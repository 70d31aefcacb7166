"""Benchmark: SBFT competition tests driven by ldmsim (the issue's bound: at most 50 ms of
execution per valid test on competition-like roads, 200 m map, 70 km/h, 100-600 m).

- ``execution_ms``: per valid test, from its points to its outcome and records (the
  road interpolated, checked and built, the run, the oracle and the 10 Hz records), the
  default system under test (mid-lane, pure pursuit, dynamic bicycle with Fiala tyres);
  mean, median, 95th percentile and max over ``--tests`` roads (random walks of 20-30 m
  steps turning up to 0.45 rad, seeded; the valid ones of 100-600 m kept);
- ``beamng_s_per_test``: the competition's recorded figure for BeamNG.tech (about 53 s
  of wall time a test, 0.42x real time), and ``speedup`` against it;
- ``generate``: a whole ``ldmsim sbft generate`` in this process with a generator that
  spends no time of its own (it replays the same roads): valid tests per hour, and the
  generator's share of the wall time (``generation_real_times`` over the wall).

The first test compiles the loop (numba, cached on disk): it is left out of the
figures and given as ``first_test_s``. Run as ``python -m bench.sbft``; writes JSON
(``-o``). Not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench import machine, write_json

BEAMNG_S_PER_TEST = 53.0  # [s] wall per test, the competition's recorded fixtures

REPLAY = """
import json
from code_pipeline.tests_generation import RoadTestFactory


class Replay:
    def __init__(self, executor=None, map_size=None):
        self.executor = executor
        self.roads = json.load(open({path!r}))

    def start(self):
        for points in self.roads:
            if self.executor.is_over():
                return
            self.executor.execute_test(RoadTestFactory.create_road_test(points))
"""


def roads(n: int, seed: int) -> list[list[tuple[float, float]]]:
    """``n`` valid competition-like roads in a 200 m map, seeded: random walks of 20-30 m
    steps that turn up to 0.45 rad, turning back towards the map's centre near its edge
    (so that they wind and reach 600 m); kept in equal numbers from five length bands
    between 100 and 600 m."""
    from sim.ecosystem.sbft import road as sbft_road

    rng = np.random.default_rng(seed)
    bands: list[list[list[tuple[float, float]]]] = [[] for _ in range(5)]  # 100-200 .. 500-600 m
    per = math.ceil(n / len(bands))
    tries = 0
    while sum(min(len(b), per) for b in bands) < n and tries < 200_000:
        tries += 1
        x, y = rng.uniform(30.0, 170.0, 2)
        heading = rng.uniform(-math.pi, math.pi)
        points = [(float(x), float(y))]
        target = rng.uniform(100.0, 650.0)
        walked = 0.0
        while walked < target and len(points) < 60:
            to_centre = math.atan2(100.0 - y, 100.0 - x)
            off = math.remainder(to_centre - heading, 2 * math.pi)
            near_edge = min(x, y, 200.0 - x, 200.0 - y) < 45.0
            turn = float(np.clip(off, -0.45, 0.45)) if near_edge else rng.uniform(-0.45, 0.45)
            heading += turn
            step = rng.uniform(20.0, 30.0)
            x, y = x + step * math.cos(heading), y + step * math.sin(heading)
            points.append((float(x), float(y)))
            walked += step
        checked = sbft_road.check(points, 200.0)
        if not checked.valid:
            continue
        length = sbft_road.road_length(checked.nodes)
        band = int((length - 100.0) // 100.0)
        if 0 <= band < len(bands) and len(bands[band]) < per:
            bands[band].append(points)
    return [p for b in bands for p in b][:n]  # fewer where long roads are rarely valid


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-o", "--output", default="results/bench_sbft.json")
    ap.add_argument("--tests", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    from sim.ecosystem.sbft import road as sbft_road
    from sim.ecosystem.sbft.execute import execute, sut_table
    from sim.ecosystem.sbft.generate import Options, generate

    pool = roads(args.tests + 1, args.seed)
    if len(pool) < 2:
        raise SystemExit("no valid road was drawn")
    sut, source = sut_table(None, 70.0)
    times: list[float] = []
    lengths: list[float] = []
    outcomes: dict[str, int] = {}
    first = 0.0
    for k, points in enumerate(pool):
        t0 = time.perf_counter()
        checked = sbft_road.check(points, 200.0)
        done = execute(checked.nodes, sut, source, 0.95)
        took = time.perf_counter() - t0
        if k == 0:
            first = took
            continue
        times.append(1000.0 * took)
        lengths.append(sbft_road.road_length(checked.nodes))
        outcomes[done.outcome] = outcomes.get(done.outcome, 0) + 1
    times_sorted = sorted(times)
    mean_ms = statistics.fmean(times)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "roads.json").write_text(json.dumps(pool[1:]))
        (folder / "replay_gen.py").write_text(REPLAY.format(path=str(folder / "roads.json")))
        t0 = time.perf_counter()
        ex = generate("replay_gen", "Replay", folder / "out", Options(test_budget=len(pool) - 1),
                      str(folder))  # fmt: skip
        wall = time.perf_counter() - t0
        stats = ex.stats
        sys.modules.pop("replay_gen", None)
    result: dict[str, Any] = {
        "machine": machine(),
        "tests": len(times),
        "road_length_m": {
            "min": min(lengths),
            "mean": statistics.fmean(lengths),
            "max": max(lengths),
        },
        "outcomes": outcomes,
        "first_test_s": first,
        "execution_ms": {
            "mean": mean_ms,
            "median": statistics.median(times),
            "p95": times_sorted[int(0.95 * (len(times_sorted) - 1))],
            "max": times_sorted[-1],
        },
        "beamng_s_per_test": BEAMNG_S_PER_TEST,
        "speedup": BEAMNG_S_PER_TEST / (mean_ms / 1000.0),
        "generate": {
            "valid_tests": stats.valid,
            "wall_s": wall,
            "valid_tests_per_hour": 3600.0 * stats.valid / wall,
            "generator_share": sum(stats.generation_real_s) / wall,
            "execution_share": sum(stats.execution_real_s) / wall,
        },
    }
    write_json(args.output, result)
    print(json.dumps({k: v for k, v in result.items() if k != "machine"}, indent=1))


if __name__ == "__main__":
    main()

"""Benchmark: building the Road of the 40 km Main Road 62 net, uncached and cached.

Run as ``python -m bench.road``; writes JSON (``-o``). Not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bench import machine, write_json
from sim.world.road import _LOADED, Road

NET = Path(__file__).resolve().parents[1] / "maps" / "m62" / "m62.net.xml"


def _times(fn: Callable[[], object], repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def main() -> None:
    """Run the benchmark and write its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_road.json")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        os.environ["LDMSIM_CACHE"] = cache
        Road.from_net(NET, cache=False)  # warm-up: imports, pyproj, sumolib
        uncached = _times(lambda: Road.from_net(NET, cache=False), args.repeat)
        Road.from_net(NET)  # fills the cache

        def from_disk() -> None:
            _LOADED.clear()  # the on-disk cache, not the roads this process has read
            Road.from_net(NET)

        cached = _times(from_disk, args.repeat)
        road = Road.from_net(NET)
        in_process = _times(lambda: Road.from_net(NET), args.repeat)
        track_x, track_y = road.to_xy(np.linspace(0.0, road.length, 32_000), 0.8)
        track = _times(lambda: road.to_frenet_track(track_x, track_y), args.repeat)
        rng = np.random.default_rng(0)
        s = rng.uniform(0.0, road.length, 100_000)
        d = rng.uniform(-3.0, 3.0, s.size)
        x, y = road.to_xy(s, d)
        frenet = _times(lambda: road.to_frenet(x, y), args.repeat)
    result = {
        "benchmark": "road_build",
        "net": str(NET.relative_to(NET.parents[2])),
        "route_length_m": road.length,
        "machine": machine(),
        "road_build_uncached_s": {"median": statistics.median(uncached), "min": min(uncached)},
        "road_build_cached_s": {"median": statistics.median(cached), "min": min(cached)},
        "road_again_in_process_s": {
            "median": statistics.median(in_process),
            "min": min(in_process),
        },
        "to_frenet_100k_points_s": {"median": statistics.median(frenet), "min": min(frenet)},
        "to_frenet_track_32k_points_s": {"median": statistics.median(track), "min": min(track)},
        "target_road_build_s": 0.5,
    }
    write_json(args.output, result)


if __name__ == "__main__":
    main()

"""Benchmark: the full 40 km LDM run with SUMO background traffic (about 50 vehicles),
and the same run ego-only, on one core.

Run as ``python -m bench.traffic``; writes JSON (``-o``). Not a test: nothing here asserts
a time. Each figure is the wall time of ``run_scenario`` minus nothing: set-up (road from
the cache, SUMO start, route file) and metrics included.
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


def _time(sc: scenario_io.Scenario, repeat: int) -> tuple[list[float], dict[str, Any]]:
    run_scenario(sc)  # warm-up
    times: list[float] = []
    metrics: dict[str, Any] = {}
    for _ in range(repeat):
        t0 = time.perf_counter()
        metrics = run_scenario(sc).metrics
        times.append(time.perf_counter() - t0)
    return times, metrics


def main() -> None:
    """Run the benchmark and write its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_traffic.json")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    traffic = scenario_io.load(ROOT / "scenarios" / "m62_ldm_traffic.toml")
    ego_only = traffic.model_copy(
        update={"traffic": traffic.traffic.model_copy(update={"enabled": False})}
    )
    t_traffic, m = _time(traffic, args.repeat)
    t_ego, _ = _time(ego_only, args.repeat)
    out = {
        "benchmark": "traffic",
        "machine": machine(),
        "with_traffic_s": {"median": statistics.median(t_traffic), "min": min(t_traffic)},
        "ego_only_s": {"median": statistics.median(t_ego), "min": min(t_ego)},
        "vehicles_in_simulation_mean": m.get("traffic_vehicles_in_simulation_mean"),
        "oncoming_passings": m.get("oncoming_passings"),
        "collisions": m.get("collisions_sumo", 0) + m.get("collisions_footprint", 0),
        "target_with_traffic_s": 5.0,
    }
    write_json(args.output, out)


if __name__ == "__main__":
    main()

"""Benchmark: sweep throughput serial, with 2 local workers and with Dask (2 workers), and
a 100-run retrigger sweep on the full M62 on 2 cores.

Run as ``python -m bench.sweep``; writes JSON (``-o``). Not a test: nothing here asserts a
time.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

from bench import machine, write_json
from sim.batch.sweep import expand, run_sweep

ROOT = Path(__file__).resolve().parents[1]


def _sweep_file(folder: Path, periods: list[int]) -> Path:
    f = folder / "retrigger100.toml"
    base = ROOT / "scenarios" / "m62_ldm_pure_pursuit.toml"
    f.write_text(
        f'[sweep]\nname = "retrigger100"\nbase = "{base}"\n[axes]\n"planner.period" = {periods}\n'
    )
    return f


def _timed(f: Path, out: Path, workers: int, executor: str) -> dict[str, Any]:
    exp = expand(f)
    t0 = time.perf_counter()
    counts = run_sweep(exp, out, workers=workers, executor=executor)
    elapsed = time.perf_counter() - t0
    return {
        "runs": len(exp.runs),
        "ok": counts["ok"],
        "elapsed_s": elapsed,
        "runs_per_minute": 60.0 * len(exp.runs) / elapsed,
    }


def main() -> None:
    """Run the benchmark and write its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_sweep.json")
    parser.add_argument("--runs", type=int, default=40, help="runs of the throughput sweeps")
    args = parser.parse_args()
    out: dict[str, Any] = {
        "benchmark": "sweep",
        "machine": machine(),
    }
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        small = _sweep_file(folder, [10 + i for i in range(args.runs)])
        warm = folder / "warm"
        warm.mkdir()
        _timed(_sweep_file(warm, [7]), folder / "warm_out", 1, "local")  # imports, caches
        out["serial"] = _timed(small, folder / "serial", 1, "local")
        out["local_2_workers"] = _timed(small, folder / "local2", 2, "local")
        out["dask_2_workers"] = _timed(small, folder / "dask2", 2, "dask")
        out["dask_2_workers"]["note"] = "includes starting and stopping the LocalCluster"
        base = out["serial"]["runs_per_minute"]
        out["scaling_efficiency_local_2"] = out["local_2_workers"]["runs_per_minute"] / (2 * base)
        out["scaling_efficiency_dask_2"] = out["dask_2_workers"]["runs_per_minute"] / (2 * base)
        big = folder / "big"
        big.mkdir()
        f100 = _sweep_file(big, list(range(5, 105)))
        out["retrigger_100_runs_2_workers"] = _timed(f100, folder / "r100", 2, "local")
        suite = ROOT / "scenarios" / "sweeps" / "suite_midlane.toml"
        out["suite_midlane_2_workers"] = _timed(suite, folder / "suite", 2, "local")
    out["targets"] = {
        "scaling_efficiency_2_cores": 0.85,
        "retrigger_100_runs_s": 120.0,
        "suite_midlane_s": 120.0,
    }
    write_json(args.output, out)


if __name__ == "__main__":
    main()

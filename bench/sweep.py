"""Benchmark: sweep throughput serial, with 2 local workers and with Dask (2 workers) on
the same full-M62 LDM runs (scaling), a 100-run retrigger sweep on the full M62 on 2
cores, the road suite, and memory over a long sweep: ``ldmsim sweep`` of
``--memory-runs`` (10,000) short runs as a process, its processes' resident memory
sampled from ``/proc`` and compared between the first and the last tenth of the runs.

Run as ``python -m bench.sweep``; writes JSON (``-o``). Not a test: nothing here asserts a
time.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import threading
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


def _rss_mb(root: int) -> dict[str, float]:
    """Resident memory [MB] of a process (``parent``) and of the largest of its
    children (``worker``), from Linux's ``/proc``."""
    out = {"parent": 0.0, "worker": 0.0}
    pids = [(root, "parent")]
    while pids:
        pid, role = pids.pop()
        try:
            with open(f"/proc/{pid}/status") as f:
                kb = next(int(line.split()[1]) for line in f if line.startswith("VmRSS"))
            with open(f"/proc/{pid}/task/{pid}/children") as f:
                pids += [(int(c), "worker") for c in f.read().split()]
        except (OSError, StopIteration):
            continue
        out[role] = max(out[role], kb / 1024.0)
    return out


def memory_sweep(folder: Path, runs: int, workers: int) -> dict[str, Any]:
    """RSS of ``ldmsim sweep`` (parent and workers) over ``runs`` smoke runs (the S-curve
    mid-lane baseline, a seed per run), sampled every 0.2 s."""
    base = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"
    f = folder / "memory.toml"
    f.write_text(
        f'[sweep]\nname = "memory"\nbase = "{base}"\n[axes]\n'
        f"seed = {{ range = [0, {runs - 1}, 1] }}\n"
    )
    out = folder / "memory_out"
    cmd = [sys.executable, "-m", "sim.cli", "-q", "sweep", str(f), "-o", str(out)]
    cmd += ["--workers", str(workers), "--no-progress"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    samples: list[tuple[int, dict[str, float]]] = []  # (rows done, RSS)

    def watch() -> None:
        from sim.batch.sweep import done_keys

        while proc.poll() is None:
            rss = _rss_mb(proc.pid)
            try:
                done = len(done_keys(out))
            except Exception:  # a part being swapped in: the next sample
                continue
            samples.append((done, rss))
            time.sleep(0.2)

    t = threading.Thread(target=watch, daemon=True)
    t.start()
    proc.wait()
    t.join()
    elapsed = time.perf_counter() - t0

    def peak(rows: list[dict[str, float]], role: str) -> float | None:
        return max(r[role] for r in rows) if rows else None

    early = [r for d, r in samples if 0 < d <= runs // 10]
    late = [r for d, r in samples if d >= runs - runs // 10]
    deciles = {
        f"{10 * i}%": peak(
            [r for d, r in samples if runs * (i - 1) / 10 < d <= runs * i / 10], "worker"
        )
        for i in range(1, 11)
    }
    return {
        "runs": runs,
        "workers": workers,
        "elapsed_s": elapsed,
        "runs_per_minute": 60.0 * runs / elapsed,
        "worker_rss_mb_by_decile_of_runs": deciles,
        "worker_rss_mb": {"first_tenth": peak(early, "worker"), "last_tenth": peak(late, "worker")},
        "parent_rss_mb": {"first_tenth": peak(early, "parent"), "last_tenth": peak(late, "parent")},
        "samples": len(samples),
        "exit_code": proc.returncode,
    }


def main() -> None:
    """Run the benchmark and write its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_sweep.json")
    parser.add_argument("--runs", type=int, default=40, help="runs of the throughput sweeps")
    parser.add_argument("--memory-runs", type=int, default=10_000, help="0: no memory sweep")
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
        if args.memory_runs:
            out["memory_sweep"] = memory_sweep(folder, args.memory_runs, 2)
    out["targets"] = {
        "scaling_efficiency_2_cores": 0.9,
        "m62_ldm_runs_per_minute_2_workers": 1000.0,
        "retrigger_100_runs_s": 120.0,
        "suite_midlane_s": 120.0,
        "memory": "flat: the last tenth's RSS as the first's",
    }
    write_json(args.output, out)


if __name__ == "__main__":
    main()

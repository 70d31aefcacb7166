"""Benchmark: whole-process start-up and run times of the command line.

``ldmsim --help``; ``ldmsim run`` of the 40 km mid-lane and LDM scenarios as fresh
processes (imports, road from the on-disk cache, the loop, metrics, files) with their peak
resident memory, the LDM one also with the numba cache emptied first (what the first run
on a machine pays); highway-env's ``lane-keeping-v0`` as a whole process (imports, the
environment, as many 20 Hz steps as the mid-lane run simulates). Run as
``python -m bench.startup``; writes JSON (``-o``). Not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench import machine, write_json

ROOT = Path(__file__).resolve().parents[1]


def _timed(args: list[str], repeat: int, env: dict[str, str] | None = None) -> dict[str, float]:
    times, peaks = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, env=env)
        _, status, usage = os.wait4(proc.pid, 0)
        times.append(time.perf_counter() - t0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode:
            raise RuntimeError(f"{args}: exit {proc.returncode}")
        peaks.append(usage.ru_maxrss / 1024.0)  # KiB on Linux
    return {"median": statistics.median(times), "min": min(times), "peak_rss_mb": max(peaks)}


HIGHWAY = """
import gymnasium as gym, highway_env
env = gym.make("lane-keeping-v0", config={{"simulation_frequency": 20, "policy_frequency": 20}})
env.reset(seed=0)
a = env.action_space.sample() * 0.0
for _ in range({steps}):
    _, _, te, tr, _ = env.step(a)
    if te or tr:
        env.reset(seed=0)
"""
STEPS = 31879  # the 40 km mid-lane run's steps (1,594 simulated seconds at 20 Hz)


def main() -> None:
    """Run the benchmark and write its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_startup.json")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    cli = [sys.executable, "-m", "sim.cli"]
    out_dir = Path(tempfile.mkdtemp(prefix="ldmsim-bench-"))
    midlane = ROOT / "scenarios" / "m62_midlane_pure_pursuit.toml"
    ldm = ROOT / "scenarios" / "m62_ldm_pure_pursuit.toml"
    subprocess.run([*cli, "run", str(ldm), "-o", str(out_dir / "w")], check=True)  # warm caches
    result: dict[str, Any] = {
        "benchmark": "startup",
        "machine": machine(),
        "help_s": _timed([*cli, "--help"], args.repeat),
        "run_midlane_s": _timed(
            [*cli, "run", str(midlane), "-o", str(out_dir / "m"), "--force"], args.repeat
        ),
        "run_ldm_s": _timed(
            [*cli, "run", str(ldm), "-o", str(out_dir / "l"), "--force"], args.repeat
        ),
    }
    # an empty kernel cache (planner/numba_cache.py: its folder under NUMBA_CACHE_DIR)
    cold = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR",
            "LDMSIM_NUMBA_BASE")}  # fmt: skip
    cold["NUMBA_CACHE_DIR"] = str(out_dir / "numba")
    result["run_ldm_cold_numba_s"] = _timed(
        [*cli, "run", str(ldm), "-o", str(out_dir / "c"), "--force"], 1, cold
    )
    try:
        import highway_env  # noqa: F401
    except ImportError:
        result["highway_env_process_s"] = None
    else:
        hw = _timed([sys.executable, "-c", HIGHWAY.format(steps=STEPS)], 1)
        result["highway_env_process_s"] = hw
        result["speedup_run_midlane_vs_highway_env_process"] = (
            hw["median"] / result["run_midlane_s"]["median"]
        )
    result["targets"] = {
        "help_s": 0.3,
        "speedup_run_midlane_vs_highway_env_process": 5.0,
        "peak_rss_mb": 200.0,
    }
    shutil.rmtree(out_dir, ignore_errors=True)
    write_json(args.output, result)


if __name__ == "__main__":
    main()

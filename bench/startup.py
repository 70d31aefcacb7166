"""Benchmark: whole-process start-up and run times of the command line.

``ldmsim --help``; ``ldmsim run`` of the 40 km mid-lane and LDM scenarios as fresh
processes (imports, road from the on-disk cache, the loop, metrics, files), the LDM one
also with the numba cache emptied first (what the first run on a machine pays). Run as
``python -m bench.startup``; writes JSON (``-o``). Not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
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


def _timed(args: list[str], repeat: int) -> dict[str, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(args, check=True, capture_output=True, cwd=ROOT)
        times.append(time.perf_counter() - t0)
    return {"median": statistics.median(times), "min": min(times)}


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
        "run_midlane_s": _timed([*cli, "run", str(midlane), "-o", str(out_dir / "m")], args.repeat),
        "run_ldm_s": _timed([*cli, "run", str(ldm), "-o", str(out_dir / "l")], args.repeat),
    }
    caches = [p for p in (ROOT / "planner").rglob("__pycache__") if any(p.glob("*.nbi"))]
    for c in caches:
        for f in [*c.glob("*.nbi"), *c.glob("*.nbc")]:
            f.unlink()
    result["run_ldm_cold_numba_s"] = _timed([*cli, "run", str(ldm), "-o", str(out_dir / "c")], 1)
    result["targets"] = {"help_s": 0.3, "run_midlane_s": 1.2}
    shutil.rmtree(out_dir, ignore_errors=True)
    write_json(args.output, result)


if __name__ == "__main__":
    main()

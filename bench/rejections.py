"""Benchmark: how long and how much memory a rejection of bad input takes, as a user meets
it: ``ldmsim`` as a fresh process on each input (imports included), its wall time and peak
resident memory, and that it exited 2 (a clean rejection).

The inputs are the heavy ones of issue #24: a recording whose time column has a 1e12 typo
or is in ms declared as s at 1000 Hz (both once resampled to tens of GiB), a 100,000-row
recording whose speed is in the wrong unit, an OpenDRIVE file with a NaN station (netconvert
once ran 42 s and 12.6 GB on one), a truncated run folder, a map.toml with a bad lane
pattern. Run as ``python -m bench.rejections``; writes JSON (``-o``). Not a test: nothing
here asserts a time.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench import machine, write_json

ROOT = Path(__file__).resolve().parents[1]


def _recording(folder: Path, rows: int, time_scale: float = 1.0, speed_scale: float = 1.0,
               typo: bool = False) -> Path:  # fmt: skip
    """A straight drive at 25 m/s, 100 Hz, our own column names (``ldmsim.toml``)."""
    import pandas as pd

    t = np.arange(rows) * 0.01
    frame = pd.DataFrame(
        {
            "t": t * time_scale, "x": 25.0 * t, "y": np.zeros(rows),
            "speed": np.full(rows, 25.0 * speed_scale), "yaw_rate": np.zeros(rows),
            "lane_left": np.full(rows, 1.75), "lane_right": np.full(rows, -1.75),
            "lane_heading": np.zeros(rows), "lane_curvature": np.zeros(rows),
        }
    )  # fmt: skip
    if typo:
        frame.loc[rows - 1, "t"] = 1e12
    f = folder / f"rec_{rows}_{time_scale:g}_{speed_scale:g}_{typo}.csv"
    frame.to_csv(f, index=False)
    return f


def _cases(folder: Path) -> dict[str, list[str]]:
    mapping = str(ROOT / "scenarios" / "mappings" / "ldmsim.toml")
    xodr = (ROOT / "maps" / "s_curve" / "s_curve.xodr").read_text()
    nan = folder / "nan.xodr"
    nan.write_text(xodr.replace('<geometry s="0', '<geometry s="nan', 1))
    run = folder / "run"
    run.mkdir()
    (run / "timeseries.parquet").write_bytes(b"PAR1" + os.urandom(1000))
    (run / "metrics.json").write_text("{}")
    (run / "scenario.json").write_text("{}")
    bad_map = folder / "badmap"
    bad_map.mkdir()
    (bad_map / "map.toml").write_text('[map]\nname = "x"\nlane_pattern = "zipper"\n')

    def drive(rec: Path) -> list[str]:
        return ["drives", "import", str(rec), "--mapping", mapping, "-o", str(folder / "d.parquet")]

    return {
        "recording_time_typo_1e12": drive(_recording(folder, 20_000, typo=True)),
        "recording_ms_as_s_1000hz": drive(_recording(folder, 20_000, time_scale=1000.0)),
        "recording_100k_rows_speed_unit": drive(_recording(folder, 100_000, speed_scale=3.6)),
        "opendrive_nan_station": ["map", "import", str(nan), "-o", str(folder / "m")],
        "run_folder_truncated_parquet": ["plot", str(run)],
        "map_toml_bad_lane_pattern": ["map", "build", str(bad_map)],
    }


def _timed(argv: list[str]) -> dict[str, Any]:
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim.cli", *argv], cwd=ROOT,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - t0
    err = proc.stderr.read().strip().splitlines() if proc.stderr else []
    return {
        "seconds": round(seconds, 3),
        "peak_rss_mb": round(usage.ru_maxrss / 1024.0, 1),
        "exit": os.waitstatus_to_exitcode(status),
        "message": err[-1] if err else "",
    }


def main() -> None:
    """Run the benchmark and write its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-o", "--output", default="results/bench_rejections.json")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ldmsim-reject-") as tmp:
        cases = _cases(Path(tmp))
        result = {
            "benchmark": "rejections",
            "machine": machine(),
            "bounds": {"seconds": 2.0, "peak_rss_mb": 500.0},
            "cases": {name: _timed(argv) for name, argv in cases.items()},
        }
    write_json(args.output, result)


if __name__ == "__main__":
    main()

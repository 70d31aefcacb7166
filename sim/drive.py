"""Drives: a path driven on a map, as the reference for estimation and calibration.

For now a drive is a table with the columns ``x`` and ``y`` [m, the map's frame], one row
per 0.05 s sample (``t`` [s] optional): a Parquet or CSV file, or a run folder written by
``ldmsim run`` (its ``timeseries.parquet``). The human-drive format with its signals and
validation is the subject of the drive-data issue; this reader keeps to what the planner
needs.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sim.road import Road

FloatArray = NDArray[np.float64]
OffsetLookup = Callable[[FloatArray, FloatArray], FloatArray]


class DriveError(ValueError):
    """A drive file that cannot be used; the message names the file and the column."""


@dataclass(frozen=True)
class Drive:
    """Positions of a drive, in time order."""

    x: FloatArray  # [m]
    y: FloatArray  # [m]
    source: str
    map: str | None = None  # the net the drive was made on, when the file says
    direction: str | None = None

    def heading(self) -> FloatArray:
        """Heading of the path through the points [rad]."""
        return np.unwrap(np.arctan2(np.gradient(self.y), np.gradient(self.x)))


def load(path: str | Path) -> Drive:
    """Read a drive (Parquet, CSV, or a run folder)."""
    import pandas as pd

    p = Path(path)
    map_name = direction = None
    if p.is_dir():
        run = p
        p = run / "timeseries.parquet"
        if (run / "scenario.json").is_file():
            sc = json.loads((run / "scenario.json").read_text())
            map_name, direction = sc.get("map"), sc.get("route", {}).get("direction")
    if not p.is_file():
        raise DriveError(f"{p}: drive file not found")
    try:
        frame = pd.read_csv(p) if p.suffix.lower() == ".csv" else pd.read_parquet(p)
    except Exception as exc:  # pandas/pyarrow raise many kinds
        raise DriveError(f"{p}: not a readable drive ({type(exc).__name__}: {exc})") from None
    for col in ("x", "y"):
        if col not in frame.columns:
            raise DriveError(f"{p}: no column '{col}' (columns: {list(frame.columns)})")
        bad = np.flatnonzero(~np.isfinite(frame[col].to_numpy(dtype=float)))
        if bad.size:
            raise DriveError(f"{p}: column '{col}' has a non-finite value at row {bad[0]}")
    if len(frame) < 2:
        raise DriveError(f"{p}: a drive needs at least two rows")
    return Drive(
        frame["x"].to_numpy(dtype=float),
        frame["y"].to_numpy(dtype=float),
        str(p),
        map_name,
        direction,
    )


def offset_lookup(road: Road, drive: Drive) -> OffsetLookup:
    """``lookup(x, y)``: the drive's lateral offset relative to world points on the road.

    For each query point, the drive's Frenet offset at the point's station minus the point's
    own offset: the signed distance, across the lane, from the point to the drive.
    """
    s_h, d_h = road.to_frenet(drive.x, drive.y)
    order = np.argsort(s_h)
    s_h, d_h = s_h[order], d_h[order]

    def lookup(x: FloatArray, y: FloatArray) -> FloatArray:
        s, d = road.to_frenet(x, y)
        return np.asarray(np.interp(s, s_h, d_h) - d, dtype=float)

    return lookup

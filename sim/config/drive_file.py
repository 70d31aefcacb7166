"""Drives: a path driven on a map, the reference for estimation, calibration, evaluation.

**Drive file format ``ldmsim-drive/1``** (Parquet, one row per sample, 20 Hz nominal),
modelled on the signals of the authors' data set (vehicle CAN and a lane camera):

=================  =======  ===========================================================
column             unit     meaning
=================  =======  ===========================================================
``t``              s        time, strictly increasing
``x``, ``y``       m        rear-axle position in the map's frame
``lat``, ``lon``   deg      the same position in WGS84 (optional)
``speed``          m/s      vehicle speed, 0..70
``yaw_rate``       rad/s    |.| < 2, positive counter-clockwise
``lane_left``      m        lateral position of the left lane edge, vehicle frame, > 0
``lane_right``     m        lateral position of the right lane edge, < 0
``lane_heading``   rad      lane orientation relative to the car, |.| < 0.5
``lane_curvature`` 1/m      lane curvature at the car, |.| < 0.05, left +
``lane_valid``     bool     the camera sees the lane (optional; false: lane signals unused)
``oncoming``       bool     an oncoming vehicle is near (optional)
=================  =======  ===========================================================

Parquet key-value metadata: ``ldmsim.schema = "ldmsim-drive/1"``, ``ldmsim.map`` (the net),
``ldmsim.direction``, ``ldmsim.driver``. :func:`load_checked` validates a file and names the
column and the row of each problem (missing columns, units out of range, NaNs, time not
increasing, gaps longer than three sample periods), so a real recorded drive can replace
a synthetic one (``ldmsim drives import`` writes one from a foreign recording, see
:mod:`sim.study.drive_import`). :func:`load` also takes a plain table with ``x``, ``y``
or a run folder of ``ldmsim run`` (the car's path) for the planner's estimation mode.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.config.errors import DriveError

FloatArray = NDArray[np.float64]
SCHEMA = "ldmsim-drive/1"
COLUMNS: dict[str, tuple[float, float]] = {  # required columns and their allowed ranges
    "t": (0.0, 1e6),
    "x": (-1e7, 1e7),
    "y": (-1e7, 1e7),
    "speed": (0.0, 70.0),
    "yaw_rate": (-2.0, 2.0),
    "lane_left": (0.0, 10.0),
    "lane_right": (-10.0, 0.0),
    "lane_heading": (-0.5, 0.5),
    "lane_curvature": (-0.05, 0.05),
}
OPTIONAL: dict[str, tuple[float, float]] = {
    "lat": (-90.0, 90.0),
    "lon": (-180.0, 180.0),
    "lane_valid": (0.0, 1.0),
}


@dataclass(frozen=True)
class Drive:
    """Positions of a drive, in time order (and its other signals when the file has them)."""

    x: FloatArray  # [m]
    y: FloatArray  # [m]
    source: str
    map: str | None = None  # the net the drive was made on, when the file says
    direction: str | None = None
    driver: str | None = None
    columns: dict[str, FloatArray] = field(default_factory=dict)

    def heading(self) -> FloatArray:
        """Heading of the path through the points [rad]."""
        return np.unwrap(np.arctan2(np.gradient(self.y), np.gradient(self.x)))


def write(path: str | Path, columns: dict[str, Any], meta: dict[str, str]) -> Path:
    """Write a drive in the ``ldmsim-drive/1`` format (atomically)."""
    import os

    import pyarrow as pa
    import pyarrow.parquet as pq

    p = Path(path)
    if p.is_dir():
        raise DriveError(f"{p}: is a folder; name the drive file to write (a .parquet)")
    p.parent.mkdir(parents=True, exist_ok=True)
    table = pa.table(columns)
    kv = {b"ldmsim.schema": SCHEMA.encode()}
    kv.update({f"ldmsim.{k}".encode(): str(v).encode() for k, v in meta.items()})
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **kv})
    tmp = p.with_name(f".{p.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, p)
    finally:
        tmp.unlink(missing_ok=True)  # nothing left behind, whatever broke
    return p


def check_columns(cols: dict[str, FloatArray], where: str) -> None:
    """Every column of a drive finite and within its range (:data:`COLUMNS`,
    :data:`OPTIONAL`); ``where`` names the file in the error (the importer checks what it
    would write before writing it)."""
    for name, v in cols.items():
        if name not in COLUMNS and name not in OPTIONAL:
            continue
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise DriveError(
                f"{where}: column '{name}' has a missing or non-finite value at row "
                f"{bad[0]} ({bad.size} rows in all)"
            )
        lo, hi = COLUMNS.get(name) or OPTIONAL[name]
        out = np.flatnonzero((v < lo) | (v > hi))
        if out.size:
            raise DriveError(
                f"{where}: column '{name}' = {v[out[0]]:g} at row {out[0]} is outside "
                f"[{lo:g}, {hi:g}] (check the unit)"
            )


POSITION_JUMP = 50.0  # [m] a step this much beyond what the speed covers is a glitch
LANE_WIDTH = (2.0, 6.0)  # [m] a lane the camera sees (lane_valid) is this wide


def distance_ratio(t: FloatArray, x: FloatArray, y: FloatArray, v: FloatArray) -> float | None:
    """The distance the positions cover over the one the speed integrates to: the median
    of 10 s chords where either says the car moves (None: too short or standing). Near 1
    for a coherent drive; the importer and :func:`coherent` judge it."""
    step = max(1, round(10.0 / float(np.median(np.diff(t)))))
    if t.size <= 3 * step:
        return None
    chord = np.hypot(x[step:] - x[:-step], y[step:] - y[:-step])
    run = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))))
    travelled = run[step:] - run[:-step]
    moving = (chord > 20.0) | (travelled > 20.0)
    if moving.sum() <= 3:
        return None
    return float(np.median(chord[moving] / np.maximum(travelled[moving], 1e-9)))


def coherent(cols: dict[str, FloatArray], where: str) -> None:
    """Signals that are each in range but contradict each other: the speed against the
    distance the positions cover (10 s chords while moving, within 20 %), and the lane the
    camera is said to see (``lane_valid``) as wide as a lane."""
    ratio = distance_ratio(cols["t"], cols["x"], cols["y"], cols["speed"])
    if ratio is not None and not 0.8 < ratio < 1.25:
        raise DriveError(
            f"{where}: the positions cover {ratio:.3g} times the distance column "
            "'speed' says (10 s chords): a unit or a column mixed up"
        )
    t, x, y, v = cols["t"], cols["x"], cols["y"], cols["speed"]
    if t.size > 1:
        step = np.hypot(np.diff(x), np.diff(y))
        allowed = np.maximum(v[1:], v[:-1]) * np.diff(t) + POSITION_JUMP
        jump = np.flatnonzero(step > allowed)
        if jump.size:
            i = int(jump[0])
            raise DriveError(
                f"{where}: the position jumps {step[i]:.0f} m between rows {i} and {i + 1} "
                f"({t[i + 1] - t[i]:g} s at {max(v[i], v[i + 1]):.1f} m/s; allowed "
                f"{POSITION_JUMP:g} m more than the speed covers): a GPS glitch?"
            )
    valid = cols.get("lane_valid")
    if valid is not None:
        seen = valid > 0.5
        width = cols["lane_left"] - cols["lane_right"]
        odd = seen & ((width < LANE_WIDTH[0]) | (width > LANE_WIDTH[1]))
        if odd.any():
            i = int(np.flatnonzero(odd)[0])
            raise DriveError(
                f"{where}: row {i} has lane_valid but a lane {width[i]:.2f} m wide (columns "
                f"lane_left, lane_right; allowed {LANE_WIDTH[0]:g}-{LANE_WIDTH[1]:g} m)"
            )


def load_checked(path: str | Path) -> Drive:
    """Read and validate an ``ldmsim-drive/1`` Parquet file."""
    import pyarrow.parquet as pq

    p = Path(path)
    if not p.is_file():
        raise DriveError(f"{p}: drive file not found")
    try:
        table = pq.ParquetFile(p).read()  # (read_table loads pyarrow.dataset: 0.5 s more)
    except Exception as exc:  # pyarrow raises several kinds for a bad file
        raise DriveError(f"{p}: not a readable Parquet file ({type(exc).__name__})") from None
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    schema = meta.get("ldmsim.schema")
    if schema != SCHEMA:
        raise DriveError(f"{p}: metadata ldmsim.schema is {schema!r}, expected {SCHEMA!r}")
    names = set(table.column_names)
    missing = [c for c in COLUMNS if c not in names]
    if missing:
        raise DriveError(f"{p}: missing column(s) {missing}; required: {list(COLUMNS)}")
    cols: dict[str, FloatArray] = {}
    for name in [*COLUMNS, *(c for c in OPTIONAL if c in names)]:
        try:
            cols[name] = table.column(name).to_numpy(zero_copy_only=False).astype(float)
        except (TypeError, ValueError):
            raise DriveError(f"{p}: column '{name}' is not numeric") from None
    check_columns(cols, str(p))
    t = cols["t"]
    if t.size < 2:
        raise DriveError(f"{p}: a drive needs at least two rows")
    step = np.diff(t)
    back = np.flatnonzero(step <= 0.0)
    if back.size:
        raise DriveError(
            f"{p}: column 't' does not increase at row {back[0] + 1} "
            f"({t[back[0]]:g} s then {t[back[0] + 1]:g} s)"
        )
    period = float(np.median(step))
    gap = np.flatnonzero(step > 3.0 * period)
    if gap.size:
        raise DriveError(
            f"{p}: column 't' has a gap of {step[gap[0]]:g} s at row {gap[0] + 1} "
            f"(sample period {period:g} s)"
        )
    coherent(cols, str(p))
    direction = meta.get("ldmsim.direction")
    if direction is not None and direction not in ("forward", "backward"):
        raise DriveError(
            f"{p}: metadata ldmsim.direction = {direction!r}; allowed 'forward' or 'backward'"
        )
    return Drive(
        cols["x"],
        cols["y"],
        str(p),
        meta.get("ldmsim.map"),
        direction,
        meta.get("ldmsim.driver"),
        cols,
    )


def load(path: str | Path) -> Drive:
    """Read a drive: an ``ldmsim-drive/1`` file, a table with ``x``, ``y``, or a run folder."""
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
    if p.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        try:
            meta = pq.read_schema(p).metadata or {}
        except Exception as exc:
            raise DriveError(f"{p}: not a readable Parquet file ({type(exc).__name__})") from None
        if meta.get(b"ldmsim.schema") is not None:
            return load_checked(p)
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

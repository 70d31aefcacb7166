"""A run folder of ``ldmsim run`` read back, checked before use (``plot``, ``render``).

Its three files are each checked for what the readers take from them, and a broken one
is a :class:`sim.config.errors.UserError` naming the file and what is wrong: a folder
that is not one, a ``timeseries.parquet`` that is not Parquet, is empty or lacks a column,
a ``metrics.json`` or ``scenario.json`` that is not a JSON object or lacks a key.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.config.errors import UserError

#: the per-step columns the readers draw (sim.run.result.SERIES has them all)
COLUMNS = ("s", "d", "x", "y", "yaw", "v", "yaw_rate", "path_x", "path_y", "path_d",
           "path_curvature")  # fmt: skip
VEHICLE_KEYS = ("length", "width", "rear_overhang")
#: the car's own state: finite at every step of a run (the planned path's may not be)
STATE_COLUMNS = ("s", "d", "x", "y", "yaw", "v", "yaw_rate")


@dataclass(frozen=True)
class RunFolder:
    """The files of a run folder: the per-step frame (pandas), the metrics, the scenario."""

    path: Path
    frame: Any
    metrics: dict[str, Any]
    scenario: dict[str, Any]


def _json_object(file: Path) -> dict[str, Any]:
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"{file}: missing: not a run folder of `ldmsim run`") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise UserError(f"{file}: cannot be read ({type(exc).__name__})") from None
    except json.JSONDecodeError as exc:
        raise UserError(f"{file}: not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(data, dict):
        raise UserError(f"{file}: a JSON object is expected, not a {type(data).__name__}")
    return data


def _finite_number(value: Any) -> bool:
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def _check_metrics(file: Path, metrics: dict[str, Any]) -> None:
    curves = metrics.get("curves", [])
    if not isinstance(curves, list):
        raise UserError(f"{file}: 'curves' must be a list of curves, not {type(curves).__name__}")
    for i, c in enumerate(curves):
        if not isinstance(c, dict):
            raise UserError(f"{file}: curves[{i}] must be an object")
        for key in ("number", "s_start", "s_end"):
            if not _finite_number(c.get(key)):
                raise UserError(f"{file}: curves[{i}] needs a number '{key}'")
    worst = metrics.get("worst_curve")
    if worst is not None and not _finite_number(worst):
        raise UserError(f"{file}: 'worst_curve' must be a curve number or null")


def _check_scenario(file: Path, scenario: dict[str, Any]) -> None:
    if not isinstance(scenario.get("map"), str):
        raise UserError(f"{file}: needs the 'map' it ran on (a path)")
    if not isinstance(scenario.get("route"), dict):
        raise UserError(f"{file}: needs its 'route' table")
    vehicle = scenario.get("vehicle")
    if not isinstance(vehicle, dict):
        raise UserError(f"{file}: needs its 'vehicle' table")
    for key in VEHICLE_KEYS:
        if not _finite_number(vehicle.get(key)) or float(vehicle[key]) < 0.0:
            raise UserError(f"{file}: vehicle.{key} must be a number of metres")


def read_run(run_dir: str | Path) -> RunFolder:
    """The checked files of a run folder (the module docstring)."""
    import pandas as pd
    import pyarrow as pa

    run = Path(run_dir)
    if not run.is_dir():
        raise UserError(f"{run}: not a run folder of `ldmsim run` (no such folder)")
    series = run / "timeseries.parquet"
    if not series.is_file():
        raise UserError(f"{series}: missing: not a run folder of `ldmsim run`")
    try:
        frame = pd.read_parquet(series)
    except (OSError, ValueError, pa.ArrowException) as exc:
        raise UserError(f"{series}: not a readable Parquet file ({type(exc).__name__})") from None
    missing = [c for c in COLUMNS if c not in frame.columns]
    if missing:
        raise UserError(f"{series}: lacks the column(s) {missing}")
    if len(frame) == 0:
        raise UserError(f"{series}: has no steps")
    for c in COLUMNS:
        if frame[c].dtype.kind not in "fiu":
            raise UserError(f"{series}: column {c!r} is not numeric ({frame[c].dtype})")
    for c in STATE_COLUMNS:
        bad = (~np.isfinite(frame[c].to_numpy(dtype=float))).nonzero()[0]
        if bad.size:
            raise UserError(
                f"{series}: column {c!r} is not a finite number at row {bad[0]} "
                f"({bad.size} of {len(frame)} rows; a run writes the car's state at every step)"
            )
    metrics = _json_object(run / "metrics.json")
    _check_metrics(run / "metrics.json", metrics)
    scenario = _json_object(run / "scenario.json")
    _check_scenario(run / "scenario.json", scenario)
    return RunFolder(run, frame, metrics, scenario)


def run_road(folder: RunFolder) -> Any:
    """The road the run drove: its map and route from ``scenario.json``."""
    from pydantic import ValidationError

    from sim.config.world import RouteConfig
    from sim.world.road import scenario_road

    sc = folder.scenario
    try:
        route = RouteConfig(**{**sc["route"], "map": sc["map"]})
    except ValidationError as exc:
        e = exc.errors()[0]
        key = ".".join(str(k) for k in e["loc"])
        msg = str(e["msg"]).removeprefix("Value error, ")
        where = folder.path / "scenario.json"
        raise UserError(f"{where}: route.{key} = {e.get('input')!r}: {msg}") from None
    except TypeError as exc:
        where = folder.path / "scenario.json"
        raise UserError(f"{where}: its route is not one ({exc})") from None
    return scenario_road(sc["map"], route)

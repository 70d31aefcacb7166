"""A drive import's mapping file (``--mapping``, :mod:`sim.study.drive_import` says what
it is for): for each ldmsim signal the recording's column, its unit and its sign, checked
as a frozen pydantic model (:mod:`sim.config.validate`) into a :class:`Mapping`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, create_model

from sim.config.errors import DriveError
from sim.config.tomlio import read_toml
from sim.config.validate import FileModel, validate

# ldmsim signal -> {unit: factor to the SI unit}
UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6},
    "speed": {"m/s": 1.0, "km/h": 1.0 / 3.6, "mph": 0.44704},
    "yaw_rate": {"rad/s": 1.0, "deg/s": np.pi / 180.0},
    "lane_left": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "lane_right": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "lane_heading": {"rad": 1.0, "deg": np.pi / 180.0, "mrad": 1e-3},
    "lane_curvature": {"1/m": 1.0, "1/km": 1e-3},
    "latitude": {"deg": 1.0},
    "longitude": {"deg": 1.0},
    "x": {"m": 1.0},
    "y": {"m": 1.0},
}
REQUIRED = (
    "time",
    "speed",
    "yaw_rate",
    "lane_left",
    "lane_right",
    "lane_heading",
    "lane_curvature",
)
Format = Literal["csv", "parquet", "mat"]
FORMATS: tuple[str, ...] = ("csv", "parquet", "mat")


@dataclass(frozen=True)
class Signal:
    column: str
    factor: float  # to SI, sign included
    unit: str = ""  # as the mapping declares it


@dataclass(frozen=True)
class Mapping:
    """A parsed mapping file."""

    source: str
    format: str | None
    rate: float
    signals: dict[str, Signal]


class _Signal(FileModel):
    """One signal of ``[drive]``: its column, unit (the signal's own, see ``UNITS``) and sign."""

    column: str = Field(description='the recording\'s column, { column = "NAME", unit = "..." }')
    sign: Literal[1, -1] = 1


def _signal(key: str) -> Any:
    """The model of the signal ``key``: its units are the allowed values of ``unit``."""
    units = tuple(UNITS[key])
    unit: Any = Literal[units]
    return create_model("Signal", __base__=_Signal, unit=(unit, units[0]))


def _drive_table() -> type[FileModel]:
    """``[drive]``: the format, the output rate and a :class:`_Signal` per ldmsim signal."""
    fields: dict[str, Any] = {
        "format": (Format | None, None),  # None: from the recording's suffix
        "rate": (float, Field(20.0, ge=1.0, le=1000.0)),  # [Hz] the output rate
    }
    fields.update({key: (_signal(key) | None, None) for key in UNITS})
    return create_model("DriveTable", __base__=FileModel, **fields)


DriveTable = _drive_table()


class MappingFile(FileModel):
    """A mapping file: one table, ``[drive]``."""

    drive: DriveTable = Field(  # type: ignore[valid-type]
        description="a [drive] table: the signals' columns, units and signs"
    )


def read_mapping(path: str | Path) -> Mapping:
    """Parse and check a mapping file (one-line errors naming the file and the key)."""
    p = Path(path)
    data = read_toml(p, DriveError, "mapping file not found")
    table: Any = validate(MappingFile, data, p, DriveError).drive
    signals: dict[str, Signal] = {}
    for key in UNITS:
        spec = getattr(table, key)
        if spec is not None:
            signals[key] = Signal(spec.column, UNITS[key][spec.unit] * spec.sign, spec.unit)
    missing = [k for k in REQUIRED if k not in signals]
    if missing:
        raise DriveError(f"{p}: [drive] needs the signal(s) {missing}")
    geo, plane = {"latitude", "longitude"} & set(signals), {"x", "y"} & set(signals)
    if len(geo) == 1 or len(plane) == 1 or (geo and plane) or not (geo or plane):
        raise DriveError(f"{p}: [drive] needs positions: latitude and longitude, or x and y")
    return Mapping(str(p), table.format, float(table.rate), signals)

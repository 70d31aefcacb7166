"""A map's metadata, ``<net>.map.json`` beside its SUMO net: the one reader and writer.

``map build``, ``map generate`` and the CommonRoad import write it; the road, the drive
import, the synthetic drivers, the exports and a sweep's standalone folders read it.

::

    {
      "format": "ldmsim-map/1",
      "name": "m62",                          # the net is <name>.net.xml beside it
      "projection": "+proj=tmerc ...",        # the net's frame (PROJ), metres
      "net_offset": [0.0, 0.0],               # [m] added to projected coordinates
      "lane_width_m": 3.7,
      "length_m": 40200.0,
      "alignment": "alignment.toml",          # optional: exact curvature beside the net
      "reference_line": "...",                # optional: what the stations measure
      "source": "...",                        # optional: where an import came from
      "routes": {"forward": [edge ids], "backward": [edge ids]},
      "curves": [{"number": 1, "name": ..., "s_start": ..., "s_end": ...}],
      "lane_widths": {"forward": [[x, y, width], ...]}   # optional: the ego lane's real
    }                                                    # width along each route

``lane_widths`` is for lanes whose width varies within a SUMO lane (a SUMO lane has one
width: a CommonRoad lanelet 3.4-20.6 m wide became a lane of its 11.9 m mean): the road
takes its lane's half width from these points instead (:class:`sim.world.road.Road`).

The path rule: the net's name less ``.net.xml`` (any other name: less its last suffix),
then ``.map.json``. Readers take the file as a JSON object and check the keys they use
(a user's hand-made file may carry only ``routes``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sim.config.errors import UserError

FORMAT = "ldmsim-map/1"
SUFFIX = ".map.json"


class MapMetaError(UserError):
    """A metadata file that cannot be used; the message names it and the key."""


def net_stem(net: str | Path) -> str:
    """The map's name of a net file: ``m62.net.xml`` -> ``m62``, ``road.xml`` -> ``road``.

    >>> net_stem("maps/m62/m62.net.xml"), net_stem("a/road.xml")
    ('m62', 'road')
    """
    path = Path(net)
    name = path.name
    return name[: -len(".net.xml")] if name.endswith(".net.xml") else path.stem


def meta_path(net: str | Path) -> Path:
    """The metadata file of a net: ``<folder>/<stem>.map.json``.

    >>> meta_path("maps/m62/m62.net.xml").as_posix()
    'maps/m62/m62.map.json'
    """
    path = Path(net)
    return path.with_name(net_stem(path) + SUFFIX)


@dataclass(frozen=True)
class MapMeta:
    """What ldmsim writes about a map it made (the file's keys, in the file's order)."""

    name: str
    projection: str
    lane_width_m: float  # [m]
    length_m: float  # [m] of the route's reference line
    routes: dict[str, list[str]]
    curves: list[dict[str, Any]] = field(default_factory=list)
    net_offset: tuple[float, float] = (0.0, 0.0)  # [m]
    alignment: str | None = None
    reference_line: str | None = None
    source: str | None = None
    lane_widths: dict[str, list[list[float]]] | None = None  # [[x, y, width [m]], ...]

    def as_json(self) -> dict[str, Any]:
        """The file's object (optional keys only where set)."""
        out: dict[str, Any] = {
            "format": FORMAT,
            "name": self.name,
            "projection": self.projection,
            "net_offset": [float(v) for v in self.net_offset],
            "lane_width_m": self.lane_width_m,
            "length_m": self.length_m,
        }
        for key in ("alignment", "reference_line", "source"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        out["routes"] = self.routes
        out["curves"] = self.curves
        if self.lane_widths is not None:
            out["lane_widths"] = self.lane_widths
        return out

    def write(self, folder: str | Path) -> Path:
        """Write ``<folder>/<name>.map.json``; its path."""
        path = Path(folder) / f"{self.name}{SUFFIX}"
        path.write_text(json.dumps(self.as_json(), indent=2) + "\n")
        return path


def parse(raw: bytes | str, path: Path) -> dict[str, Any]:
    """A metadata file's content as its JSON object; :class:`MapMetaError` names the file."""
    try:
        meta = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise MapMetaError(f"{path}: not JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise MapMetaError(f"{path}: the map metadata must be a JSON object")
    return meta


def load(net: str | Path) -> dict[str, Any] | None:
    """The metadata of a net (None where it has no ``.map.json``)."""
    path = meta_path(net)
    if not path.is_file():
        return None
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise MapMetaError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    return parse(raw, path)


def projection_of(net: str | Path) -> str | None:
    """The PROJ string of a net's metadata where it has a usable-looking one, else None
    (a broken or missing file too: for writers that fall back to a frame of their own)."""
    try:
        meta = load(net)
    except MapMetaError:
        return None
    proj = (meta or {}).get("projection")
    return proj if isinstance(proj, str) and proj.strip() else None


def frame(meta: dict[str, Any], path: Path) -> tuple[str, tuple[float, float]]:
    """The projection and the net offset of a metadata object, checked (to place
    latitude and longitude on the net)."""
    projection = meta.get("projection")
    if not isinstance(projection, str) or not projection.strip():
        raise MapMetaError(f"{path}: needs 'projection' (a proj string) to place lat/lon")
    offset = meta.get("net_offset", [0.0, 0.0])
    if (
        not isinstance(offset, list)
        or len(offset) != 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in offset)
        or not all(math.isfinite(float(v)) for v in offset)
    ):
        raise MapMetaError(f"{path}: 'net_offset' must be two numbers [x, y] in metres")
    return projection, (float(offset[0]), float(offset[1]))


def alignment_of(net: str | Path, meta: dict[str, Any] | None) -> Path | None:
    """The alignment file the metadata names, where it stands beside the net."""
    name = (meta or {}).get("alignment")
    if not isinstance(name, str) or not name:
        return None
    path = Path(net).parent / name
    return path if path.is_file() else None

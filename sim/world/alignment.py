"""Horizontal alignment: the road's reference line as OpenDRIVE planView elements.

An alignment is the source of truth of a map: a chain of ``line``, ``arc`` and
``spiral`` (clothoid) elements, each with its start pose, in a local metric frame.
The reference line is the road's centre line (the border between the two
driving directions). Stations ``s`` run from the first element's start.

The file format is TOML (see ``maps/m62/alignment.toml``)::

    [alignment]
    name = "m62"
    projection = "+proj=tmerc ..."    # local frame, see sim.world.geo
    max_abs_curvature = 0.005         # [1/m] design limit, checked on load

    [[element]]
    type = "line"                     # line | arc | spiral
    s = 0.0                           # [m] station of the element start
    x = 0.0                           # [m]
    y = 0.0                           # [m]
    hdg = 0.0                         # [rad] counter-clockwise from +x
    length = 100.0                    # [m]
    # arc: curvature = ...; spiral: curv_start = ..., curv_end = ... [1/m]
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from planner import clothoid
from sim.config.errors import AlignmentError
from sim.config.tomlio import read_toml
from sim.config.validate import FileModel
from sim.config.validate import validate as validate_file
from sim.world.polyline import Polyline, resample

FloatArray = NDArray[np.float64]
ElementKind = Literal["line", "arc", "spiral"]

JOIN_POSITION_TOLERANCE = 1e-3  # [m]
JOIN_HEADING_TOLERANCE = 1e-6  # [rad]
DEFAULT_MAX_ABS_CURVATURE = 0.005  # [1/m]


@dataclass(frozen=True)
class Element:
    """One planView element: a line, a circular arc or a clothoid (spiral)."""

    kind: ElementKind
    s: float  # [m] station of the start
    x: float  # [m]
    y: float  # [m]
    hdg: float  # [rad]
    length: float  # [m]
    curv_start: float = 0.0  # [1/m]
    curv_end: float = 0.0  # [1/m]

    @property
    def dkappa(self) -> float:
        """Curvature rate along the element [1/m^2]."""
        return (self.curv_end - self.curv_start) / self.length

    def sample(self, ds: ArrayLike) -> clothoid.ClothoidSamples:
        """Sample at distances ``ds`` from the element start."""
        return clothoid.sample(self.x, self.y, self.hdg, self.curv_start, self.dkappa, ds)

    def end_pose(self) -> tuple[float, float, float]:
        """Pose ``(x, y, hdg)`` at the element end."""
        return clothoid.end_pose(
            self.x, self.y, self.hdg, self.curv_start, self.dkappa, self.length
        )

    def cut(self, start: float, stop: float, s_new: float) -> Element:
        """The part of this element between distances ``start`` and ``stop`` from its start."""
        r = self.sample([start])
        k0 = self.curv_start + self.dkappa * start
        k1 = self.curv_start + self.dkappa * stop
        return replace(
            self,
            s=s_new,
            x=float(r.x[0]),
            y=float(r.y[0]),
            hdg=float(r.theta[0]),
            length=stop - start,
            curv_start=k0,
            curv_end=k1,
        )


@dataclass(frozen=True)
class RoadSamples:
    """The reference line sampled: station, position, heading, curvature."""

    s: FloatArray  # [m]
    x: FloatArray  # [m]
    y: FloatArray  # [m]
    hdg: FloatArray  # [rad], unwrapped
    kappa: FloatArray  # [1/m]


@dataclass(frozen=True)
class Alignment:
    """A validated chain of planView elements."""

    name: str
    projection: str
    elements: tuple[Element, ...]
    max_abs_curvature: float = DEFAULT_MAX_ABS_CURVATURE  # [1/m]
    source: str = "<memory>"
    _starts: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        validate(self.elements, self.max_abs_curvature, self.source)
        object.__setattr__(self, "_starts", np.array([e.s for e in self.elements]))

    @property
    def length(self) -> float:
        """Total length of the reference line [m]."""
        last = self.elements[-1]
        return last.s + last.length

    def _locate(self, s: FloatArray) -> tuple[NDArray[np.intp], FloatArray]:
        idx = np.clip(np.searchsorted(self._starts, s, side="right") - 1, 0, len(self.elements) - 1)
        return idx, s - self._starts[idx]

    def curvature_at(self, s: ArrayLike) -> FloatArray:
        """Reference-line curvature at stations ``s`` [1/m] (exact, piecewise linear)."""
        s_arr = np.asarray(s, dtype=float)
        idx, ds = self._locate(s_arr)
        k0 = np.array([e.curv_start for e in self.elements])
        dk = np.array([e.dkappa for e in self.elements])
        return np.asarray(k0[idx] + dk[idx] * ds, dtype=float)

    def sample(self, spacing: float = 1.0) -> RoadSamples:
        """Sample the whole reference line at about ``spacing`` metres, element ends included."""
        parts: list[tuple[FloatArray, clothoid.ClothoidSamples]] = []
        for i, e in enumerate(self.elements):
            n = max(1, math.ceil(e.length / spacing))
            ds = np.linspace(0.0, e.length, n + 1)
            if i < len(self.elements) - 1:
                ds = ds[:-1]
            parts.append((e.s + ds, e.sample(ds)))
        s = np.concatenate([p[0] for p in parts])
        x = np.concatenate([p[1].x for p in parts])
        y = np.concatenate([p[1].y for p in parts])
        hdg = np.unwrap(np.concatenate([p[1].theta for p in parts]))
        kappa = np.concatenate([p[1].kappa for p in parts])
        return RoadSamples(s=s, x=x, y=y, hdg=hdg, kappa=kappa)

    def pose_at(self, s: float) -> tuple[float, float, float]:
        """Pose ``(x, y, hdg)`` at station ``s``."""
        idx, ds = self._locate(np.array([s]))
        e = self.elements[int(idx[0])]
        r = e.sample([float(ds[0])])
        return float(r.x[0]), float(r.y[0]), float(r.theta[0])

    def slice(self, start: float, stop: float, name: str) -> Alignment:
        """The part of the alignment between two stations, re-stationed from 0."""
        if not 0.0 <= start < stop <= self.length:
            raise AlignmentError(
                f"{self.source}: slice [{start}, {stop}] m is outside [0, {self.length:.3f}] m"
            )
        out: list[Element] = []
        for e in self.elements:
            a, b = max(start, e.s), min(stop, e.s + e.length)
            if b - a > 1e-9:
                out.append(e.cut(a - e.s, b - e.s, a - start))
        return Alignment(name, self.projection, tuple(out), self.max_abs_curvature)


def validate(elements: Sequence[Element], max_abs_curvature: float, source: str) -> None:
    """Check element kinds, lengths, the curvature limit and that consecutive elements join."""
    if not elements:
        raise AlignmentError(f"{source}: the alignment has no elements")
    for i, e in enumerate(elements):
        where = f"{source}: element {i} ({e.kind} at s = {e.s:.3f} m)"
        if not (e.length > 0.0 and math.isfinite(e.length)):
            raise AlignmentError(f"{where}: length must be a positive number, got {e.length}")
        if e.kind == "line" and (e.curv_start != 0.0 or e.curv_end != 0.0):
            raise AlignmentError(f"{where}: a line has zero curvature")
        if e.kind == "arc" and e.curv_start != e.curv_end:
            raise AlignmentError(f"{where}: an arc has constant curvature")
        if e.kind == "spiral" and e.curv_start == e.curv_end:
            raise AlignmentError(
                f"{where}: a spiral with curv_start == curv_end; write it as an arc"
            )
        peak = max(abs(e.curv_start), abs(e.curv_end))
        if peak > max_abs_curvature:
            raise AlignmentError(
                f"{where}: |curvature| {peak:.6f} 1/m is beyond the limit "
                f"{max_abs_curvature} 1/m (allowed range [-{max_abs_curvature}, "
                f"{max_abs_curvature}])"
            )
    ends = clothoid.end_poses(
        [(e.x, e.y, e.hdg, e.curv_start, e.dkappa, e.length) for e in elements[:-1]]
    )
    for i, (a, b) in enumerate(itertools.pairwise(elements)):
        x, y, hdg = (float(v) for v in ends[i])
        gap = math.hypot(b.x - x, b.y - y)
        turn = abs(math.remainder(b.hdg - hdg, 2.0 * math.pi))
        where = f"{source}: elements {i} ({a.kind}) and {i + 1} ({b.kind})"
        if gap > JOIN_POSITION_TOLERANCE:
            raise AlignmentError(
                f"{where} do not join: position gap {gap:.4f} m "
                f"(tolerance {JOIN_POSITION_TOLERANCE} m)"
            )
        if turn > JOIN_HEADING_TOLERANCE:
            raise AlignmentError(
                f"{where} do not join: heading gap {turn:.2e} rad "
                f"(tolerance {JOIN_HEADING_TOLERANCE} rad)"
            )
        if abs(b.s - (a.s + a.length)) > JOIN_POSITION_TOLERANCE:
            raise AlignmentError(
                f"{where}: station {b.s:.4f} m does not follow {a.s + a.length:.4f} m"
            )


def chain(
    name: str,
    projection: str,
    start: tuple[float, float, float],
    pieces: Sequence[tuple[ElementKind, float, float, float]],
    max_abs_curvature: float = DEFAULT_MAX_ABS_CURVATURE,
) -> Alignment:
    """Build an alignment from a start pose and ``(kind, length, curv_start, curv_end)`` pieces."""
    x, y, hdg = start
    s = 0.0
    out: list[Element] = []
    for kind, length, k0, k1 in pieces:
        e = Element(kind, s, x, y, hdg, length, k0, k1)
        out.append(e)
        x, y, hdg = e.end_pose()
        s += length
    return Alignment(name, projection, tuple(out), max_abs_curvature)


# -- file I/O -------------------------------------------------------------------------


def _element_from_table(table: dict[str, Any], i: int, source: str) -> Element:
    where = f"{source}: element {i}"
    kind = table.get("type")
    common = {"type", "s", "x", "y", "hdg", "length"}
    allowed = {
        "line": common,
        "arc": common | {"curvature"},
        "spiral": common | {"curv_start", "curv_end"},
    }
    if not isinstance(kind, str) or kind not in allowed:
        raise AlignmentError(f"{where}: key 'type' must be one of line, arc, spiral, got {kind!r}")
    unknown = set(table) - allowed[kind]
    missing = allowed[kind] - set(table)
    if unknown:
        raise AlignmentError(f"{where}: unknown key(s) {sorted(unknown)} for a {kind}")
    if missing:
        raise AlignmentError(f"{where}: missing key(s) {sorted(missing)} for a {kind}")
    values: dict[str, float] = {}
    for key in allowed[kind] - {"type"}:
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise AlignmentError(f"{where}: key {key!r} must be a finite number, got {v!r}")
        values[key] = float(v)
    k0 = values.get("curvature", values.get("curv_start", 0.0))
    k1 = values.get("curvature", values.get("curv_end", 0.0))
    shape: ElementKind = kind  # type: ignore[assignment]  # one of allowed's keys
    return Element(
        shape, values["s"], values["x"], values["y"], values["hdg"], values["length"], k0, k1
    )


def load(path: str | Path) -> Alignment:
    """Read and validate an alignment TOML file."""
    p = Path(path)
    data = read_toml(p, AlignmentError, "alignment file not found")
    f = validate_file(AlignmentFile, data, p, AlignmentError)
    elements = tuple(_element_from_table(t, i, str(p)) for i, t in enumerate(f.element))
    head = f.alignment
    return Alignment(head.name, head.projection, elements, head.max_abs_curvature, str(p))


class AlignmentHead(FileModel):
    """``[alignment]``: the reference line's name, its frame and its curvature limit."""

    name: str = Field(min_length=1, description="the map's name")
    projection: str = Field(min_length=1, description="the plane's PROJ string")
    max_abs_curvature: float = Field(DEFAULT_MAX_ABS_CURVATURE, gt=0.0, le=1.0)  # [1/m]


class AlignmentFile(FileModel):
    """An ``alignment.toml``: the head and its ``[[element]]`` tables (each checked by its
    type: line, arc or spiral)."""

    alignment: AlignmentHead = Field(description="an [alignment] table with name, projection")
    element: list[dict[str, Any]] = Field(min_length=1, description="[[element]] tables")


def dumps(alignment: Alignment, header: str = "") -> str:
    """The alignment as TOML text (floats written in full precision)."""
    from sim.config.tomlio import dumps_toml

    elements = []
    for e in alignment.elements:
        table: dict[str, Any] = {"type": e.kind}
        table.update({k: float(getattr(e, k)) for k in ("s", "x", "y", "hdg", "length")})
        if e.kind == "arc":
            table["curvature"] = float(e.curv_start)
        elif e.kind == "spiral":
            table.update(curv_start=float(e.curv_start), curv_end=float(e.curv_end))
        elements.append(table)
    head = {
        "name": alignment.name,
        "projection": alignment.projection,
        "max_abs_curvature": float(alignment.max_abs_curvature),
    }
    return dumps_toml({"alignment": head, "element": elements}, header)


def reference_polyline(align: Alignment, spacing: float = 0.5) -> Polyline:
    """The alignment's reference line as a uniformly sampled polyline."""
    smp = align.sample(spacing)
    xs, ys, step = resample(smp.x, smp.y, spacing)
    return Polyline(xs, ys, step)

"""CommonRoad in, its first stage: the file's lanelets read with commonroad-io's XML and
checked (bounds, widths, links), each refusal one line naming the file and the lanelet."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.config.errors import MapError
from sim.config.world import SensorParams
from sim.mapbuild.opendrive_checks import MAX_COORDINATE

FloatArray = NDArray[np.float64]
DEFAULT_SPEED = 27.78  # [m/s] of every imported lane (CommonRoad's speed signs are not read)
MAX_LANELETS = 200_000  # a 40 km road is hundreds; more is not a road
MAX_POINTS = 2_000_000  # bound points in one file
MIN_WIDTH = 0.5  # [m] bounds nearer than this are not a lane
MAX_JOIN_GAP = 1.0  # [m] a lanelet's end from its successor's start
ON_LANELET = 0.05  # [m] a point this near a lanelet's outline is on it
ON_ROUTE = 0.5  # [m] beyond half the lane's width: a start or goal this near is on the route
WIDTH_SPREAD = 0.5  # [m] a lanelet whose width varies more is said to lose it
VIEW_RANGE = SensorParams().view_range  # [m] the imported scenario's camera (where a run stops)


@dataclass(frozen=True)
class RawLanelet:
    """A lanelet as the file gives it (checked before commonroad-io builds its own)."""

    id: int
    left: FloatArray  # (n, 2)
    right: FloatArray  # (n, 2)
    successors: tuple[int, ...]
    predecessors: tuple[int, ...]
    adj_left: int | None
    adj_left_same: bool
    adj_right: int | None
    adj_right_same: bool

    @property
    def centre(self) -> FloatArray:
        return 0.5 * (self.left + self.right)

    @property
    def width(self) -> float:
        return float(np.mean(np.hypot(*(self.left - self.right).T)))

    @property
    def length(self) -> float:
        c = self.centre
        return float(np.sum(np.hypot(*np.diff(c, axis=0).T)))


def _number(text: str | None, where: str) -> float:
    try:
        value = float(text) if text is not None else math.nan
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or abs(value) > MAX_COORDINATE:
        raise MapError(f"{where}: {text!r} is not a finite coordinate in metres")
    return value


def _bound(el: Any, name: str, where: str) -> FloatArray:
    bound = el.find(name)
    if bound is None:
        raise MapError(f"{where}: has no <{name}>")
    n = len(bound.findall("point"))
    xs, ys = bound.xpath("point/x/text()"), bound.xpath("point/y/text()")
    try:
        pts = np.column_stack((np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)))
        fine = len(xs) == len(ys) == n and bool(
            np.all(np.isfinite(pts)) and np.abs(pts).max(initial=0.0) <= MAX_COORDINATE
        )
    except ValueError:
        fine = False
    if not fine:  # the slow way, to name the point
        for i, p in enumerate(bound.findall("point")):
            _number(p.findtext("x"), f"{where} {name} point {i} x")
            _number(p.findtext("y"), f"{where} {name} point {i} y")
    if n < 2:
        raise MapError(f"{where}: its {name} has {n} point(s); a bound needs at least 2")
    return pts


def _ref(el: Any, tag: str, where: str) -> list[int]:
    out = []
    for r in el.findall(tag):
        try:
            out.append(int(r.get("ref", "")))
        except ValueError:
            raise MapError(f"{where}: <{tag} ref={r.get('ref')!r}> is not a lanelet id") from None
    return out


def read_lanelets(path: Path) -> tuple[Any, dict[int, RawLanelet]]:
    """The root element and the lanelets of a CommonRoad file, checked (module docstring)."""
    if not path.is_file():
        raise MapError(f"{path}: file not found")
    from lxml import etree  # parses a 40 km road's 20 MB in a quarter of ElementTree's time

    parser = etree.XMLParser(resolve_entities=False, no_network=True, remove_comments=True)
    try:
        root = etree.parse(str(path), parser).getroot()
    except etree.XMLSyntaxError as exc:
        raise MapError(f"{path}: not XML ({exc})") from None
    if root.tag != "commonRoad":
        raise MapError(
            f"{path}: not a CommonRoad scenario (its root element is <{root.tag}>, "
            "not <commonRoad>)"
        )
    elements = root.findall("lanelet")
    if not elements:
        raise MapError(f"{path}: a CommonRoad file without lanelets: no road to import")
    if len(elements) > MAX_LANELETS:
        raise MapError(f"{path}: {len(elements)} lanelets; at most {MAX_LANELETS} are read")
    lanelets: dict[int, RawLanelet] = {}
    points = 0
    for el in elements:
        try:
            lid = int(el.get("id", ""))
        except ValueError:
            raise MapError(f"{path}: lanelet id={el.get('id')!r} is not an integer") from None
        where = f"{path}: lanelet {lid}"
        if lid in lanelets:
            raise MapError(f"{where}: the id is used twice")
        left, right = _bound(el, "leftBound", where), _bound(el, "rightBound", where)
        points += len(left) + len(right)
        if points > MAX_POINTS:
            raise MapError(f"{path}: more than {MAX_POINTS} bound points; not a road")
        if len(left) != len(right):
            raise MapError(
                f"{where}: its left bound has {len(left)} points and its right bound "
                f"{len(right)}; CommonRoad needs as many on each"
            )

        def adjacent(tag: str, where: str = where, el: Any = el) -> tuple[int | None, bool]:
            a = el.find(tag)
            if a is None:
                return None, True
            ids = _ref(el, tag, where)
            direction = a.get("drivingDir", "same")
            if direction not in ("same", "opposite"):
                raise MapError(f"{where}: <{tag} drivingDir={direction!r}>: same or opposite")
            return ids[0], direction == "same"

        al, al_same = adjacent("adjacentLeft")
        ar, ar_same = adjacent("adjacentRight")
        lanelets[lid] = RawLanelet(
            lid, left, right, tuple(_ref(el, "successor", where)),
            tuple(_ref(el, "predecessor", where)), al, al_same, ar, ar_same,
        )  # fmt: skip
    for lane in lanelets.values():
        named = [*lane.successors, *lane.predecessors, lane.adj_left, lane.adj_right]
        for other in named:
            if other is not None and other not in lanelets:
                raise MapError(
                    f"{path}: lanelet {lane.id} links to lanelet {other}, not in the file"
                )
        if lane.id in lane.successors or lane.id in lane.predecessors:
            raise MapError(f"{path}: lanelet {lane.id} is its own successor or predecessor")
    return root, lanelets


def check_bounds(path: Path, lane: RawLanelet) -> None:
    """The left bound left of the right one, at least ``MIN_WIDTH`` apart, at each vertex."""
    c = lane.centre
    step = np.diff(c, axis=0)
    if not np.any(np.hypot(*step.T) > 1e-6):
        raise MapError(f"{path}: lanelet {lane.id} has no length (all its points coincide)")
    # the direction at each vertex: the step after it, or the nearest non-zero one (a
    # vertex given twice has a zero step)
    length = np.hypot(*step.T)
    moving = np.flatnonzero(length > 1e-6)
    ahead = np.searchsorted(moving, np.arange(len(c)))
    tangent = step[moving[np.minimum(ahead, moving.size - 1)]]
    across = lane.left - lane.right
    side = tangent[:, 0] * across[:, 1] - tangent[:, 1] * across[:, 0]
    gap = np.hypot(*across.T)
    bad = np.flatnonzero((side <= 0.0) | (gap < MIN_WIDTH))
    if bad.size:
        i = int(bad[0])
        what = (
            f"its bounds are {gap[i]:.2f} m apart (a lane is at least {MIN_WIDTH:g} m)"
            if gap[i] < MIN_WIDTH
            else "its bounds cross (the left bound is right of the right one)"
        )
        raise MapError(f"{path}: lanelet {lane.id} at vertex {i}: {what}")
    where = crossing(lane.left, lane.right)
    if where:
        raise MapError(f"{path}: lanelet {lane.id}: its outline crosses itself ({where})")


def crossing(left: FloatArray, right: FloatArray) -> str:
    """Where the outline of bounds ``left`` and ``right`` (each in driving order) crosses
    itself, as shapely says it (``"Self-intersection[x y]"``); empty for a simple polygon."""
    from shapely import Polygon
    from shapely.validation import explain_validity

    ring = np.vstack((left, right[::-1]))
    ring = ring[np.concatenate(([True], np.any(np.diff(ring, axis=0) != 0.0, axis=1)))]
    if len(ring) < 3:
        return ""
    poly = Polygon(ring)
    return "" if poly.is_valid else explain_validity(poly)


def check_adjacency(path: Path, lanelets: dict[int, RawLanelet], lid: int) -> None:
    """A lanelet's neighbours name it back (CommonRoad: a same-direction left neighbour
    has it as its right one; an opposite one has it as its left one) and are not itself."""
    lane = lanelets[lid]
    for side, other, same in (
        ("adjacentLeft", lane.adj_left, lane.adj_left_same),
        ("adjacentRight", lane.adj_right, lane.adj_right_same),
    ):
        if other is None:
            continue
        if other == lid:
            raise MapError(f"{path}: lanelet {lid}: its {side} is itself")
        o = lanelets[other]
        if side == "adjacentLeft":
            back, back_same = (
                (o.adj_right, o.adj_right_same) if same else (o.adj_left, o.adj_left_same)
            )
        else:
            back, back_same = (
                (o.adj_left, o.adj_left_same) if same else (o.adj_right, o.adj_right_same)
            )
        want = (
            ("adjacentRight" if same else "adjacentLeft")
            if side == "adjacentLeft"
            else ("adjacentLeft" if same else "adjacentRight")
        )
        if back != lid or back_same != same:
            way = "same" if same else "opposite"
            raise MapError(
                f"{path}: lanelet {lid} has lanelet {other} as its {side} ({way} direction), "
                f"but lanelet {other}'s {want} is "
                f"{'lanelet ' + str(back) if back is not None else 'none'}: the two disagree"
            )


def station(centre: FloatArray, x: float, y: float) -> tuple[float, float]:
    """Arc length along ``centre`` of the point nearest (x, y), and its distance."""
    seg = np.diff(centre, axis=0)
    length = np.hypot(*seg.T)
    s0 = np.concatenate(([0.0], np.cumsum(length)))
    rel = np.array([x, y]) - centre[:-1]
    u = np.clip(np.einsum("ij,ij->i", rel, seg) / np.maximum(length**2, 1e-12), 0.0, 1.0)
    foot = centre[:-1] + u[:, None] * seg
    gap = np.hypot(*(foot - np.array([x, y])).T)
    i = int(np.argmin(gap))
    return float(s0[i] + u[i] * length[i]), float(gap[i])

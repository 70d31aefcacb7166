"""Routes and lanes through a SUMO net (sumolib): which edges, which lane, what shape.

A *route* is a chain of normal edges (no internal ones) driven in order. It comes from, in
this order of precedence:

1. the scenario: ``route.edges`` (checked to be connected), or ``route.from_edge`` and
   ``route.to_edge`` joined by the net's shortest path;
2. the map's metadata file (``<name>.map.json``, ``routes.forward`` / ``routes.backward``);
3. the net itself, for a single road: the edges are joined into chains along their
   connections, ignoring turnarounds (netconvert adds a U-turn connection at every dead
   end by default) and junction-internal edges. One chain is a one-way road (``forward``
   only); two chains whose ends meet are the two directions of a two-way road. ``forward``
   is the chain whose first edge is named ``-<id>`` (netconvert's name for the lanes right
   of an OpenDRIVE reference line, i.e. along it; for OSM ways, against the way's
   direction), else the first in name order. Anything else is ambiguous and has to be named.

The *lane*: ``route.lane`` is SUMO's lane index (0 = the rightmost) on the route's first
edge; by default the rightmost lane there that allows passenger cars. From there the lane
is *followed*: onto the next edge by the net's connections from it (where a lane splits,
the one whose shape continues it, nearest its end), so a lane that begins beside it (a
climbing lane, the extra lane of a 2+1 road) leaves it where it is. Where the lane ends
(no connection onward: a merge, a lane drop), the route changes into the nearest lane of
the same edge that goes on (the left one first), blending from one lane's centre to the
other's over as long as a driver takes it at the lane's speed (:func:`change_length`), at
most ``MERGE_SHARE`` of the edge, or, where that edge is too short (netconvert cuts an
OpenDRIVE road at every lane section, so a taper is an edge of its own), begun on the edges
before it for as far back as the lane it merges into runs beside it; each such
change is a :class:`LaneChange`. A lane that ends with no lane to merge into is an error
naming the edge: the route stops there. The lane's shape is the chain of its lane shapes
and of the junction-internal lanes that connect them (SUMO's ``via`` lanes), with the
lane width at every point, so the width may vary along the route; points that would
take it backwards (a fold) are dropped.

Beside the ego lane, the *left neighbour* is what its left border borders: the next lane of
the same edge (a multi-lane road), else the innermost lane of the reverse edge (the
oncoming lane of a two-way road), else nothing.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.config.errors import RoadError

FloatArray = NDArray[np.float64]
DIRECTIONS = ("forward", "backward")
#: a lane change where the ego's lane ends is as long as a driver takes it at the lane's
#: speed limit: the quintic's peak lateral acceleration (10 sqrt(3) / 3 w / T^2) at most
#: LANE_CHANGE_ACCEL and its peak jerk (60 w / T^3) at most LANE_CHANGE_JERK, for the offset
#: w between the two lanes' centres (118 m for 3.5 m at 25 m/s; it was 120 m at any speed)
LANE_CHANGE_ACCEL = 1.0  # [m/s^2]
LANE_CHANGE_JERK = 2.0  # [m/s^3]
MERGE_SHARE = 0.8  # ... at most this share of the edge it happens on


@dataclass(frozen=True)
class LaneChange:
    """Where the route changes lanes because its lane ends: along the route's lane shape
    from ``s_start`` to ``s_end`` [m], on ``edge`` from lane ``from_lane`` to ``to_lane``."""

    s_start: float
    s_end: float
    edge: str
    from_lane: int
    to_lane: int
    needed: float = 0.0  # [m] as long as it should be at the lane's speed (0: not known)


def change_length(offset: float, speed: float) -> float:
    """The length [m] of a lane change across ``offset`` [m] at ``speed`` [m/s] within
    ``LANE_CHANGE_ACCEL`` and ``LANE_CHANGE_JERK`` (the quintic smoothstep of :func:`_blend`).

    >>> round(change_length(3.5, 25.0))
    118
    """
    w = abs(offset)
    seconds = max(
        math.sqrt(10.0 * math.sqrt(3.0) / 3.0 * w / LANE_CHANGE_ACCEL),
        (60.0 * w / LANE_CHANGE_JERK) ** (1.0 / 3.0),
    )
    return speed * seconds


@dataclass(frozen=True)
class RouteSpec:
    """How the scenario names its route (all None: found from metadata or the net)."""

    direction: str = "forward"
    edges: tuple[str, ...] | None = None
    from_edge: str | None = None
    to_edge: str | None = None
    lane: int | None = None

    def key(self) -> str:
        """A stable text of the spec (for caches)."""
        return repr((self.direction, self.edges, self.from_edge, self.to_edge, self.lane))


@dataclass(frozen=True)
class LaneShape:
    """The ego lane of a route: points, widths, the edges and their lane indices."""

    x: FloatArray  # [m]
    y: FloatArray  # [m]
    width: FloatArray  # [m] at each point
    edges: tuple[str, ...]
    lanes: tuple[int, ...]  # SUMO lane index on each edge
    edge_lengths: tuple[float, ...]  # [m]
    opposite_edges: tuple[str, ...]  # the other direction, in its driving order (or none)
    opposite_lengths: tuple[float, ...]  # [m]
    left_x: FloatArray  # [m] the left neighbour's centre line (empty: none)
    left_y: FloatArray
    left_kind: str  # "same_direction", "oncoming" or "none"
    changes: tuple[LaneChange, ...] = ()  # where the lane ended and the route changed lanes


def _normal(net: Any) -> list[Any]:
    return [e for e in net.getEdges() if e.getFunction() in ("", "normal")]


def _is_turnaround(a: Any, b: Any) -> bool:
    return bool(
        a.getFromNode().getID() == b.getToNode().getID()
        and a.getToNode().getID() == b.getFromNode().getID()
    )


def _successors(e: Any) -> list[Any]:
    return [
        o for o in e.getOutgoing() if o.getFunction() in ("", "normal") and not _is_turnaround(e, o)
    ]


def _predecessors(e: Any) -> list[Any]:
    return [
        i for i in e.getIncoming() if i.getFunction() in ("", "normal") and not _is_turnaround(i, e)
    ]


def _chains(net: Any) -> list[list[str]]:
    """Maximal chains of edges joined by exactly one non-turnaround connection."""
    found: list[list[str]] = []
    used: set[str] = set()
    edges = sorted(_normal(net), key=lambda e: e.getID())
    heads = [e for e in edges if len(_predecessors(e)) != 1]
    for head in heads + edges:  # then whatever is left (a loop)
        if head.getID() in used:
            continue
        ids, e = [head.getID()], head
        used.add(head.getID())
        while True:
            nxt = _successors(e)
            if len(nxt) != 1 or nxt[0].getID() in used or len(_predecessors(nxt[0])) != 1:
                break
            e = nxt[0]
            ids.append(e.getID())
            used.add(e.getID())
        found.append(ids)
    return found


def _reverse(net: Any, ids: list[str]) -> list[str] | None:
    """The edges of the other direction, in their driving order, if every edge has one."""
    out = []
    for eid in reversed(ids):
        e = net.getEdge(eid)
        rev = [o for o in _normal(net) if _is_turnaround(e, o)]
        if not rev:
            return None
        out.append(sorted(o.getID() for o in rev)[0])
    return out


def find_route(
    net: Any, spec: RouteSpec, meta: dict[str, Any] | None, path: Path
) -> tuple[list[str], list[str] | None]:
    """The ego edges of the route and the opposite direction's (None: a one-way road)."""

    def check(ids: list[str], what: str) -> list[str]:
        if not ids:
            raise RoadError(f"{path}: {what} is empty")
        for eid in ids:
            if not net.hasEdge(eid):
                raise RoadError(f"{path}: the net has no edge {eid!r} ({what})")
        for a, b in itertools.pairwise(ids):
            if net.getEdge(b) not in net.getEdge(a).getOutgoing():
                raise RoadError(
                    f"{path}: edges {a!r} -> {b!r} of {what} are not connected; "
                    "give route.from_edge and route.to_edge to find a path"
                )
        return ids

    if spec.edges is not None:
        ids = check(list(spec.edges), "route.edges")
        return ids, _reverse(net, ids)
    if spec.from_edge is not None or spec.to_edge is not None:
        if spec.from_edge is None or spec.to_edge is None:
            raise RoadError(f"{path}: give both route.from_edge and route.to_edge")
        for eid in (spec.from_edge, spec.to_edge):
            if not net.hasEdge(eid):
                raise RoadError(f"{path}: the net has no edge {eid!r} (route.from_edge/to_edge)")
        found, _ = net.getShortestPath(net.getEdge(spec.from_edge), net.getEdge(spec.to_edge))
        if not found:
            raise RoadError(f"{path}: no path from edge {spec.from_edge!r} to {spec.to_edge!r}")
        ids = [e.getID() for e in found if e.getFunction() in ("", "normal")]
        return ids, _reverse(net, ids)
    if meta is not None and "routes" in meta:
        routes = meta["routes"]
        if not isinstance(routes, dict):
            raise RoadError(f"{path}: the map metadata's 'routes' must be a table of edge lists")
        other = "backward" if spec.direction == "forward" else "forward"
        ego = routes.get(spec.direction)
        if not isinstance(ego, list) or not all(isinstance(e, str) for e in ego):
            raise RoadError(
                f"{path}: the map metadata's routes.{spec.direction} must be a list of edge ids"
            )
        ids = check(list(ego), f"the map metadata's routes.{spec.direction}")
        opp = routes.get(other)
        return ids, (check(list(opp), f"routes.{other}") if isinstance(opp, list) and opp else None)
    chains = _chains(net)
    if not chains:
        raise RoadError(f"{path}: the net has no drivable edge")
    if len(chains) == 1:
        if spec.direction == "backward":
            raise RoadError(
                f"{path}: a one-way road (one chain of edges): there is no backward direction"
            )
        return chains[0], None
    if len(chains) == 2:
        a, b = chains
        if _reverse(net, a) == b or _ends_meet(net, a, b):
            pair = sorted(chains, key=lambda ids: (not ids[0].startswith("-"), ids[0]))
            ego, opp = (pair[0], pair[1]) if spec.direction == "forward" else (pair[1], pair[0])
            return ego, opp
    raise RoadError(
        f"{path}: the net has {len(chains)} chains of edges, not one road; name the route "
        "with route.edges = [...] or route.from_edge / route.to_edge"
    )


def _ends_meet(net: Any, a: list[str], b: list[str]) -> bool:
    ea, eb = net.getEdge(a[0]), net.getEdge(b[-1])
    fa, fb = net.getEdge(a[-1]), net.getEdge(b[0])
    return bool(
        ea.getFromNode().getID() == eb.getToNode().getID()
        and fa.getToNode().getID() == fb.getFromNode().getID()
    )


def _rightmost_passenger(edge: Any, path: Path) -> int:
    for lane in edge.getLanes():
        if lane.allows("passenger"):
            return int(lane.getIndex())
    raise RoadError(
        f"{path}: edge {edge.getID()!r} has no lane that allows passenger cars "
        "(name another start with route.edges, or a lane with route.lane)"
    )


def _start_lane(edge: Any, lane: int | None, path: Path) -> int:
    """``route.lane`` on the route's first edge (checked), or its rightmost car lane."""
    if lane is None:
        return _rightmost_passenger(edge, path)
    n = len(edge.getLanes())
    if not 0 <= lane < n:
        raise RoadError(
            f"{path}: route.lane = {lane}, but the route's first edge {edge.getID()!r} has "
            f"{n} lane(s) (indices 0..{n - 1}, 0 = rightmost)"
        )
    return lane


def _onward(a: Any, la: int, b: Any) -> int | None:
    """The lane of ``b`` that lane ``la`` of ``a`` continues into (None: it ends): of its
    connections to ``b``, the lane whose shape starts nearest where ``la``'s ends."""
    targets = {
        c.getToLane().getIndex() for c in a.getConnections(b) if c.getFromLane().getIndex() == la
    }
    if not targets:
        return None
    end = np.asarray(a.getLanes()[la].getShape()[-1], dtype=float)

    def gap(lb: int) -> float:
        return float(np.hypot(*(np.asarray(b.getLanes()[lb].getShape()[0], dtype=float) - end)))

    return int(min(sorted(targets), key=gap))


def _merge_into(a: Any, la: int, b: Any) -> int | None:
    """The lane of ``a`` nearest ``la`` (the left one first) that goes on to ``b``."""
    going = {
        c.getFromLane().getIndex()
        for c in a.getConnections(b)
        if a.getLanes()[c.getFromLane().getIndex()].allows("passenger")
    }
    going.discard(la)
    if not going:
        return None
    return int(min(going, key=lambda j: (abs(j - la), j < la)))


def _blend(
    a: list[tuple[float, float]], b: list[tuple[float, float]], wa: float, wb: float, length: float
) -> tuple[list[tuple[float, float]], list[float]]:
    """Lane ``a``'s centre line turning into ``b``'s (two lanes of one edge) over its last
    ``length`` metres: both sampled every metre at the same share of their length, the
    offset between them taken on with the quintic smoothstep ``10 u^3 - 15 u^4 + 6 u^5``
    (its slope and its bend zero at both ends: no curvature step, as a driver's lane
    change); the widths likewise."""
    pa, pb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)

    def at(p: FloatArray, u: FloatArray) -> FloatArray:
        s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))))
        return np.stack([np.interp(u * s[-1], s, p[:, 0]), np.interp(u * s[-1], s, p[:, 1])], 1)

    total = float(np.sum(np.hypot(*np.diff(pa, axis=0).T)))
    n = max(int(total), 2)
    u = np.linspace(0.0, 1.0, n + 1)
    start = max(0.0, 1.0 - length / max(total, 1e-9))
    t = np.clip((u - start) / max(1.0 - start, 1e-9), 0.0, 1.0)
    w = t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
    pts = (1.0 - w)[:, None] * at(pa, u) + w[:, None] * at(pb, u)
    return [(float(x), float(y)) for x, y in pts], ((1.0 - w) * wa + w * wb).tolist()


def _follow(edges: list[Any], first: int, path: Path) -> tuple[list[int], dict[int, int]]:
    """The route's lane on each edge from lane ``first`` of the first, and where it ends
    (edge index -> the lane of that edge it merges into)."""
    lanes = [first]
    merged: dict[int, int] = {}
    for i in range(len(edges) - 1):
        a, b, la = edges[i], edges[i + 1], lanes[i]
        onward = _onward(a, la, b)
        if onward is None:  # the lane ends: change into one that goes on
            into = _merge_into(a, la, b)
            if into is None:
                raise RoadError(
                    f"{path}: lane {la} of edge {a.getID()!r} ends before edge {b.getID()!r} "
                    f"and no lane of {a.getID()!r} goes on: the route stops at edge "
                    f"{a.getID()!r} (give route.edges up to it)"
                )
            merged[i] = into
            onward = _onward(a, into, b)
            assert onward is not None
        lanes.append(onward)
    return lanes, merged


def lane_shape(
    net: Any, ids: list[str], opposite: list[str] | None, lane: int | None, path: Path
) -> LaneShape:
    """The ego lane's points and widths along the route (followed through splits and
    merges, the module docstring), its lane changes and its left neighbour."""
    edges = [net.getEdge(e) for e in ids]
    lanes, merged = _follow(edges, _start_lane(edges[0], lane, path), path)
    pts: list[tuple[float, float]] = []
    widths: list[float] = []
    spans: list[tuple[int, int, int]] = []  # (first point, last point, edge index) of merges
    need: dict[int, float] = {}  # edge index -> [m] the length its lane change asks

    def add(shape: list[tuple[float, float]], width: float | list[float]) -> None:
        ws = width if isinstance(width, list) else [width] * len(shape)
        for p, w in zip(shape, ws, strict=True):
            if not pts or np.hypot(p[0] - pts[-1][0], p[1] - pts[-1][1]) > 1e-3:
                pts.append((float(p[0]), float(p[1])))
                widths.append(float(w))

    mark: list[int] = []  # the first point of each edge's lane in pts
    for i, (e, li) in enumerate(zip(edges, lanes, strict=True)):
        mark.append(len(pts))
        ln = e.getLanes()[li]
        out = li
        if i in merged:
            out = merged[i]
            other = e.getLanes()[out]
            end_a, end_b = np.asarray(ln.getShape()[-1]), np.asarray(other.getShape()[-1])
            needed = change_length(float(np.hypot(*(end_b - end_a))), float(ln.getSpeed()))
            need[i] = needed
            beside = _alongside(edges, lanes, merged, i, needed)
            if len(beside) > 1:  # the edge is short: the change begins on the ones before
                add(ln.getShape(), float(ln.getWidth()))
                target, target_w = _chain(net, edges, beside)
                start, need[i] = _blend_tail(
                    pts, widths, mark[beside[0][0]], target, target_w, float(ln.getSpeed())
                )
                spans.append((start, len(pts) - 1, i))
            else:
                length = min(needed, MERGE_SHARE * float(e.getLength()))
                shape, ws = _blend(
                    ln.getShape(), other.getShape(), ln.getWidth(), other.getWidth(), length
                )
                first = len(pts)
                add(shape, ws)
                n_blend = round(length)
                spans.append((max(first, len(pts) - 1 - n_blend), len(pts) - 1, i))
        else:
            add(ln.getShape(), float(ln.getWidth()))
        if i + 1 < len(edges):
            via = _via(net, e, out, edges[i + 1], lanes[i + 1])
            if via is not None:
                add(via.getShape(), float(via.getWidth()))
    keep = _no_folds(pts)
    arr = np.asarray(pts, dtype=float)[keep]
    width_arr = np.asarray(widths, dtype=float)[keep]
    if arr.shape[0] < 2:
        raise RoadError(f"{path}: the route's lane has fewer than two points")
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(arr, axis=0).T))))
    index = np.cumsum(keep) - 1  # the kept point at or before each original point
    changes = tuple(
        LaneChange(
            float(s[max(index[a], 0)]),
            float(s[max(index[b], 0)]),
            edges[i].getID(),
            lanes[i],
            merged[i],
            round(need[i], 3),
        )
        for a, b, i in spans
    )
    left_x, left_y, kind = _left_neighbour(net, edges, lanes, opposite)
    return LaneShape(
        arr[:, 0],
        arr[:, 1],
        width_arr,
        tuple(ids),
        tuple(lanes),
        tuple(float(e.getLength()) for e in edges),
        tuple(opposite or ()),
        tuple(float(net.getEdge(e).getLength()) for e in opposite or ()),
        left_x,
        left_y,
        kind,
        changes,
    )


def _alongside(
    edges: list[Any], lanes: list[int], merged: dict[int, int], i: int, needed: float
) -> list[tuple[int, int]]:
    """The lane the route merges into at the end of edge ``i``, followed back over the
    route's edges while it runs beside the route's own lane and the edges so far are too
    short for the change (``MERGE_SHARE`` of them under ``needed`` [m]): ``(edge index,
    lane index)`` pairs in driving order, ending with edge ``i``'s."""
    found = [(i, merged[i])]
    length = float(edges[i].getLength())
    j = i
    while MERGE_SHARE * length < needed and j > 0 and (j - 1) not in merged:
        a, b, t = edges[j - 1], edges[j], found[0][1]
        feeders = {
            c.getFromLane().getIndex()
            for c in a.getConnections(b)
            if c.getToLane().getIndex() == t and c.getFromLane().getIndex() != lanes[j - 1]
        }
        if not feeders:
            break
        start = np.asarray(b.getLanes()[t].getShape()[0], dtype=float)
        nearest = min(
            sorted(feeders),
            key=lambda k: float(np.hypot(*(np.asarray(a.getLanes()[k].getShape()[-1]) - start))),
        )
        j -= 1
        found.insert(0, (j, int(nearest)))
        length += float(a.getLength())
    return found


def _chain(
    net: Any, edges: list[Any], lanes: list[tuple[int, int]]
) -> tuple[FloatArray, FloatArray]:
    """The points and widths of a lane followed over ``(edge index, lane index)`` pairs,
    with the junction-internal lanes between them."""
    pts: list[tuple[float, float]] = []
    ws: list[float] = []
    for k, (j, t) in enumerate(lanes):
        lane = edges[j].getLanes()[t]
        shapes = [(lane.getShape(), float(lane.getWidth()))]
        if k + 1 < len(lanes):
            via = _via(net, edges[j], t, edges[lanes[k + 1][0]], lanes[k + 1][1])
            if via is not None:
                shapes.append((via.getShape(), float(via.getWidth())))
        for shape, w in shapes:
            for p in shape:
                if not pts or math.hypot(p[0] - pts[-1][0], p[1] - pts[-1][1]) > 1e-3:
                    pts.append((float(p[0]), float(p[1])))
                    ws.append(w)
    return np.asarray(pts, dtype=float), np.asarray(ws, dtype=float)


def _blend_tail(
    pts: list[tuple[float, float]],
    widths: list[float],
    first: int,
    target: FloatArray,
    target_w: FloatArray,
    speed: float,
) -> tuple[int, float]:
    """The route's line from point ``first`` on turning into ``target``'s, in place, as
    :func:`_blend` does on one edge but over several: resampled every metre, and over the
    last metres that :func:`change_length` asks for the offset where the change begins (at
    most ``MERGE_SHARE`` of the line), the offset from ``target`` taken off with the quintic
    smoothstep. Within the change the line is ``target``'s shifted by that offset, so the
    jogs netconvert leaves in a narrowing lane (its centre moves as it narrows) do not bend
    it. Returns the point where the change begins and the length it asks [m]."""
    from sim.world.polyline import Polyline, resample

    own = np.asarray(pts[first:], dtype=float)
    own_w = np.asarray(widths[first:], dtype=float)
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(own, axis=0).T))))
    grid = np.linspace(0.0, s[-1], max(int(s[-1]), 2) + 1)
    x, y, w = (np.interp(grid, s, v) for v in (own[:, 0], own[:, 1], own_w))
    line = Polyline(*resample(target[:, 0], target[:, 1], 0.5))
    st, d = line.to_frenet(x, y)
    cap = MERGE_SHARE * float(s[-1])
    needed = change_length(float(d[-1]), speed)
    for _ in range(2):  # the offset where the change begins, and the length it asks
        begin = int(np.searchsorted(grid, s[-1] - min(needed, cap)))
        needed = change_length(float(d[begin]), speed)
    length = min(needed, cap)
    u = np.clip(1.0 - (s[-1] - grid) / max(length, 1e-9), 0.0, 1.0)
    blend = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
    begin = int(np.searchsorted(grid, s[-1] - length))
    tx, ty = line.to_xy(st, (1.0 - blend) * d[begin])
    inside = blend > 0.0
    x, y = np.where(inside, tx, x), np.where(inside, ty, y)
    ts = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(target, axis=0).T))))
    tw = np.interp(st * ts[-1] / max(line.length, 1e-9), ts, target_w)
    del pts[first:], widths[first:]
    pts.extend(zip(x.tolist(), y.tolist(), strict=True))
    widths.extend(((1.0 - blend) * w + blend * tw).tolist())
    return first + max(begin, 0), needed


def _no_folds(pts: list[tuple[float, float]]) -> NDArray[np.bool_]:
    """Which points to keep so that the line never goes back: a point whose step turns
    more than 90 degrees from the last kept step (joins of shapes that overlap, a lane
    shape stitched onto one that starts behind its end) is dropped."""
    keep = np.ones(len(pts), dtype=bool)
    last: tuple[float, float] | None = None  # the last kept step
    prev = pts[0] if pts else (0.0, 0.0)
    for j in range(1, len(pts)):
        step = (pts[j][0] - prev[0], pts[j][1] - prev[1])
        if last is not None and step[0] * last[0] + step[1] * last[1] <= 0.0:
            keep[j] = False
            continue
        last, prev = step, pts[j]
    return keep


def _via(net: Any, a: Any, la: int, b: Any, lb: int) -> Any | None:
    """The junction-internal lane from lane ``la`` of ``a`` to lane ``lb`` of ``b``."""
    best = None
    for c in a.getConnections(b):
        if c.getFromLane().getIndex() != la:
            continue
        via = c.getViaLaneID()
        try:
            lane = net.getLane(via) if via else None
        except KeyError:  # read without internal edges
            lane = None
        if c.getToLane().getIndex() == lb:
            return lane
        best = best or lane
    return best


def _left_neighbour(
    net: Any, edges: list[Any], lanes: list[int], opposite: list[str] | None
) -> tuple[FloatArray, FloatArray, str]:
    pts: list[tuple[float, float]] = []
    kinds = set()
    rev = list(reversed(opposite)) if opposite else None
    for i, (e, li) in enumerate(zip(edges, lanes, strict=True)):
        if li + 1 < len(e.getLanes()):
            pts += [tuple(p) for p in e.getLanes()[li + 1].getShape()]
            kinds.add("same_direction")
        elif rev is not None and i < len(rev):
            o = net.getEdge(rev[i])
            inner = o.getLanes()[-1]  # the opposite lane next to the centre line
            pts += [tuple(p) for p in reversed(inner.getShape())]
            kinds.add("oncoming")
    if not pts:
        return np.zeros(0), np.zeros(0), "none"
    arr = np.asarray(pts, dtype=float)
    step = np.hypot(np.diff(arr[:, 0]), np.diff(arr[:, 1]))
    arr = arr[np.concatenate(([True], step > 1e-3))]  # the joins once
    return (
        arr[:, 0].copy(),
        arr[:, 1].copy(),
        "oncoming"
        if kinds == {"oncoming"}
        else ("same_direction" if kinds == {"same_direction"} else "mixed"),
    )

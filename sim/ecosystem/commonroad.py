"""CommonRoad in and out, through commonroad-io (TUM's reference reader and writer).

**In** (``ldmsim map import scenario.xml -o DIR``). The route is a chain of successor
lanelets: the one from the planning problem's initial lanelet to its goal (the shortest
by length; a goal given by position is the lanelet under the goal's centre), on past the
goal while each lanelet has one successor (the camera looks ahead), or the lanelets named
with ``--lanelets``. Each route lanelet becomes a SUMO edge (id
``l<lanelet id>``) whose lanes are the route lanelet and its same-direction neighbours
(rightmost first), each lane on its lanelet's own centre line (the mean of its bounds)
and as wide as its bounds are apart on average (a SUMO lane has one width). When every
route lanelet has an oncoming neighbour on its left, those neighbours make the opposite
direction. Successor links become the lanes' connections. ``DIR/<stem>.map.json`` names
the two directions' edges; ``DIR/scenario.toml`` drives the mid-lane baseline from the
initial state (station, speed) to the goal (its station, and its last time step as the
duration). The initial position is taken as the rear axle.

Before any of that the file is checked: it must be CommonRoad XML with lanelets, every
bound with at least two finite points, left and right bounds of one length that do not
cross (the left bound left of the right one at every vertex), links that name lanelets
of the file, and a route that does not break. Each refusal is one line naming the file
and the lanelet.

Lost on the way in: traffic signs and lights (speed limits: every lane gets
``DEFAULT_SPEED``), obstacles, lanelets off the route and its neighbours, width changes
within a lanelet (its mean width is kept).

**Out** (``ldmsim export commonroad SRC -o X.xml``, :func:`export_commonroad`). The part
of the route a scenario drives (``EXPORT_BEHIND`` behind its start to a view range past
its stop) as a chain of lanelets, one per SUMO edge, bounds every ``EXPORT_SPACING``
metres, each with its left neighbour (oncoming or same direction, as wide as the net's
lane) unless ``--lanes ego``; the planning problem (the start's pose and set-point, the
stop as a goal rectangle within the run's step budget); from a run folder, the driven
body as the ego's dynamic obstacle (its centre, heading, speed and steering every step).
The file is checked against the schema commonroad-io ships before it is moved into place.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.kernels import wrap
from sim.config.errors import MapError, UserError
from sim.config.map_meta import SUFFIX as MAP_SUFFIX
from sim.config.map_meta import MapMeta, projection_of
from sim.config.world import SensorParams
from sim.mapbuild.build import MAX_COORDINATE
from sim.world.geo import LOCAL_PROJECTION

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


# -- the route ------------------------------------------------------------------------------
def _chain(path: Path, lanelets: dict[int, RawLanelet], ids: Sequence[int]) -> list[int]:
    for lid in ids:
        if lid not in lanelets:
            raise MapError(f"{path}: --lanelets names lanelet {lid}, not in the file")
    for a, b in itertools.pairwise(ids):
        if b not in lanelets[a].successors:
            raise MapError(
                f"{path}: --lanelets {a} -> {b}: lanelet {b} is not a successor of {a} "
                f"(its successors: {list(lanelets[a].successors) or 'none'})"
            )
    if len(set(ids)) != len(ids):
        raise MapError(f"{path}: --lanelets names a lanelet twice (a route drives each once)")
    return list(ids)


def _shortest(lanelets: dict[int, RawLanelet], start: int, goals: set[int]) -> list[int] | None:
    """Fewest-metres successor path from ``start`` to a goal lanelet (Dijkstra)."""
    import heapq

    best = {start: lanelets[start].length}
    before: dict[int, int] = {}
    heap = [(best[start], start)]
    while heap:
        d, lid = heapq.heappop(heap)
        if lid in goals:
            out = [lid]
            while out[-1] in before:
                out.append(before[out[-1]])
            return out[::-1]
        if d > best[lid]:
            continue
        for nxt in lanelets[lid].successors:
            nd = d + lanelets[nxt].length
            if nd < best.get(nxt, math.inf):
                best[nxt], before[nxt] = nd, lid
                heapq.heappush(heap, (nd, nxt))
    return None


def _dead_end(lanelets: dict[int, RawLanelet], start: int) -> int:
    """The farthest lanelet reachable from ``start`` along successors (where it breaks)."""
    seen, queue, last = {start}, deque([start]), start
    while queue:
        last = queue.popleft()
        for nxt in lanelets[last].successors:
            if nxt not in seen:
                seen.add(nxt)
                queue.append(nxt)
    return last


@dataclass(frozen=True)
class Problem:
    """What the file's first planning problem says: where, how fast, the goal."""

    id: int
    position: tuple[float, float]
    velocity: float  # [m/s]
    goal_lanelets: frozenset[int]
    goal_position: tuple[float, float] | None
    goal_time: float | None  # [time steps] the goal's latest time step


def _on_lanelets(lanelets: dict[int, RawLanelet], x: float, y: float) -> list[int]:
    """The lanelets under (x, y): within half their width (and ``ON_LANELET``) of their
    centre line, ends included (a start exactly on a lanelet's first edge is on it)."""
    out = []
    for lane in lanelets.values():
        ring = np.vstack((lane.left, lane.right))
        lo, hi = ring.min(axis=0) - ON_LANELET, ring.max(axis=0) + ON_LANELET
        if not (lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1]):
            continue
        _, gap = _station(lane.centre, x, y)
        if gap <= 0.5 * lane.width + ON_LANELET:
            out.append(lane.id)
    return out


def route_lanelets(
    path: Path,
    lanelets: dict[int, RawLanelet],
    problem: Problem | None,
    explicit: Sequence[int] | None,
) -> list[int]:
    """The route: ``explicit``, else from the planning problem, else the only chain."""
    if explicit:
        return _chain(path, lanelets, explicit)
    if problem is None:
        heads = [lid for lid, lane in lanelets.items() if not lane.predecessors]
        if len(heads) == 1:
            ids = [heads[0]]
            while len(lanelets[ids[-1]].successors) == 1:
                nxt = lanelets[ids[-1]].successors[0]
                if nxt in ids:
                    break
                ids.append(nxt)
            if not lanelets[ids[-1]].successors:
                return ids
        raise MapError(
            f"{path}: no planning problem and no single chain of lanelets: name the route "
            "with --lanelets ID,ID,..."
        )
    starts = _on_lanelets(lanelets, *problem.position)
    if not starts:
        raise MapError(
            f"{path}: planning problem {problem.id}: its initial position "
            f"({problem.position[0]:.2f}, {problem.position[1]:.2f}) is on no lanelet"
        )
    goals = set(problem.goal_lanelets)
    if not goals and problem.goal_position is not None:
        goals = set(_on_lanelets(lanelets, *problem.goal_position))
    if not goals:  # no goal on the map: the successor chain to its end
        goals = {lid for lid, lane in lanelets.items() if not lane.successors}
    found = [r for r in (_shortest(lanelets, s, goals) for s in sorted(starts)) if r]
    if not found:
        start = sorted(starts)[0]
        end = _dead_end(lanelets, start)
        raise MapError(
            f"{path}: planning problem {problem.id}: no chain of successors from lanelet "
            f"{start} to the goal's lanelet(s) {sorted(goals)}: the route breaks at lanelet "
            f"{end} (its successors: {list(lanelets[end].successors) or 'none'}); a goal in "
            "another lane needs a lane change: name the route with --lanelets ID,ID,..."
        )
    route = min(found, key=lambda r: sum(lanelets[i].length for i in r))
    # on past the goal while the way is plain (one successor): the camera looks ahead
    while len(lanelets[route[-1]].successors) == 1:
        nxt = lanelets[route[-1]].successors[0]
        if nxt in route:
            break
        route.append(nxt)
    return route


def read_problem(path: Path, root: Any, lanelets: dict[int, RawLanelet]) -> Problem | None:
    """The first planning problem of the file, read by commonroad-io's own factory from the
    tree already parsed (with the lanelets its goals name: it needs their outlines)."""
    if root.find("planningProblem") is None:
        return None
    from commonroad.common.reader.file_reader_xml import PlanningProblemSetFactory
    from commonroad.scenario.lanelet import Lanelet, LaneletNetwork

    named = {
        int(r.get("ref", "-1"))
        for r in root.iterfind("planningProblem/goalState/position/lanelet")
        if (r.get("ref") or "").lstrip("-").isdigit()
    }
    goals = [
        Lanelet(lanelets[i].left, lanelets[i].centre, lanelets[i].right, i)
        for i in sorted(named) if i in lanelets
    ]  # fmt: skip
    try:
        problems = PlanningProblemSetFactory.create_from_xml_node(
            root, LaneletNetwork.create_from_lanelet_list(goals)
        )
    except Exception as exc:  # commonroad-io raises anything on a file it cannot read
        first = (str(exc).splitlines() or [""])[0][:200]
        raise MapError(
            f"{path}: commonroad-io cannot read its planning problem "
            f"({type(exc).__name__}: {first})"
        ) from None
    items = sorted(problems.planning_problem_dict.items())
    if not items:
        return None
    pid, pp = items[0]
    state = pp.initial_state
    pos = np.asarray(getattr(state, "position", (math.nan, math.nan)), dtype=float).ravel()
    velocity = float(getattr(state, "velocity", 0.0) or 0.0)
    if pos.size != 2 or not np.all(np.isfinite(pos)) or not math.isfinite(velocity):
        raise MapError(f"{path}: planning problem {pid}: its initial state has no finite position")
    goal_ids: set[int] = set()
    for ids in (pp.goal.lanelets_of_goal_position or {}).values():
        goal_ids.update(int(i) for i in ids)
    goal_pos = None
    latest: float | None = None
    for st in pp.goal.state_list:
        shape = getattr(st, "position", None)
        centre = getattr(shape, "center", None)
        if goal_pos is None and centre is not None:
            c = np.asarray(centre, dtype=float).ravel()
            if c.size == 2 and np.all(np.isfinite(c)):
                goal_pos = (float(c[0]), float(c[1]))
        steps = getattr(st, "time_step", None)
        end = getattr(steps, "end", steps)
        if isinstance(end, (int, float)) and math.isfinite(end) and end > 0:
            latest = float(end) if latest is None else max(latest, float(end))
    return Problem(
        int(pid), (float(pos[0]), float(pos[1])), velocity, frozenset(goal_ids), goal_pos, latest
    )


# -- the SUMO net ---------------------------------------------------------------------------
def _same_direction(lanelets: dict[int, RawLanelet], lid: int) -> list[int]:
    """``lid`` and its same-direction neighbours, rightmost first."""
    right: list[int] = []
    cur = lanelets[lid]
    while cur.adj_right is not None and cur.adj_right_same and cur.adj_right not in right:
        right.append(cur.adj_right)
        cur = lanelets[cur.adj_right]
    left: list[int] = []
    cur = lanelets[lid]
    while cur.adj_left is not None and cur.adj_left_same and cur.adj_left not in left:
        left.append(cur.adj_left)
        cur = lanelets[cur.adj_left]
    return [*reversed(right), lid, *left]


def _oncoming(lanelets: dict[int, RawLanelet], lanes: list[int]) -> list[int] | None:
    """The oncoming lanes left of ``lanes`` (the leftmost's opposite neighbour and those
    beside it in its own direction), rightmost in *their* direction first."""
    top = lanelets[lanes[-1]]
    if top.adj_left is None or top.adj_left_same:
        return None
    inner = lanelets[top.adj_left]
    outer: list[int] = []
    cur = inner
    while cur.adj_right is not None and cur.adj_right_same and cur.adj_right not in outer:
        outer.append(cur.adj_right)
        cur = lanelets[cur.adj_right]
    return [*reversed(outer), inner.id]


def _shape(points: FloatArray) -> str:
    keep = np.concatenate(([True], np.hypot(*np.diff(points, axis=0).T) > 1e-6))
    return " ".join(f"{x:.6f},{y:.6f}" for x, y in points[keep])


@dataclass(frozen=True)
class Imported:
    """What :func:`import_commonroad` wrote."""

    net: Path
    scenario: Path
    route: tuple[int, ...]  # lanelet ids
    opposite: bool  # whether the oncoming lanes came along
    notes: tuple[str, ...]


def import_commonroad(
    source: str | Path,
    folder: str | Path,
    lanelets: Sequence[int] | None = None,
    force: bool = False,
) -> Imported:
    """A CommonRoad scenario's route as an ldmsim map folder (the module docstring)."""
    from sim.ecosystem.output import staged_folder

    src = Path(source)
    target = Path(folder)
    root, lanes = read_lanelets(src)
    problem = read_problem(src, root, lanes)
    route = route_lanelets(src, lanes, problem, lanelets)
    seen: set[int] = set()
    todo = list(route)
    while todo:  # the route's neighbours, theirs, ...: each names its neighbours back
        lid = todo.pop()
        if lid not in seen:
            seen.add(lid)
            check_adjacency(src, lanes, lid)
            todo += [o for o in (lanes[lid].adj_left, lanes[lid].adj_right) if o is not None]
    groups = [_same_direction(lanes, lid) for lid in route]
    oncoming = [_oncoming(lanes, g) for g in groups]
    notes: list[str] = []
    opposite = all(o is not None for o in oncoming)
    if not opposite and any(o is not None for o in oncoming):
        have = sum(o is not None for o in oncoming)
        notes.append(
            f"{have} of the {len(route)} route lanelets have an oncoming neighbour: the "
            "opposite direction is left out (ldmsim's road has it all along or not at all)"
        )
    used = {lid for g in groups for lid in g}
    if opposite:
        used |= {lid for o in oncoming if o for lid in o}
    for lid in sorted(used):
        check_bounds(src, lanes[lid])
    spread = {}  # a SUMO lane has one width: say where that is far off
    for lid in sorted(used):
        w = np.hypot(*(lanes[lid].left - lanes[lid].right).T)
        if w.max() - w.min() > WIDTH_SPREAD:
            spread[lid] = (float(w.min()), float(w.max()))
    if spread:
        lid, (lo, hi) = max(spread.items(), key=lambda kv: kv[1][1] - kv[1][0])
        notes.append(
            f"{len(spread)} lanelet(s) vary in width by more than {WIDTH_SPREAD:g} m (most: "
            f"lanelet {lid}, {lo:.2f}-{hi:.2f} m): each lane is its lanelet's mean width"
        )
    obstacles = sum(len(root.findall(t)) for t in ("staticObstacle", "dynamicObstacle", "obstacle"))
    counts = (
        ("obstacle(s)", obstacles),
        ("traffic sign(s)", len(root.findall("trafficSign"))),
        ("traffic light(s)", len(root.findall("trafficLight"))),
    )
    lost = [f"{n} {what}" for what, n in counts if n]
    if lost:
        notes.append(
            f"not imported: {', '.join(lost)} (every lane gets {DEFAULT_SPEED * 3.6:.0f} km/h)"
        )
    for a, b in itertools.pairwise(route):
        gap = float(np.hypot(*(lanes[a].centre[-1] - lanes[b].centre[0])))
        if gap > MAX_JOIN_GAP:
            raise MapError(
                f"{src}: lanelet {a} ends {gap:.2f} m from the start of its successor {b} "
                f"(at most {MAX_JOIN_GAP:g} m): the route breaks there"
            )
    stem = _stem(src)
    if target.exists() and not target.is_dir():
        raise MapError(f"{target}: is a file; -o names the folder for the net")
    mine = [target / n for n in (f"{stem}.net.xml", f"{stem}{MAP_SUFFIX}", "scenario.toml")]
    there = [p for p in mine if p.exists()]
    if there and not force:
        raise MapError(f"{there[0]}: exists; give --force to replace the import's files")
    with staged_folder(target, force, merge=True) as stage:
        net = _write_net(src, stage, stem, lanes, route, groups, oncoming if opposite else None)
        routes: dict[str, list[str]] = {"forward": [f"l{i}" for i in route]}
        if opposite:
            routes["backward"] = [f"l{o[-1]}" for o in reversed(oncoming) if o]
        MapMeta(
            name=stem,
            projection=_projection(root),
            lane_width_m=round(float(np.median([lanes[i].width for i in route])), 3),
            length_m=round(sum(lanes[i].length for i in route), 3),
            source=f"CommonRoad {src.name}, lanelets {route[0]} .. {route[-1]}",
            routes=routes,
        ).write(stage)
        lane = groups[0].index(route[0])
        scenario = _write_scenario(src, stage, stem, lanes, route, lane, problem, root, notes)
    return Imported(target / net.name, target / scenario.name, tuple(route), opposite, tuple(notes))


def _stem(src: Path) -> str:
    import re

    name = re.sub(r"[^A-Za-z0-9_]+", "_", src.stem.removesuffix(".xml")).strip("_")
    return name or "commonroad"


def _projection(root: Any) -> str:
    """The file's PROJ string (its geoReference) if it has one, else a local frame."""
    geo = (root.findtext("location/geoTransformation/geoReference") or "").strip()
    if geo.startswith("+proj"):
        return geo
    return LOCAL_PROJECTION


def _write_net(
    src: Path,
    stage: Path,
    stem: str,
    lanes: dict[int, RawLanelet],
    route: list[int],
    groups: list[list[int]],
    oncoming: list[list[int] | None] | None,
) -> Path:
    from xml.sax.saxutils import quoteattr

    from sim.mapbuild.build import netconvert_binary, netconvert_error, run_netconvert

    ends = [lanes[route[0]].centre[0]]
    for a, b in itertools.pairwise(route):
        ends.append(0.5 * (lanes[a].centre[-1] + lanes[b].centre[0]))
    ends.append(lanes[route[-1]].centre[-1])
    nodes = ["<nodes>"]
    for k, (x, y) in enumerate(ends):
        nodes.append(f'  <node id="n{k}" x="{x:.6f}" y="{y:.6f}" type="priority"/>')
    nodes.append("</nodes>")
    edges = ["<edges>"]
    conns = ["<connections>"]

    def edge(eid: str, a: int, b: int, group: list[int]) -> None:
        main = lanes[group[len(group) // 2]].centre
        edges.append(
            f'  <edge id={quoteattr(eid)} from="n{a}" to="n{b}" priority="1" '
            f'numLanes="{len(group)}" speed="{DEFAULT_SPEED}" spreadType="center" '
            f'shape="{_shape(main)}">'
        )
        for i, lid in enumerate(group):
            lane = lanes[lid]
            edges.append(
                f'    <lane index="{i}" width="{lane.width:.4f}" shape="{_shape(lane.centre)}"/>'
            )
        edges.append("  </edge>")

    def connect(here: list[int], there: list[int]) -> None:
        for i, lid in enumerate(here):
            for j, nxt in enumerate(there):
                if nxt in lanes[lid].successors:
                    conns.append(
                        f'  <connection from="l{route_of[lid]}" '
                        f'to="l{route_of[nxt]}" fromLane="{i}" toLane="{j}"/>'
                    )

    route_of: dict[int, int] = {}
    for k, g in enumerate(groups):
        for lid in g:
            route_of[lid] = route[k]
        edge(f"l{route[k]}", k, k + 1, g)
    if oncoming is not None:
        for k, o in enumerate(oncoming):
            assert o is not None
            for lid in o:
                route_of[lid] = o[-1]
            edge(f"l{o[-1]}", k + 1, k, o)
    for k in range(len(groups) - 1):
        connect(groups[k], groups[k + 1])
    if oncoming is not None:
        for k in range(len(oncoming) - 1, 0, -1):
            here, there = oncoming[k], oncoming[k - 1]
            assert here is not None and there is not None
            connect(here, there)
    edges.append("</edges>")
    conns.append("</connections>")
    files = {"nod": nodes, "edg": edges, "con": conns}
    paths = {}
    for kind, lines in files.items():
        p = stage / f"{stem}.{kind}.xml"
        p.write_text("\n".join(lines) + "\n", encoding="utf-8")
        paths[kind] = p
    net = stage / f"{stem}.net.xml"
    cmd = [
        netconvert_binary(),
        "--node-files", str(paths["nod"]),
        "--edge-files", str(paths["edg"]),
        "--connection-files", str(paths["con"]),
        "--output-file", str(net),
        "--offset.disable-normalization", "true",
        "--no-turnarounds", "true",
        "--precision", "6",
    ]  # fmt: skip
    proc = run_netconvert(cmd, src)
    for p in paths.values():
        p.unlink()
    if proc.returncode != 0 or not net.is_file():
        raise MapError(f"netconvert could not build the net of {src}: {netconvert_error(proc)}")
    return net


def _station(centre: FloatArray, x: float, y: float) -> tuple[float, float]:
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


def _write_scenario(
    src: Path,
    stage: Path,
    stem: str,
    lanes: dict[int, RawLanelet],
    route: list[int],
    lane: int,
    problem: Problem | None,
    root: Any,
    notes: list[str],
) -> Path:
    from sim.config.tomlio import dumps_toml

    centre = np.vstack([lanes[i].centre for i in route])
    length = float(np.sum(np.hypot(*np.diff(centre, axis=0).T)))
    route_table: dict[str, Any] = {"map": f"{stem}.net.xml"}
    if lane:  # the route lanelet is not the rightmost of its edge
        route_table["lane"] = lane
    speed = 25.0
    half = 0.5 * float(np.median([lanes[i].width for i in route])) + ON_ROUTE
    if problem is not None:
        start, off = _station(centre, *problem.position)
        if off > half:
            notes.append(
                f"the initial position is {off:.1f} m from the route's centre line (its lane "
                f"is {2 * (half - ON_ROUTE):.1f} m wide): the scenario starts at the route's start"
            )
            start = 0.0
        elif start > 1.0:
            route_table["start"] = round(start, 3)
        if 0.0 < problem.velocity <= 60.0:
            speed = round(problem.velocity, 3)
        else:
            notes.append(
                f"the initial velocity {problem.velocity:g} m/s is no set-point (0, 60]: "
                "the scenario drives at 25 m/s"
            )
        stop: float | None = None
        if problem.goal_position is not None:
            stop, off = _station(centre, *problem.goal_position)
            if off > half:
                stop = None
        else:  # a goal lanelet on the route: its middle
            at = 0.0
            for lid in route:
                if lid in problem.goal_lanelets:
                    stop = at + 0.5 * lanes[lid].length
                    break
                at += lanes[lid].length
        if stop is not None and start + 1.0 < stop < length - 1.0:
            route_table["stop"] = round(stop, 3)
        else:
            has_goal = problem.goal_position is not None or bool(problem.goal_lanelets)
            if start >= length - VIEW_RANGE:  # ldmsim stops a view range short of the end
                route_table["stop"] = round(length - 1.0, 3)
            end = (
                "the scenario drives to the route's end"
                if "stop" in route_table
                else f"the run stops the camera's view range ({VIEW_RANGE:g} m) short of the "
                "route's end"
            )
            if has_goal:
                notes.append(f"the goal is not on the route ahead of the start: {end}")
        if problem.goal_time is not None:
            try:
                dt = float(root.get("timeStepSize", "nan"))
            except ValueError:
                dt = math.nan
            if math.isfinite(dt) and dt > 0.0 and problem.goal_time * dt <= 86400.0:
                route_table["duration"] = round(problem.goal_time * dt, 3)
    scenario = {
        "name": f"{stem}_midlane",
        "seed": 0,
        "route": route_table,
        "speed": {"value": speed},
        "planner": {"kind": "midlane"},
        "controller": {"kind": "pure_pursuit"},
    }
    note = (
        f"The mid-lane baseline on the route of the CommonRoad scenario {src.name}\n"
        f"(lanelets {route[0]} .. {route[-1]}, {length:.0f} m), imported by "
        "`ldmsim map import` (sim/ecosystem/commonroad.py)."
    )
    path = stage / "scenario.toml"
    path.write_text(dumps_toml(scenario, note), encoding="utf-8")
    return path


# -- out ------------------------------------------------------------------------------------
#: vertices of the exported bounds every this many metres (the road's own stations are 1 m;
#: a 2 m chord sits 5 mm inside an R 100 m arc)
EXPORT_SPACING = 2.0
EXPORT_BEHIND = 10.0  # [m] of the route exported behind the start (the body's overhang)
COUNTRY = "ZAM"  # CommonRoad's code for a made-up country (the road is not a real place's)


@dataclass(frozen=True)
class Exported:
    """What :func:`export_commonroad` wrote."""

    path: Path
    lanelets: int
    neighbours: str  # what the left neighbour lanelets are: oncoming, same_direction, ...
    trajectory_steps: int  # the ego obstacle's time steps (0: a scenario, no run)
    ended: str = ""  # how the run ended (metrics.json end_reason; "": a scenario)


def _edge_pieces(src: Any) -> list[tuple[float, str, float]]:
    """``(start station, left neighbour kind, its width)`` of each edge of the route."""
    import sumolib

    road = src.road
    net = sumolib.net.readNet(str(src.net))
    rev = list(reversed(road.opposite_edges)) if road.opposite_edges else None
    out: list[tuple[float, str, float]] = []
    last = 0.0
    for i, (eid, li) in enumerate(zip(road.edges, road.lanes, strict=True)):
        e = net.getEdge(eid)
        lanes = e.getLanes()
        if li + 1 < len(lanes):
            kind, width = "same_direction", float(lanes[li + 1].getWidth())
        elif rev is not None and i < len(rev):
            kind, width = "oncoming", float(net.getEdge(rev[i]).getLanes()[-1].getWidth())
        else:
            kind, width = "none", 0.0
        x0, y0 = lanes[li].getShape()[0]
        s0 = 0.0 if i == 0 else float(road.to_frenet([x0], [y0])[0][0])
        last = max(last, min(s0, road.length))
        out.append((last, kind, width))
    return out


def lanelet_network(src: Any, neighbours: bool = True) -> tuple[Any, list[int], str]:
    """The route's ego lane as a chain of lanelets (one per SUMO edge), with its left
    neighbour (same direction or oncoming, as wide as the net's lane) beside each piece.
    Returns the network, the ego lanelet ids in driving order and the neighbours' kind."""
    from commonroad.common.common_lanelet import LaneletType
    from commonroad.scenario.lanelet import Lanelet, LaneletNetwork

    road = src.road
    # the part of the route the scenario drives: from a little behind its start to a view
    # range past its stop (the camera looks that far ahead there)
    lo = max(0.0, src.start - EXPORT_BEHIND)
    hi = min(road.length, src.stop + float(src.scenario.sensor.view_range))
    n = max(2, round((hi - lo) / EXPORT_SPACING) + 1)
    s = np.linspace(lo, hi, n)
    cx, cy = road.to_xy(s, np.zeros(n))
    lx, ly = road.to_xy(s, road.half_width_at(s))
    rx, ry = road.to_xy(s, -road.half_width_at(s))
    pieces = _edge_pieces(src) if neighbours else [(0.0, "none", 0.0)]
    spans = []  # the edges within [lo, hi]: where each begins, its neighbour
    for k, (p0, kind, width) in enumerate(pieces):
        p1 = pieces[k + 1][0] if k + 1 < len(pieces) else road.length
        if p1 > lo and p0 < hi:
            spans.append((max(p0, lo), kind, width))
    # one lanelet per edge on the export's own vertices; consecutive ones share their end
    # vertices (successors meet exactly); an edge shorter than a vertex step is skipped
    fixed: list[tuple[int, int, str, float]] = []
    for j, (_, kind, width) in enumerate(spans):
        first = fixed[-1][1] if fixed else 0
        last = n - 1 if j + 1 == len(spans) else int(np.searchsorted(s, spans[j + 1][0] - 1e-9))
        if last > first:
            fixed.append((first, last, kind, width))
    ego_ids = [1000 + k for k in range(len(fixed))]
    lanelets = []
    kinds = sorted({kind for *_, kind, _ in fixed if kind != "none"})
    country = {LaneletType.COUNTRY}
    for k, (a, b, kind, width) in enumerate(fixed):
        sl = slice(a, b + 1)
        left = np.column_stack((lx[sl], ly[sl]))
        right = np.column_stack((rx[sl], ry[sl]))
        centre = np.column_stack((cx[sl], cy[sl]))
        nid = 100000 + k
        adj: dict[str, Any] = {}
        if kind != "none":
            adj = {"adjacent_left": nid, "adjacent_left_same_direction": kind == "same_direction"}
        lanelets.append(
            Lanelet(
                left, centre, right, ego_ids[k],
                predecessor=[ego_ids[k - 1]] if k > 0 else None,
                successor=[ego_ids[k + 1]] if k + 1 < len(fixed) else None,
                lanelet_type=country, **adj,
            )
        )  # fmt: skip
        if kind == "none":
            continue
        hw = road.half_width_at(s[sl])
        ox, oy = road.to_xy(s[sl], hw + width)
        outer = np.column_stack((ox, oy))
        mid = 0.5 * (outer + left)
        prev = fixed[k - 1][2] if k > 0 else None
        nxt = fixed[k + 1][2] if k + 1 < len(fixed) else None
        if kind == "same_direction":
            lanelets.append(
                Lanelet(
                    outer, mid, left, nid,
                    predecessor=[nid - 1] if prev == kind else None,
                    successor=[nid + 1] if nxt == kind else None,
                    adjacent_right=ego_ids[k], adjacent_right_same_direction=True,
                    lanelet_type=country,
                )
            )  # fmt: skip
        else:  # oncoming: its own direction is the other way, its left bound the shared one
            lanelets.append(
                Lanelet(
                    left[::-1], mid[::-1], outer[::-1], nid,
                    predecessor=[nid + 1] if nxt == kind else None,
                    successor=[nid - 1] if prev == kind else None,
                    adjacent_left=ego_ids[k], adjacent_left_same_direction=False,
                    lanelet_type=country,
                )
            )  # fmt: skip
    kind_text = "+".join(kinds) if kinds else "none"
    return LaneletNetwork.create_from_lanelet_list(lanelets), ego_ids, kind_text


def _map_name(name: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9]", "", name)[:60] or "ldmsim"


def commonroad_scenario(src: Any, neighbours: bool = True) -> tuple[Any, Any, Exported]:
    """The CommonRoad scenario and planning problem of a scenario (and its run)."""
    from commonroad.common.util import AngleInterval, Interval
    from commonroad.geometry.shape import Rectangle
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
    from commonroad.scenario.scenario import (
        GeoTransformation,
        Location,
        Scenario,
        ScenarioID,
        Tag,
    )
    from commonroad.scenario.state import CustomState, InitialState

    road = src.road
    network, _, kind = lanelet_network(src, neighbours)
    tags = {Tag.LANE_FOLLOWING}
    tags.add(Tag.ONCOMING_TRAFFIC if "oncoming" in kind else Tag.NO_ONCOMING_TRAFFIC)
    tags.add(Tag.SINGLE_LANE if kind == "none" else Tag.TWO_LANE)
    location = Location(geo_transformation=GeoTransformation(geo_reference=_map_projection(src)))
    scenario = Scenario(
        dt=src.dt, scenario_id=ScenarioID(country_id=COUNTRY, map_name=_map_name(src.name),
                                          map_id=1),
        tags=tags, location=location,
    )  # fmt: skip
    scenario.add_objects(network)
    d = src.driven
    if d is not None:  # the run's own first state
        x0, y0, yaw0, v0 = float(d.x[0]), float(d.y[0]), float(d.yaw[0]), float(d.v[0])
    else:
        px, py = road.to_xy([src.start], [0.0])
        x0, y0 = float(px[0]), float(py[0])
        yaw0, v0 = float(road.heading_at([src.start])[0]), float(src.speed)
    initial = InitialState(
        position=np.array([x0, y0]), orientation=wrap(yaw0), velocity=v0, yaw_rate=0.0,
        slip_angle=0.0, acceleration=0.0, time_step=0,
    )  # fmt: skip
    gx, gy = road.to_xy([src.stop], [0.0])
    heading = wrap(float(road.heading_at([src.stop])[0]))
    lane_width = 2.0 * float(road.half_width_at([src.stop])[0])
    goal_shape = Rectangle(
        GOAL_LENGTH, lane_width, center=np.array([gx[0], gy[0]]), orientation=heading
    )
    # the goal as a rectangle (a lanelet goal would be written instead of it, and the stop lost)
    goal = GoalRegion(
        [CustomState(time_step=Interval(0, int(src.steps)), position=goal_shape,
                     orientation=AngleInterval(heading - 0.5, heading + 0.5))],
    )  # fmt: skip
    problem_id = 900000000
    problems = PlanningProblemSet([PlanningProblem(problem_id, initial, goal)])
    steps = 0
    if d is not None:
        scenario.add_objects(_ego_obstacle(src, problem_id + 1))
        steps = len(d.t)
    ended = d.ended if d is not None else ""
    done = Exported(Path(), len(network.lanelets), kind, steps, ended)
    return scenario, problems, done


GOAL_LENGTH = 10.0  # [m] along the lane, the goal's rectangle at the stop


def _map_projection(src: Any) -> str:
    """The map's PROJ string: its metadata's, else the net's own where its coordinates are
    the projection's (no netOffset), else a local frame."""
    from sim.ecosystem.source import net_origin

    proj = projection_of(src.net)
    if proj is not None and proj.startswith("+proj"):
        return proj
    origin = net_origin(src.net)
    if origin.projection and origin.offset == (0.0, 0.0):
        return origin.projection
    return LOCAL_PROJECTION


def _ego_obstacle(src: Any, obstacle_id: int) -> Any:
    """The driven run as the ego's dynamic obstacle: its body (a rectangle about its
    middle) at every step, the rear-axle pose moved forward to the body's centre."""
    from commonroad.geometry.shape import Rectangle
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.state import InitialState, KSState
    from commonroad.scenario.trajectory import Trajectory

    d = src.driven
    centre = src.body_centre(d.x, d.y, d.yaw)
    yaw = np.array([wrap(float(a)) for a in d.yaw])
    shape = Rectangle(float(src.vehicle.length), float(src.vehicle.width))
    states = [
        KSState(time_step=k, position=centre[k], orientation=float(yaw[k]),
                velocity=float(d.v[k]), steering_angle=float(d.steer[k]))
        for k in range(1, len(d.t))
    ]  # fmt: skip
    first = InitialState(
        time_step=0, position=centre[0], orientation=float(yaw[0]), velocity=float(d.v[0]),
        yaw_rate=0.0, slip_angle=0.0, acceleration=0.0,
    )  # fmt: skip
    prediction = TrajectoryPrediction(Trajectory(1, states), shape) if states else None
    return DynamicObstacle(obstacle_id, ObstacleType.CAR, shape, first, prediction)


def commonroad_xsd() -> Path:
    """The CommonRoad XML schema commonroad-io ships."""
    import commonroad

    root = Path(commonroad.__file__).parent
    for rel in (
        "scenario_definition/xml_definition_files/XML_commonRoad_XSD.xsd",
        "common/xml_definition_files/XML_commonRoad_XSD.xsd",
    ):
        if (root / rel).is_file():
            return root / rel
    raise FileNotFoundError("commonroad-io ships no XML_commonRoad_XSD.xsd")


def schema_errors(path: Path, xsd: Path) -> list[str]:
    """What ``xsd`` (lxml) finds wrong with the XML file ``path`` (empty: valid)."""
    from lxml import etree

    schema = etree.XMLSchema(etree.parse(str(xsd)))
    if schema.validate(etree.parse(str(path))):
        return []
    return [f"line {e.line}: {e.message}" for e in schema.error_log]


def export_commonroad(
    source: str | Path, output: str | Path, force: bool = False, neighbours: bool = True
) -> Exported:
    """``ldmsim export commonroad``: a scenario file or a run folder as a CommonRoad
    scenario file (XML, validated against CommonRoad's schema before it is moved into
    place)."""
    import contextlib
    import io

    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile

    from sim.ecosystem.output import check_target, staged_file
    from sim.ecosystem.source import read_source

    out = Path(output)
    if out.is_dir():
        raise UserError(f"{out}: is a folder; -o names the CommonRoad .xml file to write")
    check_target(out, force, Path(source))
    src = read_source(source)
    scenario, problems, done = commonroad_scenario(src, neighbours)
    with staged_file(out, force, Path(source)) as file:
        writer = CommonRoadFileWriter(
            scenario, problems, author="ldmsim", affiliation="",
            source=f"ldmsim export commonroad {Path(source).name}"
            + (f" (the run ended: {done.ended})" if done.ended else ""),
            tags=scenario.tags,
            location=scenario.location,
        )  # fmt: skip
        with contextlib.redirect_stdout(io.StringIO()):
            writer.write_to_file(str(file), OverwriteExistingFile.ALWAYS)
        errors = schema_errors(file, commonroad_xsd())
        if errors:  # ours to fix, not the user's
            raise RuntimeError(f"the CommonRoad file ldmsim wrote is not valid: {errors[0]}")
    return dataclasses.replace(done, path=out)

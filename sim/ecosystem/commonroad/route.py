"""CommonRoad in, the route: the chain of successor lanelets a scenario drives (from the
planning problem's initial lanelet to its goal and on while the road does not branch, or
the lanelets named with ``--lanelets``)."""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.config.errors import MapError
from sim.ecosystem.commonroad.lanelets import ON_LANELET, RawLanelet, station

FloatArray = NDArray[np.float64]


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
    orientation: float  # [rad] the initial heading (NaN: the file gives none)
    goal_lanelets: frozenset[int]
    goal_position: tuple[float, float] | None
    goal_time: float | None  # [time steps] the goal's latest time step
    #: the file gives a goal position that was not read (its format's, say): why, or ""
    goal_unread: str = ""


def _on_lanelets(lanelets: dict[int, RawLanelet], x: float, y: float) -> list[int]:
    """The lanelets under (x, y): within half their width (and ``ON_LANELET``) of their
    centre line, ends included (a start exactly on a lanelet's first edge is on it)."""
    out = []
    for lane in lanelets.values():
        ring = np.vstack((lane.left, lane.right))
        lo, hi = ring.min(axis=0) - ON_LANELET, ring.max(axis=0) + ON_LANELET
        if not (lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1]):
            continue
        _, gap = station(lane.centre, x, y)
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


def read_versions() -> tuple[str, ...]:
    """The CommonRoad format versions commonroad-io's reader reads."""
    from commonroad import SUPPORTED_COMMONROAD_VERSIONS

    return tuple(sorted(SUPPORTED_COMMONROAD_VERSIONS))


def version_hint(root: Any) -> str:
    """What the file's format version has to do with it: the version it declares and the
    versions read (empty for a file of one of those versions)."""
    version = str(root.get("commonRoadVersion") or "").strip()
    versions = read_versions()
    if version in versions:
        return ""
    declared = f"declares format version {version!r}" if version else "declares no version"
    return (
        f"; the file {declared}, and commonroad-io reads {', '.join(versions)} (convert it "
        "with commonroad-scenario-designer)"
    )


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
            f"({type(exc).__name__}: {first}){version_hint(root)}"
        ) from None
    items = sorted(problems.planning_problem_dict.items())
    if not items:
        return None
    pid, pp = items[0]
    state = pp.initial_state
    pos = np.asarray(getattr(state, "position", (math.nan, math.nan)), dtype=float).ravel()
    velocity = float(getattr(state, "velocity", 0.0) or 0.0)
    heading = getattr(state, "orientation", None)
    orientation = float(heading) if isinstance(heading, (int, float)) else math.nan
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
    unread = ""
    node = next((n for n in root.iterfind("planningProblem") if n.get("id") == str(pid)), None)
    given = node is not None and node.find("goalState/position") is not None
    if given and goal_pos is None and not goal_ids:
        unread = "its goal region was not read" + (version_hint(root) or " (no shape ldmsim reads)")
    return Problem(
        int(pid), (float(pos[0]), float(pos[1])), velocity, orientation, frozenset(goal_ids),
        goal_pos, latest, unread,
    )  # fmt: skip

"""CommonRoad in, the last stage: the route written as a SUMO net (through netconvert), its
``<stem>.map.json`` and the scenario that drives it (:func:`import_commonroad`)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.kernels import wrap
from sim.config.errors import MapError
from sim.config.map_meta import SUFFIX as MAP_SUFFIX
from sim.config.map_meta import MapMeta
from sim.config.scenario import MIN_STEPS, Scenario
from sim.config.world import SensorParams
from sim.ecosystem.commonroad.lanelets import (
    DEFAULT_SPEED,
    MAX_JOIN_GAP,
    ON_ROUTE,
    VIEW_RANGE,
    WIDTH_SPREAD,
    RawLanelet,
    check_adjacency,
    check_bounds,
    read_lanelets,
    station,
)
from sim.ecosystem.commonroad.route import Problem, read_problem, route_lanelets
from sim.world.geo import LOCAL_PROJECTION

#: [m/s^2] the imported scenario's curve speed (``speed.curve_lateral_accel``): what a driver
#: accepts in a junction's turn or a bend (people take curves at 1-4 m/s^2), so the baseline
#: slows for them as written
IMPORT_CURVE_ACCEL = 2.5
DT: float = Scenario.model_fields["dt"].default  # [s] the imported scenario's step
MIN_VIEW_RANGE: float = next(
    m.ge for m in SensorParams.model_fields["view_range"].metadata if getattr(m, "ge", None)
)  # [m] the camera's shortest view range
START_MOVE = 0.1  # [m] a start this far off the lane's centre line is noted when moved onto it
START_TURN = 1.0  # [deg] ... a start heading this far off the lane's

FloatArray = NDArray[np.float64]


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
    mine = [target / n for n in (f"{stem}.net.xml", f"{stem}{MAP_SUFFIX}", "scenario.toml", NOTES)]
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
            lane_widths=_lane_widths(lanes, route, oncoming if opposite else None),
        ).write(stage)
        lane = groups[0].index(route[0])
        scenario = _write_scenario(src, stage, stem, lanes, route, lane, problem, root, notes)
        _runs_as_written(src, scenario)
        (stage / NOTES).write_text(
            "".join(f"note: {n}\n" for n in notes) or "no notes: nothing was left out\n",
            encoding="utf-8",
        )
    return Imported(target / net.name, target / scenario.name, tuple(route), opposite, tuple(notes))


def _lane_widths(
    lanes: dict[int, RawLanelet], route: list[int], oncoming: list[list[int] | None] | None
) -> dict[str, list[list[float]]]:
    """The real width of each direction's lane along its route, ``[x, y, width]`` at its
    lanelets' centre vertices (map.json's ``lane_widths``: the road's limits follow the
    lanelets' bounds, not the SUMO lane's one width)."""

    def along(ids: list[int]) -> list[list[float]]:
        out = []
        for lid in ids:
            lane = lanes[lid]
            width = np.hypot(*(lane.left - lane.right).T)
            out += [[round(float(x), 3), round(float(y), 3), round(float(w), 3)]
                    for (x, y), w in zip(lane.centre, width, strict=True)]  # fmt: skip
        return out

    out = {"forward": along(route)}
    if oncoming is not None:  # the other way: each group's rightmost in its own direction
        out["backward"] = along([o[0] for o in reversed(oncoming) if o])
    return out


#: the import's notes, beside its net (what it printed: what it moved, fitted or left out)
NOTES = "import_notes.txt"


def _runs_as_written(src: Path, scenario: Path) -> None:
    """The written scenario loads and sets up as ``ldmsim run`` would (its road, camera and
    stop), or the import fails saying why: an import never writes a scenario that cannot
    be driven."""
    from sim.config import scenario as scenario_io
    from sim.config.errors import UserError
    from sim.run.loop import stop_station
    from sim.world.road import scenario_road
    from sim.world.sensor import LaneSensor

    try:
        sc = scenario_io.load(scenario)
        road = scenario_road(sc.map_path(), sc.route)
        LaneSensor(road, sc.sensor, np.random.default_rng(0))
        stop = stop_station(road, sc.route, sc.sensor.view_range)
        if not sc.route.start < stop:
            raise UserError(f"its start, {sc.route.start:g} m, is not before its stop, {stop:.1f}")
    except UserError as exc:
        raise MapError(f"{src}: the imported scenario would not run as written: {exc}") from None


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

    from sim.mapbuild.netconvert import netconvert_binary, netconvert_error, run_netconvert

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
    if problem is not None:
        speed = _from_problem(src, centre, length, lanes, route, problem, root, route_table, notes)
    start = float(route_table.get("start", 0.0))
    sensor = _fit_view(src, length, start, speed, route_table, notes)
    scenario: dict[str, Any] = {
        "name": f"{stem}_midlane",
        "seed": 0,
        "route": route_table,
        # a driver slows for a junction's turn: the envelope caps the speed at
        # sqrt(IMPORT_CURVE_ACCEL / |kappa|) ahead
        "speed": {"value": speed, "curve_lateral_accel": IMPORT_CURVE_ACCEL},
        "planner": {"kind": "midlane"},
        "controller": {"kind": "pure_pursuit"},
    }
    if sensor is not None:
        scenario["sensor"] = sensor
    note = (
        f"The mid-lane baseline on the route of the CommonRoad scenario {src.name}\n"
        f"(lanelets {route[0]} .. {route[-1]}, {length:.0f} m), imported by "
        "`ldmsim map import` (sim/ecosystem/commonroad/)."
    )
    path = stage / "scenario.toml"
    path.write_text(dumps_toml(scenario, note), encoding="utf-8")
    return path


def _from_problem(
    src: Path, centre: FloatArray, length: float, lanes: dict[int, RawLanelet],
    route: list[int], problem: Problem, root: Any, route_table: dict[str, Any],
    notes: list[str],
) -> float:  # fmt: skip
    """The start, the set-point, the stop and the duration of a planning problem on the
    route (into ``route_table``); returns the set-point [m/s]. What it moves, it notes."""
    half = 0.5 * float(np.median([lanes[i].width for i in route])) + ON_ROUTE
    start, off = station(centre, *problem.position)
    if off > half:
        notes.append(
            f"the initial position is {off:.1f} m from the route's centre line (its lane "
            f"is {2 * (half - ON_ROUTE):.1f} m wide): the scenario starts at the route's start"
        )
        start = 0.0
    else:
        _moved_onto_the_lane(centre, start, off, problem.orientation, notes)
        if start > 1.0:
            route_table["start"] = round(start, 3)
        else:
            start = 0.0
    speed = 25.0
    if 0.0 < problem.velocity <= 60.0:
        speed = round(problem.velocity, 3)
    else:
        notes.append(
            f"the initial velocity {problem.velocity:g} m/s is no set-point (0, 60]: "
            "the scenario drives at 25 m/s"
        )
    if problem.goal_unread:
        notes.append(f"{problem.goal_unread}: the scenario drives on to the route's end")
    _stop(centre, length, lanes, route, problem, start, speed, half, route_table, notes)
    if problem.goal_time is not None:
        dt = _time_step(src, root)
        if dt is not None and problem.goal_time * dt <= 86400.0:
            duration = problem.goal_time * dt
            shortest = MIN_STEPS * DT
            if duration < shortest:
                notes.append(
                    f"the goal's last time step is {duration:g} s after the start, fewer than "
                    f"a run's {MIN_STEPS} steps: the scenario drives {shortest:g} s"
                )
                duration = shortest
            route_table["duration"] = round(duration, 3)
    return speed


def _time_step(src: Path, root: Any) -> float | None:
    """The file's ``timeStepSize`` [s] (None: it gives none); one that is no positive
    finite number is refused, as a scenario's ``dt`` would be."""
    text = root.get("timeStepSize")
    if text is None:
        return None
    try:
        dt = float(text)
    except ValueError:
        dt = math.nan
    if not (math.isfinite(dt) and 0.0 < dt <= 60.0):
        raise MapError(f"{src}: timeStepSize = {text!r}: allowed a number of seconds in (0, 60]")
    return dt


def _moved_onto_the_lane(
    centre: FloatArray, start: float, off: float, heading: float, notes: list[str]
) -> None:
    """Notes how far the start is moved: ldmsim starts a run on the lane's centre line,
    along the lane."""
    s0 = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(centre, axis=0).T))))
    i = min(int(np.searchsorted(s0, start, side="right")) - 1, len(centre) - 2)
    lane = math.atan2(*(centre[i + 1] - centre[i])[::-1])
    if not math.isfinite(heading):
        notes.append(
            "the initial state gives no finite orientation: the scenario starts along the lane"
        )
    turn = abs(math.degrees(wrap(heading - lane))) if math.isfinite(heading) else 0.0
    if off > START_MOVE or turn > START_TURN:
        notes.append(
            f"the initial position is {off:.2f} m off the lane's centre line and its heading "
            f"{turn:.1f} deg off the lane's: the scenario starts on the centre line, along the "
            "lane (ldmsim's runs start there)"
        )


def _stop(
    centre: FloatArray, length: float, lanes: dict[int, RawLanelet], route: list[int],
    problem: Problem, start: float, speed: float, half: float, route_table: dict[str, Any],
    notes: list[str],
) -> None:  # fmt: skip
    """The goal's station as the run's stop, at least a run's shortest drive past the
    start; or a note where the goal is not on the route ahead."""
    stop: float | None = None
    if problem.goal_position is not None:
        stop, off = station(centre, *problem.goal_position)
        if off > half:
            stop = None
    else:  # a goal lanelet on the route: its middle
        at = 0.0
        for lid in route:
            if lid in problem.goal_lanelets:
                stop = at + 0.5 * lanes[lid].length
                break
            at += lanes[lid].length
    shortest = MIN_STEPS * DT * speed + 1.0  # [m] a run of MIN_STEPS steps, and a metre
    if stop is not None and start < stop < start + shortest <= length - 1.0:
        notes.append(
            f"the goal is {stop - start:.1f} m past the start, fewer than a run's {MIN_STEPS} "
            f"steps at {speed:g} m/s: the stop is {shortest:.1f} m past the start"
        )
        stop = start + shortest
    if stop is not None and start + 1.0 < stop < length - 1.0:
        route_table["stop"] = round(stop, 3)
        return
    has_goal = problem.goal_position is not None or bool(problem.goal_lanelets)
    if start >= length - VIEW_RANGE:  # ldmsim stops a view range short of the end
        route_table["stop"] = round(length - 1.0, 3)
    end = (
        "the scenario drives to the route's end"
        if "stop" in route_table
        else f"the run stops the camera's view range ({VIEW_RANGE:g} m) short of the route's end"
    )
    if has_goal:
        notes.append(f"the goal is not on the route ahead of the start: {end}")


def _fit_view(
    src: Path, length: float, start: float, speed: float, route_table: dict[str, Any],
    notes: list[str],
) -> dict[str, float] | None:  # fmt: skip
    """The camera's view range fitted to a route shorter than it needs (the ``[sensor]``
    table, None: the default fits); a route too short for the shortest view range and a
    run's shortest drive is refused, naming its length."""
    need = 2.0 * SensorParams().spacing + 1.0  # [m] the camera's road beyond its range
    drive = MIN_STEPS * DT * speed + 1.0  # [m] a run's shortest drive
    room = length - need
    if "stop" not in route_table:  # the run stops a view range short of the end
        room = min(room, length - start - drive)
    if room >= VIEW_RANGE:
        return None
    view = math.floor(room)
    if view < MIN_VIEW_RANGE:
        raise MapError(
            f"{src}: the route is {length:.0f} m long from its start at {start:.0f} m: too "
            f"short for the camera's shortest view range ({MIN_VIEW_RANGE:g} m) and a run's "
            f"{MIN_STEPS} steps at {speed:g} m/s"
        )
    notes.append(
        f"the route is {length:.0f} m long, too short for the camera's {VIEW_RANGE:g} m view "
        f"range: the scenario's sensor.view_range is {view:g} m"
    )
    return {"view_range": float(view)}


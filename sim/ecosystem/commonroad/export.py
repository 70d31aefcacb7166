"""CommonRoad out (``ldmsim export commonroad``): the route a scenario drives as lanelets,
its planning problem and, from a run, the driven body as the ego's obstacle, checked
against commonroad-io's schema before it is moved into place."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.kernels import wrap
from sim.config.errors import UserError
from sim.config.map_meta import projection_of
from sim.ecosystem.commonroad.lanelets import crossing
from sim.world.geo import LOCAL_PROJECTION

FloatArray = NDArray[np.float64]


#: vertices of the exported bounds every this many metres (the road's own stations are 1 m;
#: a 2 m chord sits 5 mm inside an R 100 m arc)
EXPORT_SPACING = 2.0
EXPORT_BEHIND = 10.0  # [m] of the route exported behind the start (the body's overhang)
#: the file's ``source`` begins so: ``--force`` replaces only a file that says it
EXPORT_MARK = "ldmsim export commonroad"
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
        left, right = simple(np.column_stack((lx[sl], ly[sl])), np.column_stack((rx[sl], ry[sl])))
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
        outer, _ = simple(np.column_stack((ox, oy)), left)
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


def simple(left: FloatArray, right: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Bounds whose outline is a simple polygon: as they are, or with their loops cut out
    (:func:`without_loops`); one that still crosses itself is a bug of ours."""
    if not crossing(left, right):
        return left, right
    left, right = without_loops(left), without_loops(right)
    where = crossing(left, right)
    if where:
        raise RuntimeError(f"an exported lanelet's outline crosses itself ({where})")
    return left, right


def without_loops(bound: FloatArray) -> FloatArray:
    """A bound (``(n, 2)``, in driving order) with its loops cut out: where the lane turns
    tighter than the bound's offset (a junction's inner bound) the offset runs back past
    the turn's centre and crosses itself; the vertices between a segment and the later one
    it crosses are moved onto their crossing point (the count stays: a lanelet's bounds
    pair up vertex by vertex). A bound that does not cross itself comes back as it is."""
    b = np.array(bound, dtype=float)
    n = len(b)
    i = 0
    while i < n - 3:
        p, r = b[i], b[i + 1] - b[i]
        q, t = b[i + 2 : n - 1], b[i + 3 : n] - b[i + 2 : n - 1]  # the segments after the next
        den = r[0] * t[:, 1] - r[1] * t[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = ((q[:, 0] - p[0]) * t[:, 1] - (q[:, 1] - p[1]) * t[:, 0]) / den
            w = ((q[:, 0] - p[0]) * r[1] - (q[:, 1] - p[1]) * r[0]) / den
        hit = np.flatnonzero((den != 0.0) & (u > 0.0) & (u < 1.0) & (w > 0.0) & (w < 1.0))
        if hit.size:
            j = i + 2 + int(hit[-1])  # the last segment it crosses: the whole loop goes
            b[i + 1 : j + 1] = p + u[hit[-1]] * r
            i = j  # the rest of segment j (from the crossing on) is checked next
            continue
        i += 1
    return b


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


def export_commonroad(
    source: str | Path, output: str | Path, force: bool = False, neighbours: bool = True,
    sets: Sequence[str] = (),
) -> Exported:  # fmt: skip
    """``ldmsim export commonroad``: a scenario file or a run folder as a CommonRoad
    scenario file (XML, validated against CommonRoad's schema before it is moved into
    place)."""
    import contextlib
    import io

    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile

    from sim.ecosystem.output import check_target, refuse_inputs, schema_errors, staged_file
    from sim.ecosystem.source import read_source

    out = Path(output)
    if out.is_dir():
        raise UserError(f"{out}: is a folder; -o names the CommonRoad .xml file to write")
    check_target(out, force, Path(source), mark=EXPORT_MARK)
    src = read_source(source, sets)
    refuse_inputs(out, src.inputs())
    scenario, problems, done = commonroad_scenario(src, neighbours)
    with staged_file(out, force, Path(source), EXPORT_MARK) as file:
        writer = CommonRoadFileWriter(
            scenario, problems, author="ldmsim", affiliation="",
            source=f"{EXPORT_MARK} {Path(source).name}"
            + (f" (the run ended: {done.ended})" if done.ended else ""),
            tags=sorted(scenario.tags, key=lambda t: t.value),  # a set: one order every time
            location=scenario.location,
        )  # fmt: skip
        with contextlib.redirect_stdout(io.StringIO()):
            writer.write_to_file(str(file), OverwriteExistingFile.ALWAYS)
        errors = schema_errors(file, commonroad_xsd())
        if errors:  # ours to fix, not the user's
            raise RuntimeError(f"the CommonRoad file ldmsim wrote is not valid: {errors[0]}")
    return dataclasses.replace(done, path=out)

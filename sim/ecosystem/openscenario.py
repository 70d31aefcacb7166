"""OpenSCENARIO out, through scenariogeneration: ``ldmsim export openscenario SRC -o DIR``.

``DIR/<name>.xosc`` (OpenSCENARIO ``OSC_MINOR``: 1.2, which esmini and CARLA read) holds
the ego (its body and axles from ``[vehicle]``; the rear axle is OpenSCENARIO's reference
point, as it is ldmsim's), placed at the route's start at its set-point, with the route
as world-position waypoints every ``WAYPOINT_SPACING`` metres to the stop, and a stop
trigger at the run's longest time. From a run folder the ego follows the driven
trajectory instead (a polyline of timed poses at ``TRAJECTORY_RATE``, replayable in
esmini). ``DIR/<map>.xodr`` beside it is the map's own OpenDRIVE where the net was built
from one (``ldmsim map build``), else netconvert's ``--opendrive-output`` of the net.

The file is checked before it is moved into place: against the ASAM schema that
scenariogeneration ships (lxml), and parsed back by scenariogeneration to the same
scenario. Its creation date is fixed (``CREATION_DATE``) so that the same scenario gives
the same file.

Lost on the way: the planner, the controller and the camera (OpenSCENARIO leaves the
driving to the simulator's own driver or to the trajectory), speed profiles (the start's
set-point only), SUMO traffic (noted in the header's properties, not exported: SUMO
drives it), the evaluation curves.
"""

from __future__ import annotations

import datetime
import math
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

OSC_MINOR = 2  # OpenSCENARIO 1.2
WAYPOINT_SPACING = 1000.0  # [m] along the route (a simulator routes between them)
TRAJECTORY_RATE = 5.0  # [Hz] of the replayed trajectory: within 1 cm of 20 Hz on R 100 m
CREATION_DATE = datetime.datetime(2000, 1, 1)
SCHEMA = {0: "1_0", 1: "1_1", 2: "1_2", 3: "1_3_1"}


@dataclass(frozen=True)
class ExportedScenario:
    """What :func:`export_openscenario` wrote."""

    xosc: Path
    xodr: Path
    xodr_source: str  # "the map's own" or "netconvert"
    waypoints: int
    trajectory_vertices: int  # 0: no run
    traffic_note: str  # "" or what became of the traffic
    ended: str = ""  # how the run ended (metrics.json end_reason; "": a scenario)


def _vehicle(src: Any) -> Any:
    from scenariogeneration import xosc

    v = src.vehicle
    length, width = float(v.length), float(v.width)
    box = xosc.BoundingBox(width, length, 1.5, 0.5 * length - float(v.rear_overhang), 0.0, 0.75)
    front = xosc.Axle(float(v.max_steer), 0.65, 0.9 * width, float(v.wheelbase), 0.325)
    rear = xosc.Axle(0.0, 0.65, 0.9 * width, 0.0, 0.325)
    return xosc.Vehicle(
        "ldmsim_ego", xosc.VehicleCategory.car, box, front, rear, 70.0, 10.0, 10.0,
        mass=float(v.mass),
    )  # fmt: skip


def _time_trigger(name: str, t: float, kind: str) -> Any:
    from scenariogeneration import xosc

    return xosc.ValueTrigger(
        name, 0, xosc.ConditionEdge.rising,
        xosc.SimulationTimeCondition(t, xosc.Rule.greaterOrEqual), kind,
    )  # fmt: skip


def _waypoints(src: Any) -> list[tuple[float, float, float]]:
    road = src.road
    n = max(1, math.ceil((src.stop - src.start) / WAYPOINT_SPACING))
    s = np.linspace(src.start, src.stop, n + 1)
    x, y = road.to_xy(s, np.zeros_like(s))
    h = road.heading_at(s)
    return [(float(a), float(b), float(c)) for a, b, c in zip(x, y, h, strict=True)]


def _trajectory(src: Any) -> tuple[list[float], list[tuple[float, float, float]]]:
    d = src.driven
    every = max(1, round(1.0 / (TRAJECTORY_RATE * src.dt)))
    idx = np.arange(0, len(d.t), every)
    if idx[-1] != len(d.t) - 1:
        idx = np.append(idx, len(d.t) - 1)
    t = [float(d.t[i] - d.t[0]) for i in idx]
    poses = [(float(d.x[i]), float(d.y[i]), float(d.yaw[i])) for i in idx]
    return t, poses


def build_scenario(src: Any, xodr_name: str) -> tuple[Any, int, int, str]:
    """The scenariogeneration ``Scenario``, its waypoint and vertex counts and the note on
    traffic."""
    from scenariogeneration import xosc

    xosc.VersionBase().setVersion(minor=OSC_MINOR)  # a global of scenariogeneration's
    ego = "ego"
    entities = xosc.Entities()
    entities.add_scenario_object(ego, _vehicle(src))
    way = _waypoints(src)
    init = xosc.Init()
    if src.driven is not None:
        d = src.driven
        x0, y0, h0, v0 = float(d.x[0]), float(d.y[0]), float(d.yaw[0]), float(d.v[0])
    else:
        x0, y0, h0 = way[0]
        v0 = float(src.speed)
    init.add_init_action(ego, xosc.TeleportAction(xosc.WorldPosition(x0, y0, 0.0, h0)))
    step = xosc.TransitionDynamics(xosc.DynamicsShapes.step, xosc.DynamicsDimension.time, 0)
    init.add_init_action(ego, xosc.AbsoluteSpeedAction(v0, step))
    route = xosc.Route(f"{src.name}_route", closed=False)
    for x, y, h in way:
        route.add_waypoint(xosc.WorldPosition(x, y, 0.0, h), xosc.RouteStrategy.shortest)
    event = xosc.Event("drive", xosc.Priority.override)
    event.add_trigger(_time_trigger("at_start", 0.0, "start"))
    vertices = 0
    if src.driven is not None:
        times, poses = _trajectory(src)
        vertices = len(times)
        line = xosc.Polyline(times, [xosc.WorldPosition(x, y, 0.0, h) for x, y, h in poses])
        trajectory = xosc.Trajectory(f"{src.name}_driven", closed=False)
        trajectory.add_shape(line)
        event.add_action(
            "follow_driven",
            xosc.FollowTrajectoryAction(
                trajectory, xosc.FollowingMode.position, xosc.ReferenceContext.absolute, 1, 0
            ),
        )
        end = times[-1] + src.dt
    else:
        event.add_action("assign_route", xosc.AssignRouteAction(route))
        end = src.steps * src.dt
    maneuver = xosc.Maneuver("ego_maneuver")
    maneuver.add_event(event)
    group = xosc.ManeuverGroup("ego_group")
    group.add_actor(ego)
    group.add_maneuver(maneuver)
    act = xosc.Act("ego_act", _time_trigger("act_start", 0.0, "start"))
    act.add_maneuver_group(group)
    story = xosc.Story("ego_story")
    story.add_act(act)
    board = xosc.StoryBoard(init, _time_trigger("end", round(end, 6), "stop"))
    board.add_story(story)
    props = xosc.Properties()
    props.add_property("ldmsim_source", src.path.name)
    props.add_property("ldmsim_planner", src.planner)
    note = ""
    if src.scenario.traffic.enabled:
        note = "SUMO drives the traffic in ldmsim; it is not exported (the ego only)"
        props.add_property("ldmsim_traffic", note)
    if src.driven is not None:
        props.add_property("ldmsim_run_ended", src.driven.ended)
    scenario = xosc.Scenario(
        src.name, "ldmsim", xosc.ParameterDeclarations(), entities, board,
        xosc.RoadNetwork(roadfile=xodr_name), xosc.Catalog(), osc_minor_version=OSC_MINOR,
        creation_date=CREATION_DATE, header_properties=props,
    )  # fmt: skip
    return scenario, len(way), vertices, note


def schema_path() -> Path:
    """The ASAM OpenSCENARIO schema of ``OSC_MINOR`` that scenariogeneration ships."""
    import scenariogeneration

    root = Path(scenariogeneration.__file__).parent.parent / "schemas"
    path = root / f"OpenSCENARIO_{SCHEMA[OSC_MINOR]}.xsd"
    if not path.is_file():
        raise FileNotFoundError(f"scenariogeneration ships no {path.name} (looked in {root})")
    return path


def check_written(path: Path, scenario: Any) -> None:
    """The written file against the schema, and parsed back to the same scenario."""
    import xml.etree.ElementTree as ET

    from scenariogeneration import xosc

    from sim.ecosystem.output import schema_errors

    errors = schema_errors(path, schema_path())
    if errors:  # ours to fix, not the user's
        raise RuntimeError(f"the OpenSCENARIO file ldmsim wrote is not valid: {errors[0]}")
    root = ET.parse(path).getroot()
    back = xosc.Scenario.parse(root)
    back.header.creation_date = CREATION_DATE
    # scenariogeneration 0.16 drops the header's properties when it parses: compared here
    written = {p.get("name"): p.get("value") for p in root.iter("Property")}
    ours = dict(scenario.header.properties.properties)
    if written != ours:
        raise RuntimeError(f"{path}: its header properties {written} are not {ours}")
    back.header.properties = scenario.header.properties
    xosc.VersionBase().setVersion(minor=OSC_MINOR)
    if back != scenario:
        raise RuntimeError(f"{path}: scenariogeneration parses it back to another scenario")


def _xodr(src: Any, stage: Path) -> tuple[Path, str]:
    from sim.config.map_meta import net_stem
    from sim.ecosystem.source import net_origin
    from sim.mapbuild.netconvert import netconvert_binary, netconvert_error, run_netconvert

    stem = net_stem(src.net)
    own = src.net.with_name(f"{stem}.xodr")
    target = stage / f"{stem}.xodr"
    origin = net_origin(src.net)
    # the map's own only where the net was made from that very file without a shift (ldmsim
    # map build): netconvert moves an imported road to the origin (netOffset)
    if own.is_file() and origin.opendrive == own.name and origin.offset == (0.0, 0.0):
        shutil.copyfile(own, target)
        return target, "the map's own"
    cmd = [
        netconvert_binary(), "--sumo-net-file", str(src.net), "--opendrive-output", str(target),
        "--precision", "6",
    ]  # fmt: skip
    proc = run_netconvert(cmd, src.net)
    if proc.returncode != 0 or not target.is_file():
        from sim.config.errors import MapError

        raise MapError(
            f"netconvert could not write OpenDRIVE of {src.net}: {netconvert_error(proc)}"
        )
    return target, "netconvert"


def export_openscenario(
    source: str | Path, output: str | Path, force: bool = False, sets: Sequence[str] = ()
) -> ExportedScenario:
    """``ldmsim export openscenario``: the folder ``output`` with the ``.xosc`` and the
    ``.xodr`` of a scenario file or a run folder (the module docstring)."""
    from sim.ecosystem.output import MARKER, check_target, refuse_inputs, staged_folder
    from sim.ecosystem.source import read_source

    out = Path(output)
    check_target(out, force, Path(source), _ours)
    src = read_source(source, sets)
    refuse_inputs(out, src.inputs())
    name = _file_name(src.name)
    with staged_folder(out, force, Path(source), _ours) as stage:
        (stage / MARKER).write_text(
            "written by `ldmsim export openscenario`: --force may replace this folder\n",
            encoding="utf-8",
        )
        xodr, origin = _xodr(src, stage)
        scenario, waypoints, vertices, note = build_scenario(src, xodr.name)
        file = stage / f"{name}.xosc"
        scenario.write_xml(str(file), prettyprint=vertices < 2000)
        check_written(file, scenario)
    ended = src.driven.ended if src.driven is not None else ""
    return ExportedScenario(
        out / file.name, out / xodr.name, origin, waypoints, vertices, note, ended
    )


def _ours(p: Path) -> bool:
    """A file an earlier ``export openscenario`` wrote (``--force`` replaces only those)."""
    return p.is_file() and p.suffix in (".xosc", ".xodr")


def _file_name(name: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "scenario"

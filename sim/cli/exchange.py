"""``ldmsim export``: scenarios and runs out to CommonRoad and OpenSCENARIO
(:mod:`sim.ecosystem.commonroad`, :mod:`sim.ecosystem.openscenario`). CommonRoad in is
``ldmsim map import scenario.xml`` (:mod:`sim.cli.maps`)."""

from __future__ import annotations

import argparse
import sys

from sim.cli.common import Group, add, set_option


def register(sub: Group) -> None:
    """``export commonroad``, ``export openscenario``."""
    export = add(sub, "export", "a scenario or a run to CommonRoad or OpenSCENARIO")
    group = export.add_subparsers(dest="export_format", required=True, metavar="FORMAT")
    p = add(group, "commonroad", "a scenario or run -> a CommonRoad scenario (.xml)")
    p.add_argument("source", help="a scenario .toml, or a run folder of `ldmsim run`")
    p.add_argument("-o", "--output", required=True, help="the CommonRoad .xml to write")
    p.add_argument(
        "--lanes",
        choices=("neighbours", "ego"),
        default="neighbours",
        help="the ego lane with its left neighbour lanelets, or the ego lane alone",
    )
    p.add_argument("--force", action="store_true", help="replace an existing file")
    set_option(p, "the scenario file")
    p.set_defaults(func=_commonroad)
    p = add(group, "openscenario", "a scenario or run -> OpenSCENARIO .xosc + OpenDRIVE .xodr")
    p.add_argument("source", help="a scenario .toml, or a run folder of `ldmsim run`")
    p.add_argument("-o", "--output", required=True, help="the folder to write")
    p.add_argument(
        "--force", action="store_true", help="replace an earlier export (.xosc and .xodr only)"
    )
    set_option(p, "the scenario file")
    p.set_defaults(func=_openscenario)


def _commonroad(args: argparse.Namespace) -> int:
    from sim.ecosystem.commonroad import export_commonroad

    done = export_commonroad(
        args.source, args.output, args.force, args.lanes == "neighbours", args.sets
    )
    what = f"{done.lanelets} lanelets (left neighbours: {done.neighbours})"
    if done.trajectory_steps:
        what += f", the driven run as the ego's obstacle ({done.trajectory_steps} steps)"
    print(f"wrote {done.path}: {what}")
    _ended(done.ended)
    return 0


def _openscenario(args: argparse.Namespace) -> int:
    from sim.ecosystem.openscenario import export_openscenario

    done = export_openscenario(args.source, args.output, args.force, args.sets)
    what = f"{done.waypoints} route waypoints"
    if done.trajectory_vertices:
        what += f", the driven trajectory ({done.trajectory_vertices} vertices)"
    print(f"wrote {done.xosc} ({what}) and {done.xodr} ({done.xodr_source})")
    _ended(done.ended)
    if done.traffic_note:
        print(f"note: {done.traffic_note}", file=sys.stderr)
    return 0


def _ended(reason: str) -> None:
    """Say that an exported run did not complete (the files carry it too)."""
    if reason and reason != "completed":
        print(f"note: the exported run ended early: {reason}", file=sys.stderr)

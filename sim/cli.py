"""The ``ldmsim`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from sim.alignment import AlignmentError
from sim.design import DesignError
from sim.mapbuild import MapError
from sim.road import RoadError

USER_ERRORS = (AlignmentError, DesignError, MapError, RoadError)


def _map_design(args: argparse.Namespace) -> int:
    from sim.mapbuild import design

    a = design(args.folder)
    print(f"{Path(args.folder) / 'alignment.toml'}: {len(a.elements)} elements, {a.length:.1f} m")
    return 0


def _map_build(args: argparse.Namespace) -> int:
    from sim.mapbuild import build

    net = build(args.folder)
    print(f"wrote {net}")
    return 0


def _map_show(args: argparse.Namespace) -> int:
    from sim.plots import map_figure
    from sim.road import Road

    road = Road.from_net(args.net, args.direction)
    out = map_figure(road, args.output)
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ldmsim``."""
    parser = argparse.ArgumentParser(
        prog="ldmsim",
        description="Closed-loop testbed for human-like path planning (Linear Driver Model).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    map_p = sub.add_parser("map", help="design, build and draw maps")
    map_sub = map_p.add_subparsers(dest="map_command", required=True)

    p = map_sub.add_parser("design", help="write DIR/alignment.toml from DIR/map.toml [design]")
    p.add_argument("folder", help="map folder, e.g. maps/m62/")
    p.set_defaults(func=_map_design)

    p = map_sub.add_parser("build", help="alignment -> OpenDRIVE -> netconvert -> SUMO net")
    p.add_argument("folder", help="map folder, e.g. maps/m62/")
    p.set_defaults(func=_map_build)

    p = map_sub.add_parser("show", help="draw the route, its evaluation curves and curvature")
    p.add_argument("net", help="a .net.xml, e.g. maps/m62/m62.net.xml")
    p.add_argument("-o", "--output", default="map.png", help="PNG to write (default map.png)")
    p.add_argument("--direction", default="forward", choices=["forward", "backward"])
    p.set_defaults(func=_map_show)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ldmsim`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except USER_ERRORS as exc:
        print(f"ldmsim: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

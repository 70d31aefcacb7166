"""``ldmsim map``: design, build, import, generate, rebuild from a drive, and draw maps."""

from __future__ import annotations

import argparse
from pathlib import Path

from sim.cli.common import Group, Progress, add, direction_option
from sim.mapbuild.recipe import Recipe


def register(sub: Group) -> None:
    """The ``map`` group and its subcommands."""
    map_p = add(sub, "map", "design, build, import, generate and draw maps")
    group = map_p.add_subparsers(dest="map_command", required=True, metavar="MAP_COMMAND")

    p = add(group, "design", "write DIR/alignment.toml from DIR/map.toml [design]")
    p.add_argument("folder", help="map folder, e.g. maps/m62/")
    p.set_defaults(func=_design)

    p = add(group, "build", "alignment -> OpenDRIVE -> netconvert -> SUMO net")
    p.add_argument("folder", help="map folder, e.g. maps/m62/")
    p.set_defaults(func=_build)

    p = add(group, "import", "an OpenDRIVE (.xodr) or OSM (.osm) file -> SUMO net")
    p.add_argument("file", help="a .xodr or .osm file")
    p.add_argument("-o", "--output", required=True, help="folder for the net")
    p.set_defaults(func=_import)

    r = Recipe()  # the defaults of a generated road
    p = add(group, "generate", "a random rural road (or the roads of a suite file)")
    p.add_argument("--seed", type=int, default=r.seed, help="the road's seed")
    p.add_argument("--length", type=float, default=r.length, help="about this long [m]")
    p.add_argument(
        "--radius-min", type=float, default=r.radius_min, help="smallest curve radius [m]"
    )
    p.add_argument(
        "--radius-max", type=float, default=r.radius_max, help="largest curve radius [m]"
    )
    p.add_argument(
        "--lane-width-min", type=float, default=r.lane_width_min, help="narrowest lane [m]"
    )
    p.add_argument("--lane-width-max", type=float, default=r.lane_width_max, help="widest lane [m]")
    p.add_argument("--lanes", type=int, default=r.lanes_per_direction, help="lanes per direction")
    p.add_argument(
        "--reverse-probability",
        type=float,
        default=r.reverse_probability,
        help="share of curves followed at once by one of the other hand [-]",
    )
    p.add_argument("--suite", default=None, help="a suite.toml: build each of its [[road]]s")
    p.add_argument("-o", "--output", required=True, help="map folder (with --suite: its parent)")
    p.set_defaults(func=_generate)

    p = add(group, "from-drive", "rebuild the road of a recorded drive: net + scenario")
    p.add_argument("drive", help="an ldmsim-drive/1 file (ldmsim drives import)")
    p.add_argument("-o", "--output", required=True, help="map folder to write")
    p.set_defaults(func=_from_drive)

    p = add(group, "show", "draw the route, its evaluation curves and curvature")
    p.add_argument("net", help="a .net.xml, e.g. maps/m62/m62.net.xml")
    p.add_argument("-o", "--output", default="map.png", help="PNG to write")
    direction_option(p, "forward")
    p.set_defaults(func=_show)


def _design(args: argparse.Namespace) -> int:
    from sim.mapbuild.build import design

    a = design(args.folder)
    print(f"{Path(args.folder) / 'alignment.toml'}: {len(a.elements)} elements, {a.length:.1f} m")
    return 0


def _build(args: argparse.Namespace) -> int:
    from sim.mapbuild.build import build

    net = build(args.folder)
    print(f"wrote {net}")
    return 0


def _import(args: argparse.Namespace) -> int:
    from sim.mapbuild.build import import_net
    from sim.world.road import Road

    net = import_net(args.file, args.output)
    forward = Road.from_net(net, cache=False)
    print(
        f"wrote {net}: route {len(forward.edges)} edge(s), {forward.length:.0f} m, lane "
        f"{forward.lane_width:.2f} m, left of it: {forward.left_kind}"
    )
    return 0


def _from_drive(args: argparse.Namespace) -> int:
    from sim.mapbuild.from_drive import rebuild
    from sim.world.road import Road

    net = rebuild(args.drive, args.output)
    road = Road.from_net(net, cache=False)
    print(
        f"wrote {net}: {road.length:.0f} m, lane {road.lane_width:.2f} m, and "
        f"{Path(args.output) / 'midlane_pure_pursuit.toml'}"
    )
    return 0


def _generate(args: argparse.Namespace) -> int:
    from sim.mapbuild.build import generate
    from sim.mapbuild.generate import read_suite

    if args.suite:
        roads = read_suite(args.suite)
        progress = Progress(args.quiet, "map generate")
        for i, (name, recipe) in enumerate(roads, start=1):
            generate(Path(args.output) / name, recipe, name)
            progress(i, len(roads), name)
        print(f"wrote {len(roads)} roads in {args.output}")
        return 0
    recipe = Recipe(
        seed=args.seed,
        length=args.length,
        radius_min=args.radius_min,
        radius_max=args.radius_max,
        lane_width_min=args.lane_width_min,
        lane_width_max=args.lane_width_max,
        lanes_per_direction=args.lanes,
        reverse_probability=args.reverse_probability,
    )
    print(f"wrote {generate(args.output, recipe)}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from sim.report.plots import map_figure
    from sim.world.road import Road

    road = Road.from_net(args.net, args.direction)
    out = map_figure(road, args.output)
    print(f"wrote {out}")
    return 0

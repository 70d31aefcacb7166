"""``ldmsim map``: design, build, import, generate, rebuild from a drive, and draw maps."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sim.cli.common import Group, Progress, add, direction_option, output_file
from sim.config.errors import MapError
from sim.mapbuild.recipe import Recipe

#: ``map generate``'s options: option, the Recipe field it sets, its type and help
GENERATE: tuple[tuple[str, str, type, str], ...] = (
    ("--seed", "seed", int, "the road's seed"),
    ("--length", "length", float, "about this long [m]"),
    ("--radius-min", "radius_min", float, "smallest curve radius [m]"),
    ("--radius-max", "radius_max", float, "largest curve radius [m]"),
    ("--lane-width-min", "lane_width_min", float, "narrowest lane [m]"),
    ("--lane-width-max", "lane_width_max", float, "widest lane [m]"),
    ("--lanes", "lanes_per_direction", int, "lanes per direction"),
    (
        "--reverse-probability",
        "reverse_probability",
        float,
        "share of curves followed at once by one of the other hand [-]",
    ),
    (
        "--lane-pattern",
        "lane_pattern",
        str,
        "lanes that begin and end: none, 2+1 (alternating overtaking lanes), climbing "
        "(an extra lane on the middle third), drop (an extra lane for the first half)",
    ),
)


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

    p = add(
        group, "import", "an OpenDRIVE (.xodr), OSM (.osm) or CommonRoad (.xml) file -> SUMO net"
    )
    p.add_argument("file", help="a .xodr, .osm or CommonRoad scenario .xml file")
    p.add_argument("-o", "--output", required=True, help="folder for the net")
    p.add_argument(
        "--lanelets",
        type=lanelet_ids,
        default=None,
        metavar="ID,ID,...",
        help="CommonRoad: the route's lanelets in driving order (default: the planning "
        "problem's, from its initial lanelet to its goal)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace the net of an earlier import (CommonRoad: and its map.json and "
        "scenario.toml)",
    )
    p.set_defaults(func=_import)

    r = Recipe()  # the defaults of a generated road
    p = add(group, "generate", "a random rural road (or the roads of a suite file)")
    for option, field, kind, text in GENERATE:
        metavar = option.lstrip("-").replace("-", "_").upper()
        p.add_argument(
            option, type=kind, default=getattr(r, field), dest=field, metavar=metavar, help=text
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


def _wrote(net: Path, also: str = "") -> int:
    """Say what a new net holds: its route, length and lane; or, where the net is more than
    one road (a junction net, several ways), that it was written and how to drive it."""
    from sim.config.errors import RoadError
    from sim.world.road import Road

    try:
        road = Road.from_net(net, cache=False)
    except RoadError as exc:
        print(f"wrote {net}{also}")
        print(f"note: {str(exc).removeprefix(f'{net}: ')}", file=sys.stderr)
        return 0
    print(
        f"wrote {net}: route {len(road.edges)} edge(s), {road.length:.0f} m, lane "
        f"{road.lane_width:.2f} m, left of it: {road.left_kind}{also}"
    )
    return 0


def lanelet_ids(text: str) -> list[int]:
    """``--lanelets 12,13,14``: CommonRoad lanelet ids (an argparse type)."""
    parts = [p.strip() for p in text.split(",")]
    shown = repr(text) if len(text) <= 60 else f"{text[:60]!r}..."
    try:
        ids = [int(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{shown}: allowed lanelet ids (integers) separated by commas"
        ) from None
    if not ids or len(ids) > 100_000:
        raise argparse.ArgumentTypeError(f"{shown}: allowed 1 to 100000 lanelet ids")
    return ids


def _import(args: argparse.Namespace) -> int:
    from sim.mapbuild.netconvert import import_net

    src = Path(args.file)
    if src.suffix.lower() == ".xml" and not src.name.lower().endswith(".net.xml"):
        from sim.ecosystem.commonroad import import_commonroad

        done = import_commonroad(src, args.output, args.lanelets, args.force)
        for note in done.notes:
            print(f"note: {note}", file=sys.stderr)
        kind = "with the oncoming lanes" if done.opposite else "one way"
        print(
            f"route: {len(done.route)} lanelets, {done.route[0]} .. {done.route[-1]} ({kind})\n"
            f"wrote {done.net} and {done.scenario}"
        )
        return 0
    if args.lanelets is not None:
        raise MapError(f"{src}: --lanelets is for CommonRoad files (.xml), not {src.suffix}")
    notes: list[str] = []
    net = import_net(args.file, args.output, notes, args.force)
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    return _wrote(net)


def _from_drive(args: argparse.Namespace) -> int:
    import json

    from sim.config.drive_file import load_checked

    load_checked(args.drive)  # a broken drive is said before the map builder loads (1 s)
    from sim.mapbuild.from_drive import TRACK_WARN, rebuild

    net = rebuild(args.drive, args.output)
    code = _wrote(net, f"; and {Path(args.output) / 'midlane_pure_pursuit.toml'}")
    fit = json.loads((Path(args.output) / "from_drive.json").read_text())
    print(
        f"the rebuilt lane is {fit['median_m']:.2f} m from the GPS track (median), "
        f"{fit['p95_m']:.2f} m (95 %), {fit['max_m']:.1f} m at most"
    )
    if fit["p95_m"] > TRACK_WARN:
        print(
            f"warning: more than {TRACK_WARN:g} m from the GPS track: check the drive's GPS "
            "and its speed and yaw rate units before trusting this road",
            file=sys.stderr,
        )
    return code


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
    recipe = Recipe(**{field: getattr(args, field) for _, field, _, _ in GENERATE})
    print(f"wrote {generate(args.output, recipe)}")
    return 0


#: how the image files a figure is written as begin (PNG, PDF, PostScript, SVG, JPEG, GIF,
#: TIFF, WebP and AVIF's boxes)
IMAGE_STARTS = (b"\x89PNG", b"%PDF", b"%!PS", b"<?xml", b"<svg", b"\xff\xd8", b"GIF8",
                b"II*", b"MM\x00*", b"RIFF", b"\x00\x00\x00")  # fmt: skip


def _figure(path: Path) -> bool:
    """Whether ``path`` is an image file (an earlier figure), not someone's other file."""
    try:
        with path.open("rb") as f:
            head = f.read(8)
    except OSError:
        return False
    return head.startswith(IMAGE_STARTS) or path.suffix.lower() in (".raw", ".rgba", ".svgz")


def _show(args: argparse.Namespace) -> int:
    from matplotlib.backend_bases import FigureCanvasBase

    from sim.report.plots import map_figure
    from sim.world.road import Road

    kinds = sorted(f".{k}" for k in FigureCanvasBase.get_supported_filetypes())
    output_file(args.output, "figure", reads=[args.net], suffixes=kinds, earlier=_figure)
    road = Road.from_net(args.net, args.direction)
    out = map_figure(road, args.output)
    print(f"wrote {out}")
    return 0

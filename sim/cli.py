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
from sim.scenario import ScenarioError

USER_ERRORS = (AlignmentError, DesignError, MapError, RoadError, ScenarioError)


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


def _run(args: argparse.Namespace) -> int:
    from sim import scenario as scenario_io
    from sim.runner import run_scenario, summary_table, write_outputs

    sc = scenario_io.load(args.scenario)
    result, metrics, _ = run_scenario(sc)
    out = Path(args.output)
    write_outputs(out, sc, result, metrics)
    print(f"{sc.name}: {result.t[-1]:.1f} s simulated, {result.s[-1] - result.s[0]:.0f} m")
    print(summary_table(metrics))
    print(f"wrote {out / 'metrics.json'}, {out / 'timeseries.parquet'}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from sim.plots import run_figures

    out = Path(args.output) if args.output else None
    for path in run_figures(Path(args.run_dir), args.curve, out):
        print(f"wrote {path}")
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

    p = sub.add_parser("run", help="run one scenario and write its metrics and time series")
    p.add_argument("scenario", help="a scenario .toml")
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.set_defaults(func=_run)

    p = sub.add_parser("plot", help="figures of a run folder (offsets, curvature)")
    p.add_argument("run_dir", help="a folder written by `ldmsim run`")
    p.add_argument("--curve", type=int, default=None, help="also draw this evaluation curve")
    p.add_argument("-o", "--output", default=None, help="folder for the PNGs (default run_dir)")
    p.set_defaults(func=_plot)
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

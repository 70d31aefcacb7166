"""The ``ldmsim`` command line."""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from planner.errors import PlannerError
from sim.config.errors import UserError

USER_ERRORS = (UserError, PlannerError)
DEFAULT_TIMEOUT = 3600.0  # [s] of wall time for one run (a 40 km run takes about one)


class Progress:
    """Progress of long work: a bar on a terminal, a plain line every few seconds (and at
    the end) otherwise, nothing with ``--quiet``. Called as ``progress(done, total, what)``."""

    def __init__(self, quiet: bool, label: str, every: float = 5.0) -> None:
        self.quiet, self.label, self.every = quiet, label, every
        self.tty = sys.stderr.isatty()
        self._bar: Any = None
        self._last = 0.0

    def __call__(self, done: int, total: int, what: str) -> None:
        if self.quiet:
            return
        if self.tty:
            if self._bar is None:
                from tqdm import tqdm

                self._bar = tqdm(total=total, desc=self.label, unit="", leave=True)
            self._bar.set_postfix_str(what, refresh=False)
            self._bar.update(done - self._bar.n)
            if done >= total:
                self._bar.close()
            return
        now = time.monotonic()
        if done >= total or now - self._last >= self.every:
            self._last = now
            print(f"{self.label}: {done}/{total} ({what})", file=sys.stderr, flush=True)


class _Version(argparse.Action):
    """``--version``: the installed package's version (looked up only when asked)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, help="print the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        from importlib.metadata import PackageNotFoundError, version

        try:
            v = version("ldmsim")
        except PackageNotFoundError:
            v = "unknown (not installed)"
        print(f"ldmsim {v}")
        parser.exit()


def _map_design(args: argparse.Namespace) -> int:
    from sim.mapbuild.build import design

    a = design(args.folder)
    print(f"{Path(args.folder) / 'alignment.toml'}: {len(a.elements)} elements, {a.length:.1f} m")
    return 0


def _map_build(args: argparse.Namespace) -> int:
    from sim.mapbuild.build import build

    net = build(args.folder)
    print(f"wrote {net}")
    return 0


def _map_import(args: argparse.Namespace) -> int:
    from sim.mapbuild.build import import_net
    from sim.world.road import Road

    net = import_net(args.file, args.output)
    forward = Road.from_net(net, cache=False)
    print(
        f"wrote {net}: route {len(forward.edges)} edge(s), {forward.length:.0f} m, lane "
        f"{forward.lane_width:.2f} m, left of it: {forward.left_kind}"
    )
    return 0


def _map_from_drive(args: argparse.Namespace) -> int:
    from sim.mapbuild.from_drive import rebuild
    from sim.world.road import Road

    net = rebuild(args.drive, args.output)
    road = Road.from_net(net, cache=False)
    print(
        f"wrote {net}: {road.length:.0f} m, lane {road.lane_width:.2f} m, and "
        f"{Path(args.output) / 'midlane_pure_pursuit.toml'}"
    )
    return 0


def _drives_import(args: argparse.Namespace) -> int:
    import numpy as np

    from sim.config import drive_file
    from sim.study.drive_import import import_drive, read_mapping

    out = import_drive(args.file, read_mapping(args.mapping), args.output, args.map, args.driver)
    drive = drive_file.load_checked(out)
    valid = drive.columns.get("lane_valid")
    seen = 100.0 * float(np.mean(valid)) if valid is not None else 100.0
    print(f"wrote {out}: {drive.x.size} samples, lane seen in {seen:.1f} %")
    return 0


def _map_generate(args: argparse.Namespace) -> int:
    from sim.mapbuild.build import generate
    from sim.mapbuild.generate import Recipe, read_suite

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


def _map_show(args: argparse.Namespace) -> int:
    from sim.report.plots import map_figure
    from sim.world.road import Road

    road = Road.from_net(args.net, args.direction)
    out = map_figure(road, args.output)
    print(f"wrote {out}")
    return 0


def _compile_notice(args: argparse.Namespace) -> None:
    """Say so when this run will compile the kernels first (an empty numba cache)."""
    from sim.run.fast import kernels_cached

    if not args.quiet and not kernels_cached():
        print(
            "ldmsim: compiling the simulation kernels for this machine (once, about 10 s)",
            file=sys.stderr,
        )


def _run(args: argparse.Namespace) -> int:
    from sim.config import scenario as scenario_io
    from sim.run.runner import run_scenario, summary_table

    sc = scenario_io.load(args.scenario)
    _compile_notice(args)
    out = Path(args.output)
    run = run_scenario(sc, output=out, timeout=args.timeout, force=args.force)
    result = run.result
    print(f"{sc.name}: {result.t[-1]:.1f} s simulated, {result.s[-1] - result.s[0]:.0f} m")
    print(summary_table(run.metrics))
    print(f"wrote {out / 'metrics.json'}, {out / 'timeseries.parquet'}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from sim.report.plots import run_figures

    out = Path(args.output) if args.output else None
    for path in run_figures(Path(args.run_dir), args.curve, out):
        print(f"wrote {path}")
    return 0


def _drive_and_road(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from sim.config import drive_file as drive_io
    from sim.config.errors import DriveError
    from sim.world.road import Road

    drive = drive_io.load(args.drive)
    net = args.map or drive.map
    if net is None:
        raise DriveError(f"{args.drive}: the drive names no map; give --map NET")
    return drive, Road.from_net(net, args.direction or drive.direction or "forward")


def _calibrate(args: argparse.Namespace) -> int:
    from planner.calibration import fit_eldm, fit_ldm
    from planner.errors import CalibrationError
    from sim.config import params_file as params_io
    from sim.study.calibrate import planning_samples

    drive, road = _drive_and_road(args)
    nodes = tuple(args.nodes)
    samples = planning_samples(
        road,
        drive,
        nodes,
        args.period,
        curvature_source=args.curvature_source,
        offsets=args.offsets,
    )
    curves_only = not args.all_samples
    ldm = fit_ldm(samples.U, samples.D, curves_only=curves_only, intercept=args.intercept)
    try:
        eldm = fit_eldm(samples.U, samples.D)
    except CalibrationError as exc:
        print(f"ELDM not fitted: {exc}", file=sys.stderr)
        eldm = None
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    header = (
        f"Driver-model parameters calibrated by `ldmsim calibrate` on {args.drive}\n"
        f"({samples.U.shape[1]} planning cycles every {args.period} samples)."
    )
    out.write_text(params_io.dumps(nodes, ldm, eldm, header))
    print(
        f"LDM P [m per 1/m] ± standard error, {ldm.quality.samples} samples"
        + (" (curves only)" if curves_only else " (all samples)")
        + f", input condition number {ldm.quality.condition:.0f}"
        + f", offsets from the drive's {samples.offsets}"
    )
    q = ldm.quality
    for row, se, r2, sd in zip(ldm.P, q.std_error, q.r2, q.residual_std, strict=True):
        cells = " ".join(f"{v:9.1f} ±{e:7.1f}" for v, e in zip(row, se, strict=True))
        print(f"  {cells}   R2 {r2:.3f}  residual std {sd:.3f} m")
    print(f"wrote {out}")
    return 0


def _optimize_nodes(args: argparse.Namespace) -> int:
    from sim.study.calibrate import optimize_nodes

    drive, road = _drive_and_road(args)
    res = optimize_nodes(
        road,
        drive,
        tuple(args.initial),
        args.window,
        args.step,
        args.cost,
        max_windows=args.max_windows,
    )
    print(
        f"node distances over {res.windows} windows: "
        + ", ".join(f"{d:.1f}" for d in res.node_distances)
        + " m"
    )
    print(
        f"mean cost {res.cost_initial:.4f} m at the initial distances -> {res.cost_optimal:.4f} m"
    )
    return 0


def _drivers_generate(args: argparse.Namespace) -> int:
    from sim.config.data import shipped_map
    from sim.study.drivers import generate

    progress = Progress(args.quiet, "drivers generate")
    files = generate(
        args.map or shipped_map("m62"), args.count, args.seed, args.output, progress, args.family
    )
    print(
        f"wrote {len(files)} drives of {args.count} drivers and "
        f"{Path(args.output) / 'drivers.toml'}"
    )
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    import csv

    from sim.report.study import write_report
    from sim.study.evaluate import evaluate_population, evaluate_recorded

    _compile_notice(args)
    if args.drive is not None:
        evaluation = evaluate_recorded(
            args.drive,
            args.output,
            args.map,
            args.direction,
            timeout=args.timeout,
            curvature_source=args.curvature_source,
            offsets=args.offsets,
        )
    else:
        progress = Progress(args.quiet, "evaluate (driver, model)")
        evaluation = evaluate_population(
            args.drivers,
            args.output,
            args.workers,
            progress,
            timeout=args.timeout,
            curvature_source=args.curvature_source,
        )
    report = write_report(evaluation, args.output)
    out = Path(args.output)
    rows = {}
    for name in ("table1.csv", "table2.csv", "table3.csv"):
        with (out / name).open() as f:
            rows.update(list(csv.DictReader(f))[-1])  # the population mean
    if args.drive is not None:
        r = evaluation.results[0]
        print(f"{r['driver']}: offsets from the {r['offsets']}, scored on {r['scored_on']}")
    label = "population mean" if args.drive is None else "drive"
    print(
        f"{label:>20} {'viol. %':>8} {'min border m':>13} {'avg dist m':>11} "
        f"{'side corr. %':>13} {'max a_y m/s²':>13} {'R79 viol. %':>12}"
    )
    for model in ("ldm", "ldm_smooth", "eldm", "midlane", "paper"):
        if f"{model}_avg_distance_m" not in rows:
            continue
        label = model + (" (real drivers)" if model == "paper" else "")
        comfort = (
            f" {float(rows[f'{model}_max_lateral_accel_mps2']):13.2f}"
            f" {float(rows[f'{model}_comfort_violation_pct']):12.2f}"
            if f"{model}_max_lateral_accel_mps2" in rows
            else ""
        )
        print(
            f"{label:>20} {float(rows[f'{model}_border_violation_pct']):8.3f} "
            f"{float(rows[f'{model}_min_border_distance_m']):13.3f} "
            f"{float(rows[f'{model}_avg_distance_m']):11.4f} "
            f"{float(rows[f'{model}_side_correctness_pct']):13.1f}" + comfort
        )
    print(f"report: {report}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from sim.batch.sweep import expand, run_sweep

    exp = expand(args.sweep)
    _compile_notice(args)
    print(f"{exp.name}: {len(exp.runs)} runs over {exp.axes}")
    for values, reason in exp.invalid:
        print(f"  invalid, skipped: {values}: {reason}")
    counts = run_sweep(
        exp,
        args.output,
        args.workers,
        args.executor,
        args.scheduler,
        args.resume,
        progress=Progress(args.quiet or args.no_progress, exp.name),
    )
    print(
        f"ok {counts['ok']}, failed {counts['failed']}, already done {counts['skipped']}; "
        f"rows in {Path(args.output) / 'runs'}"
    )
    return 0


def _report(args: argparse.Namespace) -> int:
    from sim.report.sweep import sweep_report

    page = sweep_report(Path(args.sweep_dir))
    print(f"wrote {page}")
    return 0


def _check(args: argparse.Namespace) -> int:
    from sim.batch.check import check_paths, write_junit

    _compile_notice(args)
    report = check_paths(args.paths, timeout=args.timeout)
    if args.junit:
        print(f"wrote {write_junit(report, args.junit)}")
    failures = report.failures()
    if failures:
        print(f"{len(failures)} check(s) failed:", file=sys.stderr)
        for f in failures:
            print(f"  {f}", file=sys.stderr)
        return 1
    print(f"all checks passed ({report.count()} bounds in {len(report.scenarios)} scenarios)")
    return 0


def _render(args: argparse.Namespace) -> int:
    from sim.ecosystem.highway import render_run

    out = render_run(
        args.run_dir,
        args.output,
        every=args.every,
        curve=args.curve,
        start=args.start,
        stop=args.stop,
    )
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ldmsim``: every option has a help line with its unit and
    default."""
    fmt = argparse.ArgumentDefaultsHelpFormatter
    parser = argparse.ArgumentParser(
        prog="ldmsim",
        description="Closed-loop testbed for human-like path planning (Linear Driver Model).",
        formatter_class=fmt,
    )
    parser.add_argument("--version", action=_Version)
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(group: Any, name: str, text: str) -> argparse.ArgumentParser:
        return group.add_parser(name, help=text, description=text, formatter_class=fmt)  # type: ignore[no-any-return]

    direction = {"choices": ["forward", "backward"], "help": "driving direction of the map"}
    map_p = add(sub, "map", "design, build, import, generate and draw maps")
    map_sub = map_p.add_subparsers(dest="map_command", required=True, metavar="MAP_COMMAND")

    p = add(map_sub, "design", "write DIR/alignment.toml from DIR/map.toml [design]")
    p.add_argument("folder", help="map folder, e.g. maps/m62/")
    p.set_defaults(func=_map_design)

    p = add(map_sub, "build", "alignment -> OpenDRIVE -> netconvert -> SUMO net")
    p.add_argument("folder", help="map folder, e.g. maps/m62/")
    p.set_defaults(func=_map_build)

    p = add(map_sub, "import", "an OpenDRIVE (.xodr) or OSM (.osm) file -> SUMO net")
    p.add_argument("file", help="a .xodr or .osm file")
    p.add_argument("-o", "--output", required=True, help="folder for the net")
    p.set_defaults(func=_map_import)

    p = add(map_sub, "generate", "a random rural road (or the roads of a suite file)")
    p.add_argument("--seed", type=int, default=0, help="the road's seed")
    p.add_argument("--length", type=float, default=3000.0, help="about this long [m]")
    p.add_argument("--radius-min", type=float, default=150.0, help="smallest curve radius [m]")
    p.add_argument("--radius-max", type=float, default=1000.0, help="largest curve radius [m]")
    p.add_argument("--lane-width-min", type=float, default=3.0, help="narrowest lane [m]")
    p.add_argument("--lane-width-max", type=float, default=3.75, help="widest lane [m]")
    p.add_argument("--lanes", type=int, default=1, help="lanes per direction")
    p.add_argument(
        "--reverse-probability",
        type=float,
        default=0.3,
        help="share of curves followed at once by one of the other hand [-]",
    )
    p.add_argument("--suite", default=None, help="a suite.toml: build each of its [[road]]s")
    p.add_argument("-o", "--output", required=True, help="map folder (with --suite: its parent)")
    p.set_defaults(func=_map_generate)

    p = add(map_sub, "from-drive", "rebuild the road of a recorded drive: net + scenario")
    p.add_argument("drive", help="an ldmsim-drive/1 file (ldmsim drives import)")
    p.add_argument("-o", "--output", required=True, help="map folder to write")
    p.set_defaults(func=_map_from_drive)

    p = add(map_sub, "show", "draw the route, its evaluation curves and curvature")
    p.add_argument("net", help="a .net.xml, e.g. maps/m62/m62.net.xml")
    p.add_argument("-o", "--output", default="map.png", help="PNG to write")
    p.add_argument("--direction", default="forward", **direction)  # type: ignore[arg-type]
    p.set_defaults(func=_map_show)

    p = add(sub, "run", "run one scenario and write its metrics and time series")
    p.add_argument("scenario", help="a scenario .toml")
    p.add_argument("-o", "--output", required=True, help="output folder (a new run folder)")
    p.add_argument("--force", action="store_true", help="replace an existing run folder whole")
    p.add_argument(
        "--timeout", type=float, default=DEFAULT_TIMEOUT, help="abandon the run after [s]"
    )
    p.set_defaults(func=_run)

    p = add(sub, "plot", "figures of a run folder (offsets, curvature)")
    p.add_argument("run_dir", help="a folder written by `ldmsim run`")
    p.add_argument("--curve", type=int, default=None, help="also draw this evaluation curve")
    p.add_argument("-o", "--output", default=None, help="folder for the PNGs (None: run_dir)")
    p.set_defaults(func=_plot)

    def offsets_arg(p: argparse.ArgumentParser, when: str = "") -> None:
        p.add_argument(
            "--offsets",
            choices=("auto", "camera", "position"),
            default="auto",
            help=f"{when}the human's offsets: from the drive's lane camera, from its x, y "
            "against the road, or the camera when the drive has lane edges",
        )

    def drive_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("drive", help="a drive: Parquet/CSV with x, y, or a run folder")
        p.add_argument("--map", default=None, help="the net (None: the one the drive names)")
        p.add_argument("--direction", default=None, **direction)  # type: ignore[arg-type]

    p = add(sub, "calibrate", "fit LDM and ELDM parameters on a drive")
    drive_args(p)
    p.add_argument("-o", "--output", required=True, help="params.toml to write")
    p.add_argument(
        "--nodes", type=float, nargs="+", default=[10.0, 39.0, 137.0], help="node distances [m]"
    )
    p.add_argument("--period", type=int, default=30, help="samples between planning cycles")
    offsets_arg(p)
    p.add_argument(
        "--all-samples",
        action="store_true",
        help="fit on every planning cycle (default: the paper's curve samples, "
        "|mean curvature| > 2.5e-4 1/m)",
    )
    p.add_argument(
        "--curvature-source",
        choices=["cubic", "corridor", "road"],
        default="cubic",
        help="the curvature inputs: the camera's cubic, its corridor map, the road",
    )
    p.add_argument(
        "--intercept",
        action="store_true",
        help="fit the LDM with an intercept and drop it (keeps a side preference out of P)",
    )
    p.set_defaults(func=_calibrate)

    p = add(sub, "optimize-nodes", "node distances that best fit a drive")
    drive_args(p)
    p.add_argument(
        "--initial", type=float, nargs="+", default=[50.0, 100.0, 150.0], help="start [m]"
    )
    p.add_argument("--window", type=int, default=400, help="samples per window (8 s)")
    p.add_argument("--step", type=int, default=400, help="samples between windows")
    p.add_argument(
        "--cost",
        choices=["paper", "authors"],
        default="paper",
        help="mean distance (paper) or mean + max / 1.85 (authors' code)",
    )
    p.add_argument("--max-windows", type=int, default=None, help="use at most this many")
    p.set_defaults(func=_optimize_nodes)

    drives = add(sub, "drives", "recorded drives")
    drives_sub = drives.add_subparsers(dest="drives_command", required=True, metavar="CMD")
    p = add(drives_sub, "import", "a recording (CSV, Parquet, .mat) -> an ldmsim-drive/1 file")
    p.add_argument("file", help="the recording")
    p.add_argument("--mapping", required=True, help="mapping TOML (see mappings/)")
    p.add_argument("--map", default=None, help="net whose frame the positions go to")
    p.add_argument("--driver", default=None, help="the driver's name for the file")
    p.add_argument("-o", "--output", required=True, help="the .parquet to write")
    p.set_defaults(func=_drives_import)

    drivers = add(sub, "drivers", "synthetic human drivers")
    drivers_sub = drivers.add_subparsers(dest="drivers_command", required=True, metavar="CMD")
    p = add(drivers_sub, "generate", "a seeded population and its drives")
    p.add_argument("--count", type=int, default=15, help="drivers, calm to sporty")
    p.add_argument("--seed", type=int, default=0, help="the population's seed")
    p.add_argument(
        "--family",
        choices=["optimal_control", "min_curvature", "two_point", "mixed"],
        default="optimal_control",
        help="the model of a human that drives (mixed: the three in turn)",
    )
    p.add_argument("--map", default=None, help="the net to drive (None: Main Road 62)")
    p.add_argument("-o", "--output", required=True, help="folder for the drives")
    p.set_defaults(func=_drivers_generate)

    p = add(sub, "evaluate", "the paper's evaluation on a population of drivers or one drive")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--drivers", help="a folder from `ldmsim drivers generate`")
    which.add_argument(
        "--drive", help="one recorded drive (ldmsim drives import), scored on its road"
    )
    p.add_argument("--map", default=None, help="--drive: its net (None: the one it names)")
    p.add_argument("--direction", default=None, **direction)  # type: ignore[arg-type]
    offsets_arg(p, "--drive: ")
    p.add_argument("-o", "--output", required=True, help="folder for tables, figures, report")
    p.add_argument("--workers", type=int, default=None, help="processes (None: the cores)")
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, help="abandon a run after [s]")
    p.add_argument(
        "--curvature-source",
        choices=["cubic", "corridor", "road"],
        default="cubic",
        help="the LDM's curvature inputs: the camera's cubic, its corridor map, the road",
    )
    p.set_defaults(func=_evaluate)

    p = add(sub, "sweep", "run a sweep file (resumable, local or dask)")
    p.add_argument("sweep", help="a sweep .toml")
    p.add_argument("-o", "--output", required=True, help="sweep folder (rows in runs/)")
    p.add_argument("--workers", type=int, default=1, help="processes (local) or dask workers")
    p.add_argument("--executor", choices=["local", "dask"], default="local", help="where runs run")
    p.add_argument("--scheduler", default=None, help="dask scheduler address (tcp://host:port)")
    p.add_argument("--resume", action="store_true", help="skip runs that have a row")
    p.add_argument("--no-progress", action="store_true", help="no progress output (= -q)")
    p.set_defaults(func=_sweep)

    p = add(sub, "report", "tables, figures and an HTML page of a sweep folder")
    p.add_argument("sweep_dir", help="a folder written by `ldmsim sweep`")
    p.set_defaults(func=_report)

    p = add(sub, "render", "a GIF of a run, drawn by highway-env (headless)")
    p.add_argument("run_dir", help="a folder written by `ldmsim run`")
    p.add_argument("-o", "--output", default="run.gif", help="GIF to write")
    p.add_argument(
        "--curve", type=int, default=None, help="draw this evaluation curve (None: the worst)"
    )
    p.add_argument("--from", dest="start", type=float, default=None, help="from station [m]")
    p.add_argument("--to", dest="stop", type=float, default=None, help="to station [m]")
    p.add_argument("--every", type=int, default=10, help="steps per frame")
    p.set_defaults(func=_render)

    p = add(sub, "check", "run scenarios against their [expect] bounds (CI gate)")
    p.add_argument("paths", nargs="+", help="scenario files and folders, e.g. scenarios/smoke/")
    p.add_argument("--junit", default=None, help="also write the results as JUnit XML here")
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, help="abandon a run after [s]")
    p.set_defaults(func=_check)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ldmsim`` console script.

    Exit codes: 0 done, 1 a CI gate broke (``check``), 2 the input cannot be used (one line
    naming the file), 3 an internal error (a bug: please report it), 130 interrupted.
    """
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except USER_ERRORS as exc:
        print(f"ldmsim: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ldmsim: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # a file the user named cannot be read or written
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"ldmsim: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except SystemError as exc:
        from sim.run.runner import from_interrupt

        if not from_interrupt(exc):
            return _internal_error(exc)
        # Ctrl-C while compiled code ran: numba hands the interrupt back wrapped
        print("ldmsim: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug of ours, not the user's input
        return _internal_error(exc)


def _internal_error(exc: BaseException) -> int:
    """A bug of ours: say so in one line (the traceback with ``LDMSIM_DEBUG=1``)."""
    print(
        f"ldmsim: internal error: {type(exc).__name__}: {_one_line(exc)}\n"
        "  this is a bug in ldmsim; please report it with the command and its input "
        "(LDMSIM_DEBUG=1 shows the traceback)",
        file=sys.stderr,
    )
    if os.environ.get("LDMSIM_DEBUG"):
        raise exc
    return 3


def _one_line(exc: BaseException) -> str:
    """The error's message on one line (a validation error may list several keys)."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    if len(lines) <= 1:
        return lines[0] if lines else type(exc).__name__
    return f"{lines[0]} (and {len(lines) - 1} more: {'; '.join(lines[1:3])})"


if __name__ == "__main__":
    sys.exit(main())

"""The study's commands: ``drives import``, ``drivers generate``, ``calibrate``,
``optimize-nodes`` and ``evaluate``."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import planner.defaults as defaults
from sim.cli.common import (
    Group,
    Progress,
    add,
    compile_notice,
    curvature_source_option,
    direction_option,
    drive_and_road,
    drive_arguments,
    drive_first,
    offsets_option,
    output_file,
    timeout_option,
)


def register(sub: Group) -> None:
    """The study's commands."""
    _calibrate_commands(sub)
    _drive_commands(sub)
    _evaluate_command(sub)


def _calibrate_commands(sub: Group) -> None:
    """``calibrate`` and ``optimize-nodes``."""
    p = add(sub, "calibrate", "fit LDM and ELDM parameters on a drive")
    drive_arguments(p)
    p.add_argument("-o", "--output", required=True, help="params.toml to write")
    p.add_argument(
        "--nodes",
        type=float,
        nargs="+",
        default=list(defaults.NODE_DISTANCES),
        help="node distances [m]",
    )
    p.add_argument(
        "--period", type=int, default=defaults.PERIOD, help="samples between planning cycles"
    )
    offsets_option(p)
    p.add_argument(
        "--all-samples",
        action="store_true",
        help="fit on every planning cycle (default: the paper's curve samples, "
        "|mean curvature| > 2.5e-4 1/m)",
    )
    curvature_source_option(p)
    p.add_argument(
        "--intercept",
        action="store_true",
        help="fit the LDM with an intercept and drop it (keeps a side preference out of P)",
    )
    p.set_defaults(func=_calibrate)

    p = add(sub, "optimize-nodes", "node distances that best fit a drive")
    drive_arguments(p)
    p.add_argument(
        "--initial",
        type=float,
        nargs="+",
        default=list(defaults.OPTIMIZE_INITIAL),
        help="start [m]",
    )
    p.add_argument(
        "--window", type=int, default=defaults.OPTIMIZE_WINDOW, help="samples per window (8 s)"
    )
    p.add_argument(
        "--step", type=int, default=defaults.OPTIMIZE_STEP, help="samples between windows"
    )
    p.add_argument(
        "--cost",
        choices=["paper", "authors"],
        default="paper",
        help="mean distance (paper) or mean + max / 1.85 (authors' code)",
    )
    p.add_argument("--max-windows", type=int, default=None, help="use at most this many")
    p.add_argument(
        "--method",
        choices=["search", "nelder-mead"],
        default="search",
        help="the search engine on the mean cost over the windows (optuna's CMA-ES), or "
        "the paper's Nelder-Mead per window, averaged",
    )
    p.add_argument("--trials", type=int, default=300, help="the search's trial budget")
    p.add_argument("--seed", type=int, default=0, help="the search's seed")
    p.add_argument(
        "--preview",
        type=float,
        default=None,
        help="keep the last node here [m] and search the others (the cost rewards short "
        "paths: a free last node drifts toward the car; None: the last node is searched too)",
    )
    p.add_argument(
        "-o", "--output", default=None, help="keep the search's folder here (default: not kept)"
    )
    p.set_defaults(func=_optimize_nodes)


def _drive_commands(sub: Group) -> None:
    """``drives import`` and ``drivers generate``."""
    drives = add(sub, "drives", "recorded drives")
    group = drives.add_subparsers(dest="drives_command", required=True, metavar="CMD")
    p = add(group, "import", "a recording (CSV, Parquet, .mat) -> an ldmsim-drive/1 file")
    p.add_argument("file", help="the recording")
    p.add_argument("--mapping", required=True, help="mapping TOML (see mappings/)")
    p.add_argument("--map", default=None, help="net whose frame the positions go to")
    p.add_argument("--driver", default=None, help="the driver's name for the file")
    p.add_argument("-o", "--output", required=True, help="the .parquet to write")
    p.set_defaults(func=_drives_import)

    drivers = add(sub, "drivers", "synthetic human drivers")
    group = drivers.add_subparsers(dest="drivers_command", required=True, metavar="CMD")
    p = add(group, "generate", "a seeded population and its drives")
    p.add_argument("--count", type=int, default=15, help="drivers, calm to sporty")
    p.add_argument("--seed", type=int, default=0, help="the population's seed")
    p.add_argument(
        "--family",
        choices=["optimal_control", "min_curvature", "two_point", "mixed"],
        default="optimal_control",
        help="the model of a human that drives (mixed: the three in turn)",
    )
    p.add_argument("--map", default=None, help="the net to drive (default: Main Road 62)")
    p.add_argument("-o", "--output", required=True, help="folder for the drives")
    p.set_defaults(func=_drivers_generate)


def _evaluate_command(sub: Group) -> None:
    """``evaluate``."""
    p = add(sub, "evaluate", "the paper's evaluation on a population of drivers or one drive")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--drivers", help="a folder from `ldmsim drivers generate`")
    which.add_argument(
        "--drive", help="one recorded drive (ldmsim drives import), scored on its road"
    )
    p.add_argument("--map", default=None, help="--drive: its net (default: the one it names)")
    direction_option(p, None)
    offsets_option(p, "--drive: ")
    p.add_argument("-o", "--output", required=True, help="folder for tables, figures, report")
    p.add_argument("--workers", type=int, default=None, help="processes (default: the cores)")
    timeout_option(p)
    curvature_source_option(p, "the LDM's")
    p.add_argument(
        "--planner",
        default=None,
        help="a scenario file whose [planner] table names a plugin: scored beside the "
        "paper's models (calibrated by its calibrate hook where it has one)",
    )
    p.set_defaults(func=_evaluate)


def _drives_import(args: argparse.Namespace) -> int:
    import numpy as np

    from sim.config import drive_file
    from sim.study.drive_import import import_drive
    from sim.study.mapping import read_mapping

    output_file(args.output, "drive", reads=[args.file, args.mapping, args.map],
                earlier=_drive_file)  # fmt: skip
    out = import_drive(
        args.file, read_mapping(args.mapping), args.output, args.map, args.driver,
        say=lambda m: print(f"note: {m}", file=sys.stderr),
    )  # fmt: skip
    drive = drive_file.load_checked(out)
    valid = drive.columns.get("lane_valid")
    seen = 100.0 * float(np.mean(valid)) if valid is not None else 100.0
    print(f"wrote {out}: {drive.x.size} samples, lane seen in {seen:.1f} %")
    return 0


def _params_file(path: Path) -> bool:
    """Whether ``path`` is a parameter file (an earlier ``calibrate``'s)."""
    from sim.config import params_file as params_io
    from sim.config.errors import UserError

    try:
        params_io.load(path, "ldm")
    except UserError:
        return False
    return True


def _drive_file(path: Path) -> bool:
    """Whether ``path`` is an ``ldmsim-drive/1`` file (an earlier import's)."""
    from sim.config import drive_file
    from sim.config.errors import UserError

    try:
        drive_file.load_checked(path)
    except UserError:
        return False
    return True


def _calibrate(args: argparse.Namespace) -> int:
    # the parameter file's place first: never the drive, its map or someone's file
    output_file(args.output, "parameter file", reads=[args.drive, args.map],
                earlier=_params_file)  # fmt: skip
    checked = drive_first(args)  # before the fitting modules load
    output_file(args.output, "parameter file", reads=[checked.map])
    from planner.calibration import fit_eldm, fit_ldm
    from planner.errors import CalibrationError
    from sim.config import params_file as params_io
    from sim.study.calibrate import planning_samples

    drive, road = drive_and_road(args, checked)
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
    try:
        ldm = fit_ldm(samples.U, samples.D, curves_only=curves_only, intercept=args.intercept)
    except CalibrationError as exc:
        raise CalibrationError(f"{args.drive}: {exc}") from None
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
    if args.method == "search":
        return _optimize_nodes_search(args)
    from sim.study.calibrate import optimize_nodes

    drive, road = drive_and_road(args)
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


def _optimize_nodes_search(args: argparse.Namespace) -> int:
    import tempfile

    from sim.batch.search import MAX_TRIALS, NodeTask, check_initial, node_search, run_search
    from sim.batch.sweep import load_rows
    from sim.config.errors import UserError
    from sim.config.world import VIEW_RANGE

    if not 1 <= args.trials <= MAX_TRIALS:
        raise UserError(f"--trials {args.trials}: allowed 1 to {MAX_TRIALS}")
    if not 0 <= args.seed < 2**32:
        raise UserError(f"--seed {args.seed}: allowed 0 to {2**32 - 1}")
    try:
        check_initial(args.initial)
    except ValueError as exc:
        raise UserError(f"--initial {args.initial}: {exc}") from None
    if args.output and (Path(args.output) / "study.db").exists():
        raise UserError(f"{args.output}: holds a search already; choose another -o")
    if args.max_windows is not None and args.max_windows < 1:
        raise UserError(f"--max-windows {args.max_windows}: allowed 1 or more")
    initial = [float(v) for v in args.initial]
    if args.preview is not None:
        if not (math.isfinite(args.preview) and initial[-2:-1] < [args.preview] <= [VIEW_RANGE]):
            raise UserError(
                f"--preview {args.preview}: allowed beyond the other initial node distances "
                f"({initial[:-1]}) and at most the view range, {VIEW_RANGE:g} m"
            )
        initial[-1] = args.preview
    _, road = drive_and_road(args)  # the drive and its road are checked before the search
    task = NodeTask(
        drive=str(Path(args.drive).resolve()),
        map=str(Path(args.map).resolve()) if args.map else None,
        direction=road.direction,
        window=args.window,
        step=args.step,
        cost=args.cost,
        max_windows=args.max_windows,
        initial=tuple(initial),
    )
    spec = node_search(task, args.trials, args.seed, pinned_last=args.preview is not None)
    with tempfile.TemporaryDirectory(prefix="ldmsim-nodes-") as tmp:
        out = Path(args.output) if args.output else Path(tmp)
        outcome = run_search(spec, out, progress=Progress(args.quiet, "optimize-nodes"))
        rows = load_rows(out).sort_values("trial")
        start = rows.iloc[0]
        if outcome.best is None:
            raise UserError(f"{args.drive}: no node distances could be fitted in its windows")
        best = outcome.best
        d = task.distances(best["params"])
        print(
            f"node distances over {int(start['windows_fitted'])} windows: "
            + ", ".join(f"{v:.1f}" for v in d)
            + f" m (search: {len(rows)} trials, cmaes, seed {args.seed})"
        )
        print(
            f"mean cost {float(start['node_fit_cost_m']):.4f} m at the initial distances -> "
            f"{best['value']:.4f} m"
        )
        if args.preview is None and d[-1] < 0.5 * task.initial[-1]:
            print(
                f"note: the last node came in to {d[-1]:.1f} m (from {task.initial[-1]:g} m): the "
                "cost counts only the human points the path covers, and a shorter path covers "
                "fewer; give --preview M to keep the planner's preview",
                file=sys.stderr,
            )
        if args.output:
            print(f"the search is in {out} (`ldmsim report {out}`)")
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
    if args.drive is not None:  # the drive and its road checked before the heavy modules
        from sim.study.placement import place_drive

        place_drive(drive_first(args), args.drive, args.map, args.direction)
    from sim.report.study import write_report
    from sim.study.evaluate import PluginPlanner, evaluate_population, evaluate_recorded
    from sim.study.scores import PRINTED, means, paper_means

    compile_notice(args, batch=True)
    plugin = PluginPlanner.read(args.planner) if args.planner else None
    if args.drive is not None:
        evaluation = evaluate_recorded(
            args.drive,
            args.output,
            args.map,
            args.direction,
            timeout=args.timeout,
            curvature_source=args.curvature_source,
            offsets=args.offsets,
            plugin=plugin,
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
            plugin=plugin,
        )
    report = write_report(evaluation, args.output)
    results = evaluation.results
    if args.drive is not None:
        r = results[0]
        print(f"{r['driver']}: offsets from the {r['offsets']}, scored on {r['scored_on']}")
    label = "population mean" if args.drive is None else "drive"
    print(f"{label:>20} " + " ".join(f"{head:>{width}}" for _, head, width, _ in PRINTED))
    columns = tuple(c for c, _, _, _ in PRINTED)
    shown = ("ldm", "ldm_smooth", "eldm", "midlane", "plugin")
    rows = [(m, means(results, m, columns)) for m in shown]
    if args.drive is None:  # the paper's own, on its real drivers of the same numbers
        rows.append(("paper (real drivers)", paper_means(len(results))))
    for name, values in rows:
        if values is None:
            continue
        cells = [
            f"{values[c.key]:{width}{fmt}}" if c.key in values else ""
            for c, _, width, fmt in PRINTED
        ]
        print(f"{name:>20} " + " ".join(cells).rstrip())
    print(f"report: {report}")
    return 0

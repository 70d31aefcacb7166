"""``ldmsim run``, ``plot`` and ``render``: one scenario, and the figures of its folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sim.cli.common import Group, add, compile_notice, set_option, timeout_option


def register(sub: Group) -> None:
    """``run``, ``plot`` and ``render``."""
    p = add(
        sub,
        "run",
        "run one scenario and write its metrics and time series",
        "ldmsim run scenarios/m62_ldm_pure_pursuit.toml --set speed.value=22 -o runs/ldm",
    )
    p.add_argument("scenario", help="a scenario .toml")
    p.add_argument("-o", "--output", required=True, help="output folder (a new run folder)")
    p.add_argument(
        "--force", action="store_true",
        help="replace an existing run folder whole (not one that holds the scenario or its map)",
    )
    set_option(p)
    timeout_option(p, "the run")
    p.set_defaults(func=_run)

    p = add(sub, "compile", "compile the simulation kernels now (for CI images and caches)")
    p.add_argument(
        "scenarios", nargs="*", default=None,
        help="scenarios whose kernels to compile too (always: the shipped smoke scenarios, "
        "and the mid-lane ones on the dynamic model)",
    )  # fmt: skip
    p.set_defaults(func=_compile)

    p = add(
        sub,
        "show",
        "a scenario resolved, its defaults filled in, as TOML (no run)",
        "ldmsim show scenarios/m62_ldm_pure_pursuit.toml --set 'planner.path=\"g2\"'",
    )
    p.add_argument("scenario", help="a scenario .toml")
    set_option(p)
    p.set_defaults(func=_show)

    p = add(sub, "plot", "figures of a run folder (offsets, curvature)")
    p.add_argument("run_dir", help="a folder written by `ldmsim run`")
    p.add_argument("--curve", type=int, default=None, help="also draw this evaluation curve")
    p.add_argument("-o", "--output", default=None, help="folder for the PNGs (default: run_dir)")
    p.set_defaults(func=_plot)

    p = add(sub, "render", "a GIF of a run, drawn by highway-env (headless)")
    p.add_argument("run_dir", help="a folder written by `ldmsim run`")
    p.add_argument(
        "-o", "--output", default="run.gif", help="GIF to write (a folder: RUN.gif in it)"
    )
    p.add_argument(
        "--curve", type=int, default=None, help="draw this evaluation curve (default: the worst)"
    )
    p.add_argument("--from", dest="start", type=float, default=None, help="from station [m]")
    p.add_argument("--to", dest="stop", type=float, default=None, help="to station [m]")
    p.add_argument("--every", type=int, default=10, help="steps per frame")
    p.set_defaults(func=_render)


def _compile(args: argparse.Namespace) -> int:
    """Every kernel the shipped scenarios (and those named) use, compiled into numba's
    cache (planner/numba_cache.py) in the foreground (sim.run.warmup), which a CI job can
    keep between runs; a background compile that runs is waited for."""
    import os

    from sim.batch.check import scenario_files
    from sim.run.warmup import compile_kernels, compile_set

    files = scenario_files(args.scenarios) if args.scenarios else []
    say = None if getattr(args, "quiet", False) else lambda line: print(line, file=sys.stderr)
    waited, seconds = compile_kernels(files, say)
    folder = Path(os.environ.get("NUMBA_CACHE_DIR", "?"))
    behind = f"after {waited:.1f} s waiting for the background compile, " if waited > 0.5 else ""
    print(f"the kernels of {len(compile_set(files))} scenario run(s) are compiled ({behind}"
          f"{seconds:.1f} s here) in {folder} (key {folder.name})")  # fmt: skip
    return 0


def _show(args: argparse.Namespace) -> int:
    """The scenario as ``run`` would drive it: every key, defaults filled in (unset ones
    left out), with the ``--set`` options applied; the validate-only mode (exit 0 or 2)."""
    from sim.config import scenario as scenario_io
    from sim.config.tomlio import dumps_toml, without_none

    sc = scenario_io.load(args.scenario, args.sets)
    table = without_none(sc.model_dump(mode="json"))
    sets = f" with {' '.join('--set ' + s for s in sc.overrides)}" if sc.overrides else ""
    print(dumps_toml(table, f"{args.scenario}{sets}, resolved by `ldmsim show`").rstrip())
    return 0


def _run(args: argparse.Namespace) -> int:
    from sim.config import scenario as scenario_io
    from sim.config.scenario import plugins_of
    from sim.run.isolate import run_isolated
    from sim.run.metrics import end_line
    from sim.run.runner import run_scenario, summary_table

    sc = scenario_io.load(args.scenario, args.sets)
    compile_notice(args)
    out = Path(args.output)
    if plugins_of(sc):  # someone else's code: in a process of its own (sim.run.isolate)
        done = run_isolated(sc, output=out, timeout=args.timeout, force=args.force)
        metrics, seconds, metres = done.metrics, done.seconds, done.metres
    else:
        run = run_scenario(sc, output=out, timeout=args.timeout, force=args.force)
        metrics, seconds = run.metrics, float(run.result.t[-1])
        metres = float(run.result.s[-1] - run.result.s[0])
    print(f"{sc.name}: {seconds:.1f} s simulated, {metres:.0f} m; {end_line(metrics)}")
    print(summary_table(metrics))
    print(f"wrote {out / 'metrics.json'}, {out / 'timeseries.parquet'}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from sim.run.folder import read_run

    read_run(args.run_dir)  # a broken folder is said before matplotlib loads (1 s)
    out = Path(args.output) if args.output else None
    if out is not None and out.exists() and not out.is_dir():
        from sim.config.errors import UserError

        raise UserError(
            f"-o {out}: exists and is not a folder; plot writes run.png (and curveN.png) "
            "into a folder"
        )
    from sim.report.plots import run_figures

    for path in run_figures(Path(args.run_dir), args.curve, out):
        print(f"wrote {path}")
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
        say=lambda m: print(f"note: {m}", file=sys.stderr),
    )
    print(f"wrote {out}")
    return 0

"""``ldmsim sweep``, ``report`` and ``check``: batches of runs and CI gates."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sim.cli.common import Group, Progress, add, compile_notice, timeout_option


def register(sub: Group) -> None:
    """``sweep``, ``report`` and ``check``."""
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

    p = add(sub, "check", "run scenarios against their [expect] bounds (CI gate)")
    p.add_argument("paths", nargs="+", help="scenario files and folders, e.g. scenarios/smoke/")
    p.add_argument("--junit", default=None, help="also write the results as JUnit XML here")
    timeout_option(p)
    p.set_defaults(func=_check)


def _sweep(args: argparse.Namespace) -> int:
    from sim.batch.sweep import expand, run_sweep

    exp = expand(args.sweep)
    compile_notice(args)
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

    compile_notice(args)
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

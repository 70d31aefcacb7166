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
    p.add_argument(
        "--junit",
        default=None,
        help=f"also write the results as JUnit XML to this file (a folder: {JUNIT_NAME} in it)",
    )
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


JUNIT_NAME = "ldmsim-check.xml"  # the file ``--junit FOLDER`` writes in it


def junit_target(junit: str | None, paths: list[str]) -> Path | None:
    """Where ``--junit`` writes, checked before anything runs: a file (its folder made), or
    ``JUNIT_NAME`` in a folder that exists; never one of the scenario files checked."""
    from sim.config.errors import UserError

    if junit is None:
        return None
    if not junit.strip():
        raise UserError("--junit '': give a file (or a folder) for the JUnit XML")
    target = Path(junit)
    if target.is_dir():
        target = target / JUNIT_NAME
    inputs = {Path(p).resolve() for p in paths}
    for p in paths:
        if Path(p).is_dir():
            inputs |= {f.resolve() for f in Path(p).rglob("*.toml")}
    if target.resolve() in inputs:
        raise UserError(
            f"--junit {junit}: that is a scenario being checked; it would be overwritten"
        )
    return target


def _check(args: argparse.Namespace) -> int:
    from sim.batch.check import check_paths, write_junit

    target = junit_target(args.junit, args.paths)
    compile_notice(args)
    report = check_paths(args.paths, timeout=args.timeout)
    if target is not None:
        target.parent.mkdir(parents=True, exist_ok=True)
        print(f"wrote {write_junit(report, target)}")
    failures = report.failures()
    if failures:
        print(f"{len(failures)} check(s) failed:", file=sys.stderr)
        for f in failures:
            print(f"  {f}", file=sys.stderr)
        return 1
    print(f"all checks passed ({report.count()} bounds in {len(report.scenarios)} scenarios)")
    return 0

"""``ldmsim sweep``, ``search``, ``report`` and ``check``: batches of runs and CI gates."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from sim.cli.common import Group, Progress, add, compile_notice, set_option, timeout_option


def register(sub: Group) -> None:
    """``sweep``, ``search``, ``report`` and ``check``."""
    p = add(
        sub,
        "sweep",
        "run a sweep file (resumable, local or dask)",
        "ldmsim sweep scenarios/sweeps/retrigger.toml -o sweeps/retrigger --workers 2",
    )
    p.add_argument("sweep", help="a sweep .toml")
    p.add_argument("-o", "--output", required=True, help="sweep folder (rows in runs/)")
    p.add_argument("--workers", type=int, default=1, help="processes (local) or dask workers")
    p.add_argument("--executor", choices=["local", "dask"], default="local", help="where runs run")
    p.add_argument("--scheduler", default=None, help="dask scheduler address (tcp://host:port)")
    p.add_argument("--resume", action="store_true", help="skip runs that have a row")
    p.add_argument("--no-progress", action="store_true", help="no progress output (= -q)")
    set_option(p, "the base scenario")
    p.set_defaults(func=_sweep)

    p = add(
        sub,
        "search",
        "find where a planner fails: an adaptive search (optuna)",
        "ldmsim search scenarios/benchmarks/ldm/margin.toml -o falsify/ --repeat 10",
    )
    p.add_argument("search", help="a search .toml ([search], [space], [road])")
    p.add_argument("-o", "--output", required=True, help="search folder (study.db, runs/, worst/)")
    p.add_argument(
        "--trials", type=positive_int, default=None, help="trial budget (default: the file's)"
    )
    p.add_argument(
        "--workers", type=positive_int, default=1, help="processes (local) or dask workers"
    )
    p.add_argument(
        "--executor", choices=["local", "dask"], default="local", help="where trials run"
    )
    p.add_argument("--scheduler", default=None, help="dask scheduler address (tcp://host:port)")
    p.add_argument("--resume", action="store_true", help="continue the study in -o")
    p.add_argument(
        "--worst", type=int, default=None, help="worst trials kept in worst/ (default: the file's)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress output (= -q)")
    p.add_argument(
        "--repeat", type=positive_int, default=None,
        help="K independent searches, seeds seed..seed+K-1, and their falsification table",
    )  # fmt: skip
    set_option(p, "the base scenario")
    p.set_defaults(func=_search)

    p = add(sub, "report", "tables, figures and an HTML page of a sweep or search folder")
    p.add_argument("sweep_dir", help="a folder written by `ldmsim sweep` or `ldmsim search`")
    p.add_argument(
        "--bound",
        default=None,
        help="a search's boundary to draw, e.g. 'min_border_distance_m >= 0.2' "
        "(default: the search file's)",
    )
    p.set_defaults(func=_report)

    p = add(
        sub,
        "check",
        "run scenarios against their [expect] bounds (CI gate)",
        "ldmsim check scenarios/smoke/ -k 'ldm and not traffic' --junit check.xml",
    )
    p.add_argument("paths", nargs="+", help="scenario files and folders, e.g. scenarios/smoke/")
    p.add_argument(
        "--junit",
        default=None,
        help=f"also write the results as JUnit XML to this file (a folder: {JUNIT_NAME} in it)",
    )
    p.add_argument("-k", dest="select", default=None, metavar="EXPR",
                   help="only the scenarios whose file or name matches, as pytest's -k: "
                   "words, and, or, not, ()")  # fmt: skip
    p.add_argument("-x", "--exitfirst", action="store_true",
                   help="stop after the first scenario that fails or errs")  # fmt: skip
    p.add_argument(
        "--workers", type=positive_int, default=1,
        help="scenarios run at once (local processes); the same output, order and exit codes",
    )  # fmt: skip
    set_option(p, "every scenario checked")
    timeout_option(p)
    p.set_defaults(func=_check)


def _sweep(args: argparse.Namespace) -> int:
    from sim.batch.sweep import expand, run_sweep

    scheduler_needs_dask(args)
    exp = expand(args.sweep, args.sets)
    compile_notice(args, batch=True)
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


def scheduler_needs_dask(args: argparse.Namespace) -> None:
    """``--scheduler`` is dask's: refused without ``--executor dask``; ``--workers`` is
    checked before anything is written (:func:`sim.run.pool.check_workers`)."""
    from sim.run.pool import check_workers

    if args.scheduler is not None and args.executor != "dask":
        from sim.config.errors import UserError

        raise UserError(f"--scheduler {args.scheduler}: a dask scheduler needs --executor dask")
    check_workers(args.workers, args.executor)


def positive_int(text: str) -> int:
    """An integer of at least 1 (an argparse type: its error names the value)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: allowed 1 or more")
    return value


def _search(args: argparse.Namespace) -> int:
    from sim.batch.search import read_search, run_search, write_worst

    scheduler_needs_dask(args)
    spec = read_search(args.search, args.sets)
    if args.worst is not None and not 0 <= args.worst <= 1000:
        from sim.config.errors import UserError

        raise UserError(f"--worst {args.worst}: allowed 0 to 1000")
    compile_notice(args, batch=True)
    budget = args.trials or spec.trials
    print(
        f"{spec.name}: {spec.objective.text()} over {[p.key for p in spec.space]}, "
        f"{budget} trials ({spec.sampler}, seed {spec.seed}, {args.workers} at once)"
    )
    if args.repeat is not None:
        return _repeat(args, spec)
    outcome = run_search(
        spec,
        args.output,
        args.trials,
        args.workers,
        args.executor,
        args.scheduler,
        args.resume,
        progress=Progress(args.quiet or args.no_progress, spec.name),
    )
    c = outcome.counts
    print(f"ok {c['ok']}, failed {c['failed']}, already done {c['skipped']}")
    for note in outcome.notes:
        print(note, file=sys.stderr)
    if outcome.best is None:
        print(
            f"every trial failed; the reasons are in {Path(args.output) / 'runs'} "
            "(`ldmsim report` lists them)",
            file=sys.stderr,
        )
        return 1
    b = outcome.best
    params = ", ".join(
        f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}" for k, v in b["params"].items()
    )
    what = spec.objective.metric if spec.objective.violate is None else "robustness"
    lowest = spec.objective.direction == "minimize"
    print(
        f"{'lowest' if lowest else 'highest'} {what}: trial {b['trial']}, {b['value']:.6g} "
        f"({params})"
    )
    bound = spec.objective.bound_text()
    if bound and outcome.counter_example is None:
        print(f"no counter-example: {bound} held in every trial")
    elif bound:
        stopped = " (stopped there: stop_at_first)" if outcome.stopped_early else ""
        print(f"counter-example: trial {outcome.counter_example} breaks {bound}{stopped}")
        print(counter_example_line(spec, outcome))
    folders = write_worst(spec, args.output, args.worst)
    if folders:
        print(
            f"wrote {len(folders)} worst trials to {folders[0].parent} (`ldmsim check` runs them)"
        )
    return 0


def _repeat(args: argparse.Namespace, spec: Any) -> int:
    from sim.batch.search import run_search
    from sim.batch.search.repeat import repeat_search, summary
    from sim.config.errors import UserError

    if args.resume:
        raise UserError("--repeat starts its searches afresh: it does not take --resume")
    if spec.objective.violate is None:
        raise UserError(
            f"{spec.path}: --repeat counts falsifications: the objective must be a "
            'requirement or a bound to break ({ requirement = "..." } or { violate = "..." })'
        )

    def one(seeded: Any, folder: Path) -> Any:
        return run_search(seeded, folder, args.trials, args.workers, args.executor,
                          args.scheduler)  # fmt: skip

    def said(r: Any) -> None:
        best = "n/a" if r.best is None else f"{r.best:.4g}"
        found = f"falsified after {r.simulations}" if r.falsified else f"held in {r.simulations}"
        print(f"  seed {r.seed}: {found} simulations, best robustness {best}, {r.wall_s:.1f} s")

    reps = repeat_search(spec, args.output, args.repeat, one, said)
    print(summary(reps))
    print(f"wrote {Path(args.output) / 'falsification.csv'} and falsification.md")
    return 0


def counter_example_line(spec: Any, outcome: Any) -> str:
    """The counter-example's parameters, and for a requirement where it was first violated."""
    import json

    row = outcome.counter_row or {}
    params = {k[5:]: json.loads(v) for k, v in row.items() if k.startswith("axis.")}
    text = ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}"
                     for k, v in params.items())  # fmt: skip
    line = f"  its parameters: {text or '(resumed: see the rows)'}"
    name = spec.objective.requirement
    first = row.get(f"requirements.{name}.first_violation_s") if name else None
    if first is not None and first == first:
        line += f"; {name} first violated at t = {first:.2f} s"
    return line


def _report(args: argparse.Namespace) -> int:
    folder = Path(args.sweep_dir)
    if (folder / "study.db").is_file() or (folder / "search.json").is_file():
        from sim.ecosystem.highway import render_run
        from sim.report.search import search_report

        page = search_report(Path(args.sweep_dir), args.bound, render_run)
    else:
        if args.bound is not None:
            from sim.config.errors import UserError

            raise UserError(
                f"--bound: {args.sweep_dir} is a sweep folder; a bound is drawn for a search"
            )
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
    if target.is_dir() or junit.endswith(("/", os.sep)):
        target = target / JUNIT_NAME  # a folder, made if it is new
    inputs = {Path(p).resolve() for p in paths}
    for p in paths:
        if Path(p).is_dir():
            inputs |= {f.resolve() for f in Path(p).rglob("*.toml")}
    if target.resolve() in inputs:
        raise UserError(
            f"--junit {junit}: that is a scenario being checked; it would be overwritten"
        )
    if target.is_file() and not _is_junit(target):
        raise UserError(
            f"--junit {junit}: the file exists and is not a JUnit report; it would be "
            "overwritten (allowed: a new file, an earlier report, or a folder)"
        )
    return target


def _is_junit(path: Path) -> bool:
    """Whether a file is a JUnit XML report (one ``--junit`` may replace)."""
    try:
        with path.open("rb") as f:
            head = f.read(4096)
    except OSError:
        return False
    return head.lstrip().startswith(b"<") and b"<testsuite" in head


def _check(args: argparse.Namespace) -> int:
    from sim.batch.check import check_paths, write_junit

    target = junit_target(args.junit, args.paths)
    compile_notice(args)
    report = check_paths(
        args.paths, timeout=args.timeout, select=args.select, first_failure=args.exitfirst,
        sets=args.sets, workers=args.workers,
    )  # fmt: skip
    if target is not None:
        target.parent.mkdir(parents=True, exist_ok=True)
        print(f"wrote {write_junit(report, target)}")
    failures = report.failures()
    if failures:
        print(f"{len(failures)} check(s) failed:", file=sys.stderr)
        for f in failures:
            print(f"  {f}", file=sys.stderr)
        print(report.tally(), file=sys.stderr)
        return 1
    reqs = sum(len(s.requirements) for s in report.scenarios)
    also = f" and {reqs} requirements" if reqs else ""
    print(f"all checks passed ({report.count()} bounds{also} in {len(report.scenarios)} scenarios)")
    print(report.tally())
    return 0

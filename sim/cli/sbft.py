"""``ldmsim sbft``: the SBFT CPS tool competition's test generators and tests
(:mod:`sim.ecosystem.sbft`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from sim.cli.common import Group, add


def register(sub: Group) -> None:
    """``sbft generate``, ``run``, ``import`` and ``export``."""
    sbft = add(sub, "sbft", "the SBFT tool competition's test generators, run here")
    group = sbft.add_subparsers(dest="sbft_command", required=True, metavar="COMMAND")
    p = add(
        group,
        "generate",
        "run a competition test generator, unmodified, against ldmsim",
        "ldmsim sbft generate --module-path examples --module-name sbft_random_generator "
        "--class-name RandomWalkGenerator --test-budget 50 --seed 1 -o out/sbft",
    )
    p.add_argument("--module-name", required=True, help="the generator's module")
    p.add_argument("--module-path", default=None, help="the folder it is in (first on sys.path)")
    p.add_argument("--class-name", required=True, help="the generator's class")
    p.add_argument("--time-budget", type=float, help="wall-clock seconds [s]")
    p.add_argument("--test-budget", type=int, help="executed (valid) tests")
    _common(p)
    p.add_argument("--api", choices=("2021", "2022"), default=None,
                   help="the API edition (default: read from the constructor)")  # fmt: skip
    p.add_argument("--seed", type=int, default=None,
                   help="seeds Python's random and numpy's global generator first")  # fmt: skip
    p.add_argument("-o", "--output", required=True, help="the folder to write (new or empty)")
    p.set_defaults(func=_generate)
    p = add(group, "run", "replay one competition test (test.NNNN.json, or a points list)")
    p.add_argument("test", help="a test's .json")
    _common(p)
    p.add_argument("-o", "--output", required=True, help="the test .json to write")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.set_defaults(func=_run)
    p = add(group, "import", "a competition test -> a map folder and a scenario to run or check")
    p.add_argument("test", help="a test's .json (or a list of road points)")
    _common(p)
    p.add_argument("-o", "--output", required=True, help="the folder to write (new or empty)")
    p.set_defaults(func=_import)
    p = add(group, "export", "a scenario's road (or a run's) as a competition test .json")
    p.add_argument("source", help="a scenario .toml, or a run folder of `ldmsim run`")
    p.add_argument("-o", "--output", required=True, help="the test .json to write")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.set_defaults(func=_export)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--map-size", type=float, default=200.0, help="the square map's side [m]")
    p.add_argument(
        "--oob-tolerance", type=float, default=0.95,
        help="the share of the car's box outside its lane that fails a test",
    )  # fmt: skip
    p.add_argument("--speed-limit", type=float, default=70.0, help="the set-point [km/h]")
    p.add_argument("--scenario", default=None,
                   help="the system under test: a scenario (its route is replaced)")  # fmt: skip


def _options(args: argparse.Namespace) -> Any:
    from sim.ecosystem.sbft.generate import Options

    return Options(
        time_budget=getattr(args, "time_budget", None),
        test_budget=getattr(args, "test_budget", 1),
        map_size=args.map_size, oob_tolerance=args.oob_tolerance,
        speed_limit=args.speed_limit, scenario=args.scenario, seed=getattr(args, "seed", None),
    )  # fmt: skip


def _generate(args: argparse.Namespace) -> int:
    from sim.ecosystem.sbft.generate import generate

    quiet = getattr(args, "quiet", False)

    def progress(st: Any) -> None:
        if not quiet:
            line = (
                f"\rtests {st.generated}: valid {st.valid}, passed {st.passed}, "
                f"failed {st.failed}, errors {st.errors}"
            )
            print(line, end="", file=sys.stderr, flush=True)

    ex = generate(args.module_name, args.class_name, args.output, _options(args),
                  args.module_path, args.api, progress)  # fmt: skip
    st = ex.stats
    if not quiet and st.generated:
        print(file=sys.stderr)
    mean = 1000.0 * sum(st.execution_real_s) / max(len(st.execution_real_s), 1)
    print(
        f"{args.class_name} ({ex.edition} API, stopped: {ex.stopped or 'returned'}): "
        f"{st.generated} tests, valid {st.valid}, invalid {st.invalid}, passed {st.passed}, "
        f"failed {st.failed}, errors {st.errors}; mean execution {mean:.1f} ms per valid test"
    )
    print(f"wrote {Path(args.output) / 'generation_stats.csv'} and {st.generated} test files")
    return 0


def _run(args: argparse.Namespace) -> int:
    from sim.ecosystem.sbft.generate import Executor
    from sim.ecosystem.sbft.importer import read_test
    from sim.ecosystem.sbft.tests import RoadTest

    src = Path(args.test)
    points, _ = read_test(src)
    out = Path(args.output)
    opts = _options(args)
    opts.check()
    from sim.config.errors import UserError
    from sim.ecosystem.output import check_target
    from sim.ecosystem.sbft.importer import written_test

    if out.is_dir():
        raise UserError(f"-o {out}: is a folder; -o names the test .json to write")
    if out.exists() and out.resolve() == src.resolve():
        raise UserError(f"-o {out}: that is the test being run; write the replay elsewhere")
    check_target(out, args.force, None, mark=written_test)  # --force: only a test ldmsim wrote
    scratch = out.parent / f".{out.name}.sbft"
    scratch.mkdir(parents=True, exist_ok=True)
    try:
        ex = Executor(scratch, opts, "2022")
        test = RoadTest(points)
        outcome, description, _ = ex._execute(test)
        (scratch / f"test.{test.id:04d}.json").replace(out)
    finally:
        import shutil

        shutil.rmtree(scratch, ignore_errors=True)
    print(f"{src.name}: {outcome}: {description}")
    print(f"wrote {out}")
    return 0


def _import(args: argparse.Namespace) -> int:
    from sim.ecosystem.sbft.importer import import_test

    opts = _options(args)
    opts.check()
    done = import_test(args.test, args.output, args.scenario, args.speed_limit,
                       args.oob_tolerance, args.map_size)  # fmt: skip
    print(f"wrote {done.net} ({done.length:.0f} m) and {done.scenario}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from sim.ecosystem.sbft.exporter import export_test

    done = export_test(args.source, args.output, args.force)
    print(f"wrote {done.path}: {done.points} road points, {done.length:.0f} m; it needs "
          f"--map-size {done.map_size:g}")  # fmt: skip
    return 0

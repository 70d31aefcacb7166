"""What the command groups share: the options defined once, progress output, the
version, the kernels' compile notice. Light at import: argparse and the error classes."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

DEFAULT_TIMEOUT = 3600.0  # [s] of wall time for one run (a 40 km run takes about one)


class Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Help lines with each option's default, except where it says nothing: a required
    option, a flag (``--force``, ``--version``), no default at all (``None``: one of a
    required pair such as ``--drivers | --drive``, or an option that is simply absent),
    or a help line that names it already."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            action.required
            or action.nargs == 0
            or action.default is argparse.SUPPRESS
            or "default" in text
            or action.default is None
        ):
            return text
        return super()._get_help_string(action) or text


FORMATTER = Formatter
Group = Any  # argparse's _SubParsersAction (private in typeshed)


def add(group: Group, name: str, text: str, example: str = "") -> argparse.ArgumentParser:
    """A subcommand ``name`` of ``group`` whose help and description are ``text``; it takes
    ``-q`` too (``ldmsim run -q ...`` as ``ldmsim -q run ...``), and its help ends with an
    example (where given) and the exit codes."""
    epilog = f"example:\n  {example}\n\n{EXIT_CODES}" if example else EXIT_CODES
    p: argparse.ArgumentParser = group.add_parser(
        name, help=text, description=text, formatter_class=FORMATTER, epilog=epilog
    )
    p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                   help="no progress output")  # fmt: skip
    return p


EXIT_CODES = """exit codes:
  0    done
  1    a CI gate broke: a bound or requirement, or a run that did not complete
  2    the input cannot be used (one line naming it)
  3    an internal error (an ldmsim bug)
  4    a plugin (or FMU, or test generator) broke
  5    check -k selected no scenario
  130  interrupted"""


def seconds(text: str) -> float:
    """A positive, finite number of seconds (an argparse type: its error names the value)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r}: allowed a number of seconds above 0")
    return value


def set_option(p: argparse.ArgumentParser, whose: str = "the scenario") -> None:
    """``--set KEY=VALUE`` (repeatable): a key of ``whose`` as if written in its file."""
    p.add_argument(
        "--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
        help=f"set a key of {whose} (a TOML value: --set speed.value=22.5 "
        "--set 'planner.path=\"g2\"'); repeatable",
    )  # fmt: skip


def timeout_option(p: argparse.ArgumentParser, what: str = "a run") -> None:
    """``--timeout`` [s]: wall time after which ``what`` is abandoned."""
    p.add_argument(
        "--timeout", type=seconds, default=DEFAULT_TIMEOUT, help=f"abandon {what} after [s]"
    )


def curvature_source_option(p: argparse.ArgumentParser, whose: str = "the") -> None:
    """``--curvature-source``: where the LDM's subsection curvatures come from."""
    p.add_argument(
        "--curvature-source",
        choices=["cubic", "corridor", "road"],
        default="cubic",
        help=f"{whose} curvature inputs: the camera's cubic, its corridor map, the road",
    )


def direction_option(p: argparse.ArgumentParser, default: str | None) -> None:
    """``--direction``: which way the map is driven."""
    p.add_argument(
        "--direction",
        default=default,
        choices=["forward", "backward"],
        help="driving direction of the map" + ("" if default else " (default: the drive's own)"),
    )


def offsets_option(p: argparse.ArgumentParser, when: str = "") -> None:
    """``--offsets``: where the human's offsets from the mid-lane come from."""
    p.add_argument(
        "--offsets",
        choices=("auto", "camera", "position"),
        default="auto",
        help=f"{when}the human's offsets: from the drive's lane camera, from its x, y "
        "against the road, or the camera when the drive has lane edges",
    )


def output_file(
    path: str | Path, what: str, *, reads: Sequence[str | Path | None] = (),
    suffixes: Sequence[str] = (), earlier: Callable[[Path], bool] | None = None,
) -> Path:  # fmt: skip
    """``-o`` of a command that writes one file, checked before any work: not a folder,
    not a file the command reads (``reads``), a name ending in one of ``suffixes`` (when
    given), and, where the file exists and ``earlier`` is given, an earlier output of this
    kind (``earlier(path)``): a command never writes over its own input or someone's file."""
    from sim.config.errors import UserError

    out = Path(path)
    if out.is_dir():
        raise UserError(f"-o {out}: is a folder; -o names the {what} to write")
    if suffixes and out.suffix.lower() not in suffixes:
        raise UserError(
            f"-o {out}: the {what} is written as {', '.join(suffixes)}; name such a file"
        )
    for p in reads:
        if p is not None and Path(p).exists() and Path(p).resolve() == out.resolve():
            raise UserError(f"-o {out}: that is a file this command reads; write elsewhere")
    if out.exists() and earlier is not None and not earlier(out):
        raise UserError(
            f"-o {out}: exists and is not an earlier {what}; write elsewhere (it is kept)"
        )
    return out


def drive_arguments(p: argparse.ArgumentParser) -> None:
    """A drive, its map and its direction (``calibrate``, ``optimize-nodes``)."""
    p.add_argument("drive", help="a drive: Parquet/CSV with x, y, or a run folder")
    p.add_argument("--map", default=None, help="the net (default: the one the drive names)")
    direction_option(p, None)


def drive_first(args: argparse.Namespace) -> Any:
    """The drive of ``args``, checked and its map named: before a command loads its heavy
    modules (a broken drive is said in well under a second)."""
    from sim.config import drive_file as drive_io
    from sim.config.errors import DriveError

    drive = drive_io.load(args.drive)
    if (args.map or drive.map) is None:
        raise DriveError(f"{args.drive}: the drive names no map; give --map NET")
    return drive


def drive_and_road(args: argparse.Namespace, drive: Any = None) -> tuple[Any, Any]:
    """The drive of ``args`` (``drive``: as :func:`drive_first` read it) and the road it is
    driven on."""
    from sim.world.road import Road

    drive = drive or drive_first(args)
    net = args.map or drive.map
    return drive, Road.from_net(net, args.direction or drive.direction or "forward")


COMPILE_TICK = 5.0  # [s] at most this long without a line while the kernels compile


def compile_notice(args: argparse.Namespace, batch: bool = False) -> None:
    """Decide the kernels' tier now (:func:`planner.jit.refresh`: a background compile, if
    one is needed, starts while the run loads) and say what a first run does: run
    interpreted while they compile, or compile in the foreground. A ``batch`` (a sweep, a
    search, the evaluation: many runs, most of them long) compiles in the foreground
    where ``LDMSIM_JIT`` is unset: its interpreted runs would cost more than compiling
    (its pool's processes inherit the choice)."""
    from planner import jit

    if batch and not os.environ.get("LDMSIM_JIT", "").strip():
        os.environ["LDMSIM_JIT"] = "compiled"
    which = jit.refresh()
    if args.quiet:
        return
    if which == "interpreted" and jit.mode() == "auto":
        print(
            "ldmsim: this machine has not compiled ldmsim's kernels yet: this run is "
            "interpreted (the same numbers, slower per step) while they compile in the "
            f"background (15-30 s, log {jit.log_path()}); `ldmsim compile` "
            "waits for them",
            file=sys.stderr,
        )
    elif which == "compiled" and not jit.kernels_cached():
        print(
            "ldmsim: compiling the simulation kernels for this machine (once, seconds)",
            file=sys.stderr,
        )
        tick_while_compiling()


def tick_while_compiling(every: float = COMPILE_TICK) -> None:
    """While numba compiles, a line every ``every`` seconds saying what and how long (its
    compile events, numba.core.event): no stretch of a first run stays silent."""
    import threading
    import time

    from numba.core import event

    state: dict[str, Any] = {"depth": 0, "name": "", "t0": time.monotonic()}

    class Ticks(event.Listener):
        def on_start(self, ev: Any) -> None:
            if state["depth"] == 0:
                state["name"] = getattr(ev.data.get("dispatcher"), "__name__", "a kernel")
            state["depth"] += 1

        def on_end(self, ev: Any) -> None:
            state["depth"] = max(state["depth"] - 1, 0)

    event.register("numba:compile", Ticks())  # type: ignore[no-untyped-call]

    def tick() -> None:
        last = time.monotonic()
        while True:
            time.sleep(0.5)
            now = time.monotonic()
            if state["depth"] > 0 and now - last >= every:
                print(f"ldmsim: compiling {state['name']} ({now - state['t0']:.0f} s so far)",
                      file=sys.stderr, flush=True)  # fmt: skip
                last = now
            elif state["depth"] == 0:
                last = max(last, now - every + 1.0)  # a compile after a pause: 1 s first

    threading.Thread(target=tick, name="ldmsim-compile-ticks", daemon=True).start()


class Progress:
    """Progress of long work: a bar on a terminal, a plain line every few seconds (and at
    the end) otherwise, nothing with ``--quiet``. Called as ``progress(done, total, what)``."""

    def __init__(self, quiet: bool, label: str, every: float = 5.0) -> None:
        self.quiet, self.label, self.every = quiet, label, every
        self.tty = sys.stderr.isatty()
        self._bar: Any = None
        self._last = -math.inf  # the first call prints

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


class Version(argparse.Action):
    """``--version``: the installed package's version (looked up only when asked)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, help="print the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        print(versions())
        parser.exit()


#: the distributions whose versions ``--version`` lists (an install may mix SUMO's parts)
PARTS = ("ldmsim", "eclipse-sumo", "libsumo", "sumolib", "numba", "numpy", "scipy", "pyclothoids")


def versions() -> str:
    """ldmsim's version, then Python's, netconvert's own and the installed parts'."""
    import platform
    import subprocess
    from importlib.metadata import PackageNotFoundError, version

    def of(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "not installed"

    lines = [f"ldmsim {of('ldmsim')}", f"  python {platform.python_version()}"]
    try:
        from sim.mapbuild.netconvert import netconvert_binary

        out = subprocess.run([netconvert_binary(), "--version"], capture_output=True,
                             text=True, timeout=10).stdout  # fmt: skip
        first = next((ln for ln in out.splitlines() if ln.strip()), "?")
        number = first.split("Version")[-1].strip().removeprefix("Eclipse SUMO netconvert ")
        lines.append(f"  netconvert {number}")
    except Exception as exc:  # no netconvert: say so, the rest still shows
        lines.append(f"  netconvert not found ({type(exc).__name__})")
    lines += [f"  {name} {of(name)}" for name in PARTS[1:]]
    return "\n".join(lines)

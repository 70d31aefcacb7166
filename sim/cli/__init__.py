"""The ``ldmsim`` command line: one module per command group, each registering its
subcommands (:mod:`sim.cli.maps`, :mod:`sim.cli.runs`, :mod:`sim.cli.study`,
:mod:`sim.cli.batch`, :mod:`sim.cli.exchange`); the options they share are defined once
in :mod:`sim.cli.common`.

At start it imports only argparse, the error classes and light modules of defaults, so
``ldmsim --help`` is fast; each command imports what it needs when it runs.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from planner.errors import PlannerError
from sim.cli import batch, exchange, maps, plugins, runs, sbft, study
from sim.cli.common import FORMATTER, Version
from sim.config.errors import PLUGIN_EXIT, NothingSelectedError, PluginRunError, UserError

USER_ERRORS = (UserError, PlannerError)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ldmsim``: every option has a help line with its unit and
    default."""
    parser = argparse.ArgumentParser(
        prog="ldmsim",
        description="Closed-loop testbed for human-like path planning (Linear Driver Model).",
        formatter_class=FORMATTER,
    )
    parser.add_argument("--version", action=Version)
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    maps.register(sub)
    runs.register(sub)
    study.register(sub)
    batch.register(sub)
    plugins.register(sub)
    exchange.register(sub)
    sbft.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ldmsim`` console script.

    Exit codes: 0 done, 1 a CI gate broke (``check``), 2 the input cannot be used (one line
    naming the file), 3 an internal error (a bug: please report it), 4 a plugin broke
    during a run (its message and its own traceback frames), 5 a selection (``check -k``)
    that matches nothing (as pytest), 130 interrupted.

    The ``ldmsim`` command itself is :func:`run`, which ends the process as :func:`leave`
    does.
    """
    return _main(argv)


def run() -> NoReturn:
    """The ``ldmsim`` console script (and ``python -m sim.cli``): :func:`main` of the
    command line, then :func:`leave`, in a worker whose verdict the process ends with
    (:mod:`sim.config.supervise`: code the command imports cannot end it with exit 0)."""
    from sim.config.supervise import supervised

    words = [a for a in sys.argv[1:] if not a.startswith("-")]
    supervised(lambda: leave(main()), words[0] if words else "")


def leave(code: int) -> NoReturn:
    """End the process with ``code`` once the command is done, without the interpreter's
    teardown of its modules and compiled code (0.3 s of a 1 s ``ldmsim run``; everything
    the command wrote is closed by then): the streams flushed, and, when it succeeded, the
    exit handlers run (temporary folders, pools, logging). A failure runs none: an exit
    handler is anyone's code (a plugin's module registers one at import), and one that
    ends the process itself, ``os._exit(0)``, turned a failing ``check`` into exit 0.
    Where a profiler or debugger watches, or someone else's thread still runs after a
    success, the interpreter's own exit."""
    import atexit
    import threading

    from sim.config.supervise import flushed, verdict

    if not flushed() and code == 0:
        code = 120  # as the interpreter's exit when it cannot flush
    verdict(code)
    if sys.getprofile() is not None or sys.gettrace() is not None:
        sys.exit(code)
    if code != 0:
        os._exit(code)
    others = [t for t in threading.enumerate()
              if t is not threading.main_thread() and not t.daemon and t.is_alive()]  # fmt: skip
    if others:
        sys.exit(code)
    atexit._run_exitfuncs()
    code = 0 if flushed() else 120
    verdict(code)
    os._exit(code)


def _main(argv: Sequence[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)  # argparse's own exits (--help, usage) pass
        from sim.config.errors import UserError, watch_interrupts

        out = getattr(args, "output", None)
        if isinstance(out, str) and not out.strip():  # '' would be the current folder
            raise UserError(f"-o {out!r}: give the folder or file to write")
        watch_interrupts()
        try:
            return int(args.func(args))
        except SystemExit as stop:  # none of ldmsim's commands exits: a plugin's, or a library's
            raise PluginRunError(
                f"error: sys.exit({stop.code!r}) was called during `ldmsim {args.command}` (by a "
                "plugin or a library it uses): ldmsim ends its own process"
            ) from None
    except PluginRunError as exc:  # someone else's code: theirs to fix, not ours
        print(f"ldmsim: {_one_line(exc)}", file=sys.stderr)
        if exc.frames:
            print(exc.frames, file=sys.stderr)
        return PLUGIN_EXIT
    except NothingSelectedError as exc:  # as pytest's: no test was selected
        print(f"ldmsim: {_one_line(exc)}", file=sys.stderr)
        return 5
    except USER_ERRORS as exc:
        print(f"ldmsim: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return _interrupted(argv)
    except OSError as exc:  # a file the user named cannot be read or written
        if isinstance(exc, BrokenPipeError) and exc.filename is None and _reader_gone():
            return STDOUT_GONE  # `ldmsim check ... | head`: as a SIGPIPE would end it
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"ldmsim: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except SystemError as exc:
        from sim.run.runner import from_interrupt

        if not from_interrupt(exc):
            return _internal_error(exc)
        # Ctrl-C while compiled code ran: numba hands the interrupt back wrapped
        return _interrupted(argv)
    except Exception as exc:  # a bug of ours, not the user's input
        return _internal_error(exc)


#: the exit code when standard output's reader went away (128 + SIGPIPE, as ``git log |
#: head`` ends): the command did not finish, and said nothing more
STDOUT_GONE = 141


def _reader_gone() -> bool:
    """Whether standard output is a pipe no one reads any more (poll's POLLERR on it)."""
    import select

    if not hasattr(select, "poll"):
        return False
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        events = poller.poll(0)
    except (OSError, ValueError):
        return False
    return any(mask & select.POLLERR for _, mask in events)


def _interrupted(argv: Sequence[str] | None) -> int:
    """Ctrl-C: one line, exit 130. From a shell (``argv`` None) the process ends here."""
    if argv is None:
        exit_interrupted()
    print("ldmsim: interrupted", file=sys.stderr)
    return 130


def exit_interrupted() -> NoReturn:
    """Say so and end the process with 130, now: the interrupt is handled. (Through the
    interpreter's own exit, a Ctrl-C caught inside compiled code was seen to end the
    process by SIGINT all the same on a loaded machine; the run's files are settled by
    then, its staging folder removed.)"""
    from sim.config.supervise import verdict

    print("ldmsim: interrupted", file=sys.stderr)
    verdict(130)
    sys.stderr.flush()
    sys.stdout.flush()
    os._exit(130)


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

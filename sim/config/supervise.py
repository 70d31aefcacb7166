"""The ``ldmsim`` process's last word is ldmsim's: the command runs in a forked worker, and
the process the shell started waits for it and ends with the worker's *verdict*.

Why: a command imports someone else's code before any run is isolated (``check`` and
``run`` import a scenario's plugin modules to validate it). A module that starts a thread
at import which calls ``os._exit(0)``, or that crashes the interpreter, ended the process
there and then, and ``ldmsim check`` of a failing gate exited 0 without a word. No guard
inside a process can stop that; a process outside it can.

The worker says its verdict (the exit code the command chose: :func:`verdict`, called by
:func:`sim.cli.leave` and on Ctrl-C) on a page of memory it shares with the waiting
parent, and notes what it is doing when it runs code not its own (:func:`note`: a plugin
module it imports). When the worker ends without a verdict, the parent says so on one
line, with the exit code or signal and the last note, and exits with ``PLUGIN_EXIT`` (or,
killed by a signal, 128 + its number, as a shell would); a ``check`` is never green then.

The parent imports nothing of the command and keeps no file of it open. It passes
SIGINT, SIGTERM, SIGHUP and SIGQUIT that a process sends it (``kill``, a CI job's cancel or
timeout) on to the worker, and ends with the worker's verdict (130 after a Ctrl-C) or, if
the signal ended it, 128 + the signal's number. A terminal's Ctrl-C reaches the worker
itself (the whole foreground group has it) and is not passed on a second time (where the
platform gives no signal's sender, Ctrl-C is taken for the terminal's). A SIGINT a process
sends the whole group reaches the worker twice, which ends as after one. A SIGKILL of the
parent, which cannot be passed on, ends the worker with it (Linux's parent-death signal;
elsewhere the worker runs on).

Where the platform has no ``fork``, or a debugger or profiler watches, or
``LDMSIM_SUPERVISE=0``, the command runs in the process itself (``1``, the default, or
empty: in a worker; anything else is refused, exit 2).
"""

from __future__ import annotations

import contextlib
import mmap
import os
import signal
import struct
import sys
import traceback
from collections.abc import Callable
from typing import NoReturn

from sim.config.errors import PLUGIN_EXIT

#: the shared page: a magic word (a verdict was said), the verdict, the note's length,
#: the note
_HEAD = struct.Struct("<iii")
_MAGIC = 0x4C444D53  # "LDMS"
_SIZE = 4096
_NOTE_MAX = _SIZE - _HEAD.size
_BOARD: dict[str, object] = {}  # "page" and "pid" (the worker's) in the worker only
#: what the parent passes on to the worker (a CI job's cancel or timeout, a ``kill``;
#: the platform's, of these)
_PASSED = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT")
                if hasattr(signal, n))  # fmt: skip
_WATCHED = {getattr(signal, "SIGCHLD", signal.SIGINT), *_PASSED}
#: ``si_code`` of a signal the kernel sent (a terminal's Ctrl-C, to its whole foreground
#: process group: the worker has it already); a process's ``kill`` is SI_USER (0)
_SI_KERNEL = 0x80
_PR_SET_PDEATHSIG = 1  # prctl(2): the signal a process gets when its parent ends


def verdict(code: int) -> None:
    """The worker's exit code, said to the waiting parent (in the worker only; elsewhere,
    and in any process the worker forks, nothing)."""
    page = _page()
    if page is not None:
        _, _, length = _HEAD.unpack_from(page, 0)
        _HEAD.pack_into(page, 0, _MAGIC, int(code), length)


def note(text: str) -> None:
    """What the worker is about to do that may end it, a phrase shown after the exit code
    if it does ("while importing ...")."""
    page = _page()
    if page is not None:
        data = text.encode("utf-8", "replace")[:_NOTE_MAX]
        magic, code, _ = _HEAD.unpack_from(page, 0)
        page[_HEAD.size : _HEAD.size + len(data)] = data
        _HEAD.pack_into(page, 0, magic, code, len(data))


def _page() -> mmap.mmap | None:
    page = _BOARD.get("page")
    if not isinstance(page, mmap.mmap) or _BOARD.get("pid") != os.getpid():
        return None
    return page


def supervised(work: Callable[[], NoReturn], command: str) -> NoReturn:
    """Run ``work`` (which ends the process with the command's exit code, saying it to
    :func:`verdict`) in a forked worker, and end this process with its verdict."""
    wanted = os.environ.get("LDMSIM_SUPERVISE", "1").strip() or "1"
    if wanted not in ("0", "1"):
        print(
            f"ldmsim: error: LDMSIM_SUPERVISE={os.environ['LDMSIM_SUPERVISE']!r}: allowed 1 "
            "(the default: the command in a worker whose verdict is the exit code) or 0 (in "
            "this process)",
            file=sys.stderr,
        )
        _end(2)
    if (
        wanted == "0"
        or not hasattr(os, "fork")
        or not hasattr(signal, "pthread_sigmask")
        or sys.gettrace() is not None
        or sys.getprofile() is not None
    ):
        work()
    flushed()  # nothing buffered is written twice, by both processes
    # a SIGCHLD the parent's parent ignored (inherited through exec) reaps the worker
    # unseen: the parent waits for it by that signal
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
    # the signals the parent waits for, held from before the fork: none is lost
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, _WATCHED)
    parent = os.getpid()
    try:
        page = mmap.mmap(-1, _SIZE)
        pid = os.fork()
    except OSError:  # no page or no process to be had (a process limit): run it here
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        work()
    if pid == 0:
        _worker(work, page, parent, mask)
    _wait(pid, page, command)


def _worker(
    work: Callable[[], NoReturn], page: mmap.mmap, parent: int, mask: set[int | signal.Signals]
) -> NoReturn:
    """The forked worker: ``work``, and an exit with a verdict whatever happens."""
    _BOARD.update(page=page, pid=os.getpid())
    try:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a Ctrl-C held till now: here
        _die_with(parent)
        work()
    except SystemExit as stop:
        if _said(page):  # leave()'s own, to wait for someone else's threads: the
            raise  # interpreter's exit joins them and runs the exit handlers
        _end(_exit_code(stop))  # argparse's (--help, --version, a usage error)
    except KeyboardInterrupt:  # Ctrl-C before the command's own handling
        print("ldmsim: interrupted", file=sys.stderr)
        _end(130)
    except BaseException as exc:  # work ends the process itself: not here, but never on
        if os.environ.get("LDMSIM_DEBUG"):  # sim.cli's internal error, raised to be seen
            traceback.print_exc()
            _end(1)
        print(f"ldmsim: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        _end(3)
    _end(3)


def _said(page: mmap.mmap) -> bool:
    return bool(_HEAD.unpack_from(page, 0)[0] == _MAGIC)


def _die_with(parent: int) -> None:
    """End the worker when the parent ends first (a ``kill -9`` of the process the shell
    started: nothing can be passed on then). Linux's parent-death signal; elsewhere the
    worker runs on to its end."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            return
        if os.getppid() != parent:  # it ended before the signal was asked for
            os._exit(128 + signal.SIGKILL)


def _exit_code(stop: SystemExit) -> int:
    """The exit code the interpreter gives a ``SystemExit`` (its message said, then 1)."""
    if stop.code is None:
        return 0
    if isinstance(stop.code, int):
        return stop.code
    print(stop.code, file=sys.stderr)
    return 1


def flushed() -> bool:
    """Flush stdout and stderr; False where one cannot be written (a full disk). A reader
    that went away (``| head``) is no failure of ours."""
    ok = True
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except BrokenPipeError:
            pass
        except (OSError, ValueError):
            ok = False
    return ok


def _end(code: int) -> NoReturn:
    """Flush, say the verdict (120 for a success whose output could not be written, as the
    interpreter's own exit) and end."""
    if not flushed():
        code = code or 120
    verdict(code)
    os._exit(code)


def _wait(pid: int, page: mmap.mmap, command: str) -> NoReturn:
    """The parent: wait for the worker, pass signals on, end as it said."""
    passed: list[int] = []
    if hasattr(signal, "sigwaitinfo"):
        while True:
            info = signal.sigwaitinfo(_WATCHED)
            if info.si_signo == signal.SIGCHLD:
                done, status = os.waitpid(pid, os.WNOHANG)
                if done == pid:
                    break
                continue
            if info.si_signo == signal.SIGINT and info.si_code == _SI_KERNEL:
                continue  # the terminal's Ctrl-C, which the worker has too
            _pass_on(pid, info.si_signo, passed)
    else:  # no siginfo: Ctrl-C is the terminal's, the others are passed on
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        for sig in _PASSED[1:]:
            signal.signal(sig, lambda signum, frame: _pass_on(pid, signum, passed))
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _WATCHED)
        _, status = os.waitpid(pid, 0)  # retried by Python when a signal interrupts it
    magic, code, length = _HEAD.unpack_from(page, 0)
    if magic == _MAGIC:
        os._exit(code)
    if passed:
        os._exit(128 + passed[-1])
    line, code = _lost(status, command, page[_HEAD.size : _HEAD.size + length])
    sys.stderr.write(line + "\n")
    sys.stderr.flush()
    os._exit(code)


def _pass_on(pid: int, signum: int, passed: list[int]) -> None:
    passed.append(signum)
    with contextlib.suppress(ProcessLookupError):  # ended already
        os.kill(pid, signum)


def _lost(status: int, command: str, last: bytes) -> tuple[str, int]:
    """The line that says the worker ended without its verdict, and the exit code: a
    signal's 128 + its number (a crash, or a kill from outside: an out-of-memory kill is
    137), else ``PLUGIN_EXIT`` (code it ran ended the process: ``os._exit``)."""
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        try:
            name = signal.Signals(sig).name
        except ValueError:
            name = str(sig)
        how, why, code = f"killed by {name}", "a crash, or a kill from outside", 128 + sig
    else:
        how = f"exit code {os.waitstatus_to_exitcode(status)}"
        why, code = "code it ran ended the process (os._exit)", PLUGIN_EXIT
    doing = last.decode("utf-8", "replace")
    at = f" {doing}" if doing else ""
    return (
        f"ldmsim: error: `ldmsim {command}` ended before it was done ({how}, no verdict){at}: "
        f"{why}; this is no pass (exit {code})"
    ), code

"""A run with someone else's code in a process of its own: whatever the plugin does, the
exit is ldmsim's.

The guards (:mod:`sim.run.plugins`) catch every exception a plugin raises, ``sys.exit``
included; what no guard in the process can catch is a plugin that ends the process itself
(``os._exit(0)``, a native crash) or that hangs with the signals ignored. ``ldmsim run``
and ``check`` therefore drive a scenario with plugins in a forked child (the parent keeps
nothing but a pipe): the child runs it as :func:`sim.run.runner.run_scenario` does and
sends back its metrics, or the error it raised; the parent

- takes a child that ends without a word as the plugin's error (exit 4, naming it and
  the exit code or signal);
- kills a child that passes ``--timeout`` by ``TIMEOUT_GRACE`` (its own deadline comes
  first) and says which scenario and plugins it was;
- on Ctrl-C, stops the child and is interrupted itself.

A fork costs a few milliseconds (``bench/plugins.py``); runs of built-in parts stay in
the process.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim.config.errors import PluginRunError, RunTimeoutError, UserError
from sim.config.scenario import plugin_names

TIMEOUT_GRACE = 5.0  # [s] past --timeout before the child is killed (its own check first)


@dataclass(frozen=True)
class Isolated:
    """What an isolated run sends back: its metrics and how far it went."""

    metrics: dict[str, Any]
    seconds: float  # [s] simulated
    metres: float  # [m] driven along the route
    extra: Any = None  # what ``then`` made of the run in the child


def _child(
    conn: Any, sc: Any, timeout: float | None, output: Path | None, force: bool,
    road: Any = None, then: Any = None,
) -> None:  # fmt: skip
    from sim.run.runner import run_scenario, strict_json

    code = 0
    try:
        run = run_scenario(sc, timeout=timeout, output=output, force=force, road=road)
        r = run.result
        seconds, metres = float(r.t[-1]), float(r.s[-1] - r.s[0])
        extra = then(run) if then is not None else None
        conn.send(("ok", strict_json(run.metrics), seconds, metres, extra))
    except BaseException as exc:  # every way out is said to the parent
        if isinstance(exc, SystemExit):  # as main() says it in the process: the plugin's
            exc = PluginRunError(
                f"error: sys.exit({exc.code!r}) was called during the run (by a plugin or a "
                "library it uses): ldmsim ends its own process"
            )
        frames = getattr(exc, "frames", "")
        kind = type(exc) if isinstance(exc, (UserError, PluginRunError)) else None
        try:
            conn.send(("error", kind, str(exc), frames, type(exc).__name__))
        except Exception:  # an error that does not pickle: its words still go
            conn.send(("error", None, str(exc), frames, type(exc).__name__))
        code = 1
    finally:
        conn.close()
        for stream in (sys.stdout, sys.stderr):  # what the plugin printed, then the end
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(code)  # the child's own end: no atexit, no finalizer of the parent's


def run_isolated(
    sc: Any, *, timeout: float | None = None, output: str | Path | None = None,
    force: bool = False, road: Any = None, then: Any = None,
) -> Isolated:  # fmt: skip
    """``run_scenario`` of ``sc`` in a forked child (the module docstring); ``road`` its
    road, already built; ``then(run)``, called in the child, makes :attr:`Isolated.extra`
    (something that pickles: what the caller needs of the record)."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    target = Path(output).absolute() if output is not None else None
    before = _stages(target)
    recv, send = ctx.Pipe(duplex=False)
    child = ctx.Process(
        target=_child, args=(send, sc, timeout, target, force, road, then), daemon=True
    )
    child.start()
    send.close()
    message: Any = None
    try:
        wait = None if timeout is None else timeout + TIMEOUT_GRACE
        message = recv.recv() if recv.poll(wait) else "late"
    except EOFError:  # it ended without a word
        message = None
    except BaseException:  # Ctrl-C: the child goes too, and what it left
        _stop(child)
        _remove_stages(target, before)
        raise
    finally:
        recv.close()
    if message == "late":
        _stop(child)  # first: a child still running may be moving the run into place
    child.join()
    if message is None or message == "late" or message[0] != "ok":
        _remove_stages(target, before)  # a child that died leaves its staging folder
    if message == "late":
        raise RunTimeoutError(
            f"{sc.source or sc.name}: run abandoned after {timeout:g} s: timeout (the "
            f"{plugin_names(sc)} did not return; its process was killed)"
        )
    if message is None:
        code = child.exitcode
        how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        raise PluginRunError(
            f"error in {plugin_names(sc)}: the run's process ended ({how}) before the run did: a "
            "plugin must not end the process"
        )
    if message[0] == "ok":
        return Isolated(message[1], message[2], message[3], message[4])
    _, kind, text, frames, name = message
    if name == "KeyboardInterrupt":  # the user's Ctrl-C reached the child first
        raise KeyboardInterrupt
    if kind is PluginRunError:
        raise PluginRunError(text, frames)
    if kind is not None:
        raise kind(text)
    raise RuntimeError(f"{name}: {text}")  # an ldmsim bug in the child: exit 3, as in-process


def _stop(child: Any) -> None:
    if child.is_alive():
        with contextlib.suppress(ProcessLookupError):
            os.kill(child.pid, signal.SIGKILL)
    child.join(1.0)


def _stages(target: Path | None) -> set[Path]:
    """The staging folders of a run into ``target`` there are now (``.<name>.*``)."""
    if target is None or not target.parent.is_dir():
        return set()
    return set(target.parent.glob(f".{target.name}.*"))


def _remove_stages(target: Path | None, before: set[Path]) -> None:
    """Removes the staging folders a dead child left; an earlier run it had moved aside
    (``.<name>.old-<pid>``, :func:`sim.run.runner._replace`) is put back where the new one
    did not arrive."""
    import shutil

    for stage in sorted(_stages(target) - before):
        if ".old-" in stage.name and target is not None and not target.exists():
            os.replace(stage, target)
        else:
            shutil.rmtree(stage, ignore_errors=True)

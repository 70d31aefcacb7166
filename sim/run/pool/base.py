"""The pool seam: the :class:`WorkerPool` protocol, its errors and limits (the contract
is in :mod:`sim.run.pool`)."""

from __future__ import annotations

import os
from collections.abc import Callable, Sized
from typing import Any, Protocol, Self

from sim.config.errors import SweepError, UserError

EXECUTORS = ("local", "dask")
MAX_CLUSTER_WORKERS = 1024  # dask workers a batch keeps busy at once
DASK_CONNECT_TIMEOUT = 10.0  # [s] for a running scheduler to answer --scheduler


class WorkerLostError(UserError):
    """A worker process died while it ran a call."""

    def __init__(self, tag: Any) -> None:
        super().__init__(f"a worker process died while it ran {tag} (killed, or out of memory?)")
        self.tag = tag


class PoolError(SweepError):
    """A pool that cannot be opened (a bad ``--workers``, a scheduler that does not answer)."""


class WorkerPool(Protocol):
    """Runs calls somewhere and gives their values back as they finish."""

    workers: int

    def __enter__(self) -> Self: ...

    def __exit__(self, kind: object, *exc: object) -> None: ...

    @property
    def in_flight(self) -> int:
        """Calls submitted and not yet given back."""
        ...

    def submit(self, tag: Any, fn: Callable[..., Any], *args: Any) -> None:
        """Queue ``fn(*args)`` under ``tag``."""
        ...

    def done(self) -> list[tuple[Any, Any]]:
        """Block until at least one call has finished; its ``(tag, value)`` pairs."""
        ...

    def close(self, abort: bool = False) -> None:
        """Stop the workers (``abort``: kill the calls still going, not wait for them)."""
        ...


def max_local_workers() -> int:
    """Local processes a batch may start: four per core (more only wait for a core, and
    each forked worker costs memory: ``--workers 99999999`` once forked until the machine's
    memory ran out)."""
    return 4 * (os.cpu_count() or 1)


def check_workers(workers: int, executor: str) -> None:
    """``--workers``: 1 to four per core here, 1 to MAX_CLUSTER_WORKERS on dask."""
    top = MAX_CLUSTER_WORKERS if executor == "dask" else max_local_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= top:
        cores = os.cpu_count()
        where = "dask workers" if executor == "dask" else f"local processes ({cores} cores)"
        raise PoolError(f"--workers {workers}: allowed 1 to {top} {where}")


def ignore_interrupts() -> None:
    """A worker process's initializer: Ctrl-C is the parent's to handle (one line, its
    finished rows kept), not every worker's traceback."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


class PoolBase:
    """What every backend shares: the ``with`` block (leaving it on an error aborts the
    calls still going) and ``in_flight``, the calls out (``_pending``: a backend's
    container of them, one entry per call)."""

    _pending: Sized

    def __enter__(self) -> Self:
        return self

    def __exit__(self, kind: object, *exc: object) -> None:
        self.close(abort=kind is not None)

    @property
    def in_flight(self) -> int:
        """Calls submitted and not yet given back by ``done``."""
        return len(self._pending)

    def close(self, abort: bool = False) -> None:
        """Let the workers go (``abort``: kill the calls still going)."""
        raise NotImplementedError


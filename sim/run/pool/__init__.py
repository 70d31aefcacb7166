"""Where batch work runs: one seam, :class:`WorkerPool`, and one small module per backend
(this process: :mod:`.inline`; local processes: :mod:`.local`; dask: :mod:`.cluster`).
Sweeps, searches, node searches and ``evaluate`` all hand their work to one.

The contract, for every backend:

- **Submit and collect.** :meth:`WorkerPool.submit` ``(tag, fn, *args)`` queues
  ``fn(*args)``; :meth:`WorkerPool.done` blocks until at least one call has finished and
  gives back its ``(tag, value)`` pairs (an empty list when nothing is out). ``fn`` and
  ``args`` must pickle for the process and dask backends; ``fn`` is a module-level
  function.
- **Order.** ``done`` gives calls back in the order they finished, not the order they
  were submitted (the inline backend runs them in submission order, one per ``done``).
  A caller that needs an order (a search tells its sampler in trial order) keeps it.
- **Errors.** A call's exception is raised from ``done`` in the parent. Batch tasks catch
  their own (a failed run is a row), so an exception here is a bug or a Ctrl-C.
- **A lost worker.** A local worker process that dies (killed, out of memory,
  ``os._exit``) raises :class:`WorkerLostError` naming the tag; the pool is then broken and
  the caller stops (a sweep keeps its rows; ``--resume`` goes on). Dask reschedules the
  work of a worker it loses on another, so there a dead worker costs time, not rows.
- **Ctrl-C.** Worker processes ignore SIGINT (:func:`ignore_interrupts`): the parent
  gets it, and leaving the ``with`` block on it (or any error) kills the calls still
  going instead of waiting for them.
- **Timeouts.** The pool has none: each task carries its own deadline (a run's
  ``--timeout`` is enforced inside the worker, where the run is), so a slow call ends
  as a row that says so, and the pool never has to kill one.
- **Fork before threads.** The process pool forks its workers when it opens, before
  the caller starts threads (a search's database writer): a child forked while a
  thread holds a lock would wait forever.

May import: ``sim.config``, the standard library and ``distributed``; nothing of the run.
"""

from __future__ import annotations

from sim.run.pool.base import (
    DASK_CONNECT_TIMEOUT,
    EXECUTORS,
    MAX_CLUSTER_WORKERS,
    PoolError,
    WorkerLostError,
    WorkerPool,
    check_workers,
    ignore_interrupts,
    max_local_workers,
)

__all__ = [
    "DASK_CONNECT_TIMEOUT",
    "EXECUTORS",
    "MAX_CLUSTER_WORKERS",
    "PoolError",
    "WorkerLostError",
    "WorkerPool",
    "check_workers",
    "ignore_interrupts",
    "max_local_workers",
    "open_pool",
]


def open_pool(workers: int, executor: str = "local", scheduler: str | None = None) -> WorkerPool:
    """The pool of ``--workers``/``--executor``/``--scheduler``: this process for one local
    worker, a process pool for more, dask (a ``LocalCluster`` of ``workers``, or a running
    scheduler by address)."""
    check_workers(workers, executor)
    if executor == "dask":
        from sim.run.pool.cluster import DaskPool

        return DaskPool(workers, scheduler)
    if workers > 1:
        from sim.run.pool.local import ProcessPool

        return ProcessPool(workers)
    from sim.run.pool.inline import InlinePool

    return InlinePool()

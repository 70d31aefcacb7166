"""Local worker processes: a ``ProcessPoolExecutor`` forked when it opens."""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from sim.run.pool.base import PoolBase, WorkerLostError, ignore_interrupts


class ProcessPool(PoolBase):
    """:class:`sim.run.pool.WorkerPool` on ``workers`` local processes."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._pending: dict[Future[Any], Any] = {}  # future -> tag
        self._pool: ProcessPoolExecutor | None = ProcessPoolExecutor(
            max_workers=workers, initializer=ignore_interrupts
        )
        # fork every worker now, before the caller starts threads of its own (a search's
        # database writer): a child forked while a thread holds a lock waits forever
        self._pool.submit(os.getpid).result()

    def submit(self, tag: Any, fn: Callable[..., Any], *args: Any) -> None:
        assert self._pool is not None, "the pool is closed"
        self._pending[self._pool.submit(fn, *args)] = tag

    def done(self) -> list[tuple[Any, Any]]:
        if not self._pending:
            return []
        finished, _ = wait(list(self._pending), return_when=FIRST_COMPLETED)
        out = []
        for f in finished:
            tag = self._pending.pop(f)
            try:
                out.append((tag, f.result()))
            except BrokenProcessPool:
                raise WorkerLostError(tag) from None
        return out

    def close(self, abort: bool = False) -> None:
        if self._pool is None:
            return
        if abort:
            # the executor has no public way to stop its workers before Python 3.14
            for proc in list(getattr(self._pool, "_processes", {}).values()):
                proc.kill()
        self._pool.shutdown(wait=not abort, cancel_futures=True)
        self._pool = None
        self._pending.clear()

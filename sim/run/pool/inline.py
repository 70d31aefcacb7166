"""The pool of one: each call runs in this process, in submission order, one per
:meth:`InlinePool.done` (a one-worker batch, a node search whose cost lives here)."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

from sim.run.pool.base import PoolBase


class InlinePool(PoolBase):
    """:class:`sim.run.pool.WorkerPool` in this process."""

    def __init__(self) -> None:
        self.workers = 1
        self._pending: deque[tuple[Any, Callable[..., Any], tuple[Any, ...]]] = deque()

    def submit(self, tag: Any, fn: Callable[..., Any], *args: Any) -> None:
        self._pending.append((tag, fn, args))

    def done(self) -> list[tuple[Any, Any]]:
        if not self._pending:
            return []
        tag, fn, args = self._pending.popleft()
        return [(tag, fn(*args))]

    def close(self, abort: bool = False) -> None:
        self._pending.clear()

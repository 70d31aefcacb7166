"""The pool of one: each call runs in this process, in submission order, one per
:meth:`InlinePool.done` (a one-worker batch, a node search whose cost lives here)."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any, Self


class InlinePool:
    """:class:`sim.run.pool.WorkerPool` in this process."""

    def __init__(self) -> None:
        self.workers = 1
        self._queue: deque[tuple[Any, Callable[..., Any], tuple[Any, ...]]] = deque()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, kind: object, *exc: object) -> None:
        self.close(abort=kind is not None)

    @property
    def in_flight(self) -> int:
        return len(self._queue)

    def submit(self, tag: Any, fn: Callable[..., Any], *args: Any) -> None:
        self._queue.append((tag, fn, args))

    def done(self) -> list[tuple[Any, Any]]:
        if not self._queue:
            return []
        tag, fn, args = self._queue.popleft()
        return [(tag, fn(*args))]

    def close(self, abort: bool = False) -> None:
        self._queue.clear()

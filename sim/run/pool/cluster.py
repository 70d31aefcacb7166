"""Dask (``distributed``): a ``LocalCluster`` of its own, or a running scheduler by
address (a SLURM cluster's, say). Dask moves the work of a worker it loses to another."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import sim.run.pool.base as base
from sim.run.pool.base import PoolBase, PoolError


class DaskPool(PoolBase):
    """:class:`sim.run.pool.WorkerPool` on a dask cluster."""

    def __init__(self, workers: int, scheduler: str | None = None) -> None:
        from distributed import Client, LocalCluster

        self.workers = workers
        self._pending: dict[Any, Any] = {}  # future -> tag
        self._cluster: Any = None
        if scheduler:
            try:
                self._client: Any = Client(scheduler, timeout=f"{base.DASK_CONNECT_TIMEOUT:g}s")
            except (OSError, TimeoutError) as exc:
                raise PoolError(
                    f"--scheduler {scheduler}: no dask scheduler answers there ({exc})"[:300]
                ) from None
            except (ValueError, TypeError) as exc:  # distributed's own parse of the address
                raise PoolError(
                    f"--scheduler {scheduler!r}: not a scheduler address, e.g. "
                    f"tcp://host:8786 ({exc})"[:300]
                ) from None
        else:
            self._cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            )
            self._client = Client(self._cluster)

    def submit(self, tag: Any, fn: Callable[..., Any], *args: Any) -> None:
        assert self._client is not None, "the pool is closed"
        self._pending[self._client.submit(fn, *args, pure=False)] = tag

    def done(self) -> list[tuple[Any, Any]]:
        if not self._pending:
            return []
        from distributed import wait as dask_wait

        finished = dask_wait(list(self._pending), return_when="FIRST_COMPLETED").done
        out = []
        for f in finished:
            out.append((self._pending.pop(f), f.result()))
            f.release()  # the value is the caller's now: the scheduler may forget it
        return out

    def close(self, abort: bool = False) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None
        self._pending.clear()

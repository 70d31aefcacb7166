"""The worker-pool seam: one conformance suite run against every backend."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from sim.run.pool import PoolError, WorkerLostError, WorkerPool, check_workers, open_pool
from sim.run.pool.cluster import DaskPool
from sim.run.pool.inline import InlinePool
from sim.run.pool.local import ProcessPool

# The calls a dask worker runs are builtins (pow, int): a worker process imports a call by
# name, and this test module is not importable there.


def die(x: int) -> int:
    os._exit(3)


def hang(pid_file: str) -> int:
    Path(pid_file).write_text(str(os.getpid()))
    time.sleep(60.0)
    return 0


BACKENDS: dict[str, Callable[[], WorkerPool]] = {
    "inline": InlinePool,
    "local": lambda: ProcessPool(2),
    "dask": lambda: DaskPool(2),
}
PARAMS = [
    pytest.param("inline"),
    pytest.param("local"),
    pytest.param("dask", marks=pytest.mark.slow),  # a LocalCluster takes seconds to start
]


@pytest.mark.parametrize("backend", PARAMS)
def test_every_call_comes_back_once_under_its_tag(backend: str) -> None:
    with BACKENDS[backend]() as pool:
        assert pool.done() == [] and pool.in_flight == 0
        for i in range(7):
            pool.submit(("t", i), pow, i, 2)
        assert pool.in_flight == 7
        back: dict[tuple[str, int], int] = {}
        while pool.in_flight:
            got = pool.done()
            assert got, "done() gave nothing back while calls were out"
            for tag, value in got:
                assert tag not in back
                back[tag] = value
        assert back == {("t", i): i * i for i in range(7)}


@pytest.mark.parametrize("backend", PARAMS)
def test_a_calls_exception_is_raised_in_the_parent(backend: str) -> None:
    with BACKENDS[backend]() as pool:
        pool.submit(1, int, "no 5")
        with pytest.raises(ValueError, match="'no 5'"):
            while pool.in_flight:
                pool.done()


def test_inline_runs_in_submission_order_one_per_done() -> None:
    pool = InlinePool()
    for i in (3, 1, 2):
        pool.submit(i, pow, i, 2)
    assert [pool.done() for _ in range(3)] == [[(3, 9)], [(1, 1)], [(2, 4)]]


def test_a_dead_local_worker_is_named_by_its_tag() -> None:
    with ProcessPool(2) as pool:
        pool.submit("run-17", die, 0)
        with pytest.raises(WorkerLostError, match="died while it ran run-17"):
            while pool.in_flight:
                pool.done()


def test_leaving_on_an_error_kills_the_calls_still_going(tmp_path: Path) -> None:
    pid_file = tmp_path / "pid"
    with pytest.raises(RuntimeError, match="stop"), ProcessPool(1 + 1) as pool:
        pool.submit("slow", hang, str(pid_file))
        while not pid_file.exists():
            time.sleep(0.01)
        raise RuntimeError("stop")
    pid = int(pid_file.read_text())
    for _ in range(500):  # killed, not waited for: the call had 60 s to go
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.01)
    else:
        pytest.fail(f"worker {pid} still runs after the pool was left on an error")


def test_the_factory_picks_the_backend_and_checks_workers() -> None:
    assert isinstance(open_pool(1), InlinePool)
    with open_pool(2) as pool:
        assert isinstance(pool, ProcessPool) and pool.workers == 2
    for bad in (0, -1, True, 10**8):
        with pytest.raises(PoolError, match=f"--workers {bad}: allowed 1 to"):
            open_pool(bad)  # type: ignore[arg-type]
    check_workers(1024, "dask")
    with pytest.raises(PoolError, match="allowed 1 to 1024 dask workers"):
        check_workers(1025, "dask")

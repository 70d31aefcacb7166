"""What a trial is: the two kinds of search side by side, each a :class:`TrialKind`.

- :class:`ScenarioTrials`: a trial's parameters set on the base scenario (and its
  generated road), run closed-loop on the worker pool, one row per run as a sweep's.
- :class:`NodeTrials`: a trial's node distances fitted to a drive's windows (the paper's
  ref. [25]); the cost is built once, here, so the trials run in this process.

The engine (:mod:`sim.batch.search.engine`) knows neither: it asks a kind for a trial's
call and hands it to the kind's pool; :func:`trial_row` turns what comes back into the
search's row.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from sim.batch.search.spec import NODE_METRIC, NodeTask, SearchError, SearchSpec
from sim.batch.sweep import build_run, execute
from sim.run.pool import WorkerPool, check_workers, open_pool
from sim.run.pool.inline import InlinePool


class TrialKind(Protocol):
    """A kind of trial: where its trials run and what each one calls."""

    #: whether the trials drawn depend on the worker count (a note when a resume differs)
    varies_with_workers: bool

    def pool(self) -> WorkerPool:
        """The pool the trials run on (opened once for the search)."""
        ...

    def call(self, params: dict[str, Any]) -> tuple[Callable[..., Any], tuple[Any, ...]]:
        """The function and arguments of a trial (a UserError: an invalid combination)."""
        ...

    def start(self) -> dict[str, Any] | None:
        """The first trial's parameters, where the kind has a start (None: the sampler's)."""
        ...


class ScenarioTrials:
    """Trials that are closed-loop runs of the base scenario, on local processes or dask."""

    varies_with_workers = True

    def __init__(self, spec: SearchSpec, workers: int, executor: str, scheduler: str | None):
        from sim.config.scenario import runs_foreign_code

        self.spec = spec
        self.workers, self.executor, self.scheduler = workers, executor, scheduler
        # one local worker is this process: a plugin's trial goes in a child of its own
        self.alone = executor == "local" and workers == 1 and runs_foreign_code(spec.base)

    def pool(self) -> WorkerPool:
        return open_pool(self.workers, self.executor, self.scheduler)

    def call(self, params: dict[str, Any]) -> tuple[Callable[..., Any], tuple[Any, ...]]:
        run = build_run(self.spec.base, self.spec.base_path, params, self.spec.road)
        return execute, (run, self.spec.timeout, self.alone)

    def start(self) -> dict[str, Any] | None:
        return None


class NodeTrials:
    """Node-distance trials, evaluated here one at a time (each is ~0.5 ms per window; the
    windows are built once, when the kind is made)."""

    varies_with_workers = False

    def __init__(self, spec: SearchSpec) -> None:
        assert spec.nodes is not None
        self.task = spec.nodes
        self.keys = [p.key for p in spec.space]
        self.cost = node_cost(self.task)
        self.before = self.cost.mean(np.array(self.task.initial))[1]  # windows fitted at start

    def pool(self) -> WorkerPool:
        return InlinePool()

    def call(self, params: dict[str, Any]) -> tuple[Callable[..., Any], tuple[Any, ...]]:
        return node_trial, (self.cost, self.before, self.task.distances(params))

    def start(self) -> dict[str, Any] | None:
        """Where ``optimize-nodes`` starts: the task's initial distances."""
        return {k: self.task.initial[int(k.rsplit(".", 1)[1])] for k in self.keys}


def trial_kind(spec: SearchSpec, workers: int, executor: str, scheduler: str | None) -> TrialKind:
    """The kind of ``spec``'s trials (a node search's reads its drive now)."""
    if spec.nodes is not None:
        return NodeTrials(spec)
    return ScenarioTrials(spec, workers, executor, scheduler)


def check_pool(spec: SearchSpec, workers: int, executor: str) -> None:
    """``--workers`` and ``--executor`` checked before anything is written (a node search
    runs here, whatever they say)."""
    if spec.nodes is None:
        check_workers(workers, executor)


def node_cost(task: NodeTask) -> Any:
    """The cost function of a node search (:class:`sim.study.calibrate.NodeCost`): its
    windows read the drive, once per search."""
    from sim.config import drive_file as drive_io
    from sim.study.calibrate import NodeCost
    from sim.world.road import Road

    drive = drive_io.load(task.drive)
    net = task.map or drive.map
    if net is None:
        raise SearchError(f'{task.drive}: the drive names no map; give map = "NET"')
    road = Road.from_net(net, task.direction or drive.direction or "forward")
    try:
        return NodeCost(road, drive, task.window, task.step, task.cost, None, task.max_windows)  # type: ignore[arg-type]
    except ValueError as exc:
        raise SearchError(str(exc)) from None


def node_trial(cost: Any, before: int, d: tuple[float, ...]) -> dict[str, Any]:
    """One node-distance trial's row: the mean fit cost over the windows, or why the
    distances fail (infeasible, or fitting fewer windows than the start)."""
    t0 = time.monotonic()
    arr = np.array(d)
    row: dict[str, Any] = {"key": "", "node_distances": json.dumps(list(d))}
    why = cost.feasible(arr)
    mean, fitted = (math.inf, 0) if why else cost.mean(arr)
    if not why and fitted < before:
        why = f"the fit fails in {before - fitted} more windows than at the start"
    row.update(
        {
            "status": "failed" if why else "ok",
            "error": why,
            "end_reason": "invalid" if why else "completed",
        }
    )
    row[NODE_METRIC] = None if why else mean
    row["windows_fitted"] = fitted
    row["elapsed_s"] = time.monotonic() - t0
    return row


def trial_row(
    spec: SearchSpec, number: int, params: dict[str, Any], row: dict[str, Any]
) -> dict[str, Any]:
    """A run's row as a search row: the trial number, its parameters and objective."""
    out = dict(row)
    out["scenario_key"] = row.get("key", "")
    out["key"] = f"trial-{number:06d}"
    out["trial"] = number
    for k, v in params.items():
        out[f"axis.{k}"] = json.dumps(v)
    out["objective"] = None
    if out.get("status") == "ok":
        try:
            metrics = dict(row)
            metrics["curves"] = json.loads(row.get("curves") or "[]")
            out["objective"] = spec.objective.value(metrics)
        except (KeyError, ValueError) as exc:
            out["status"] = "failed"
            out["error"] = f"objective: {str(exc).strip(chr(39) + chr(34))}"
        else:
            if not math.isfinite(out["objective"]):
                out["status"] = "failed"
                out["error"] = f"objective: {spec.objective.metric} is not finite"
                out["objective"] = None
    return out

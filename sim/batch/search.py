"""Where a planner fails: an adaptive search over a scenario's keys and generated roads.

A search file has the form of a sweep file, ``[search]`` for ``[sweep]`` and ``[space]``
for ``[axes]``::

    [search]
    name = "smooth_worst_road"
    base = "../m62_ldm_smooth_pure_pursuit.toml"      # relative to this file
    objective = { metric = "min_border_distance_m", direction = "minimize" }
    trials = 200
    seed = 0
    sampler = "tpe"                 # tpe | cmaes | random | grid
    timeout = 300                   # [s] per trial
    worst = 5                       # trials kept in DIR/worst/
    bound = "min_border_distance_m >= 0.2"   # drawn on the report's map (optional)

    [road]                          # fixed options of the generated road (optional)
    length = 2000.0

    [space]
    "speed.value" = { low = 15.0, high = 30.0 }
    "planner.period" = { low = 5, high = 60, step = 1 }
    "road.radius_min" = { low = 60.0, high = 400.0, log = true }
    "controller.kind" = { choices = ["pure_pursuit", "stanley"] }

The objective is any numeric key of ``metrics.json`` (``curves.N.<metric>`` for a curve)
to minimise or maximise, or a bound to break: ``objective = { violate =
"min_border_distance_m >= 0.2" }`` minimises the bound's robustness (how far it holds;
negative where it is broken) and, with ``stop_at_first = true``, stops at the first
counter-example. optuna does the sampling, keeps the state (``DIR/study.db``, SQLite) and
rates the parameters (its default importance evaluator).

Determinism: at most ``W`` trials are out at once (:func:`window`: twice the workers, so
that none waits for the parent between two trials); trial ``n + W`` is asked right after
trial ``n`` is told, and trials are told in their order, so the sampler sees the same
history whichever worker finishes first: the same file, seed and worker count give the
same trials. The sampler works on a copy of the study in memory; a thread writes each
trial to ``study.db`` as it is asked and told (:class:`Mirror`). Every finished trial is
a row like a sweep's (``DIR/runs/``, flushed at once); a killed search resumes
(``--resume``) by running the trials it had asked for and not told (a row already
written is taken, not run again), then goes on.
"""

from __future__ import annotations

import contextlib
import json
import math
import shutil
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sim.batch.sweep import (
    RowStore,
    Workers,
    _known_key,
    _lock,
    build_run,
    check_workers,
    done_keys,
    load_rows,
    read_base,
    road_table,
)
from sim.config.bounds import Bound, metric_value, parse_bounds
from sim.config.catalog import unknown_metric
from sim.config.errors import SweepError, UserError
from sim.config.tomlio import read_toml

SAMPLERS = ("tpe", "cmaes", "random", "grid")
DIRECTIONS = ("minimize", "maximize")
HEAD_KEYS = (
    "name", "base", "objective", "trials", "seed", "sampler", "timeout", "worst",
    "stop_at_first", "bound", "kind",
)  # fmt: skip
#: the keys of a node-distance search (``kind = "nodes"``): a drive instead of a scenario
NODE_KEYS = (
    "name", "kind", "drive", "map", "direction", "window", "step", "cost", "max_windows",
    "initial", "objective", "trials", "seed", "sampler", "bound",
)  # fmt: skip
NODE_METRIC = "node_fit_cost_m"  # the mean fitted-path-to-human distance over the windows
#: keys a resume may change: they do not change what the trials draw
RESUMABLE = ("trials", "worst", "bound", "timeout", "name")
MAX_TRIALS = 100_000
MAX_GRID = 100_000
STUDY = "study.db"
DB_TIMEOUT = 10.0  # [s] a locked study database is waited for this long, then named
LOCK_RETRIES = 6  # the mirror's writes wait this many times more (a second each)


class SearchError(SweepError):
    """A search file or study that cannot be used; the message names the file and key."""


@dataclass(frozen=True)
class Param:
    """One dimension of the space: a range (``low``, ``high``, ``step``, ``log``) or
    ``choices``."""

    key: str
    low: float = 0.0
    high: float = 0.0
    step: float | None = None
    log: bool = False
    choices: tuple[Any, ...] = ()
    integer: bool = False  # low, high and step are integers: an integer parameter

    def distribution(self) -> Any:
        """The optuna distribution of this dimension."""
        import optuna

        if self.choices:
            return optuna.distributions.CategoricalDistribution(list(self.choices))
        if self.integer:
            return optuna.distributions.IntDistribution(
                int(self.low), int(self.high), log=self.log, step=int(self.step or 1)
            )
        return optuna.distributions.FloatDistribution(
            self.low, self.high, log=self.log, step=self.step
        )

    def grid(self) -> list[Any]:
        """Every value of the dimension (the grid sampler's)."""
        if self.choices:
            return list(self.choices)
        n = round((self.high - self.low) / (self.step or 1.0))
        vals = [round(self.low + i * (self.step or 1.0), 12) for i in range(n + 1)]
        return [round(v) for v in vals] if self.integer else [float(v) for v in vals]


@dataclass(frozen=True)
class Objective:
    """What a trial scores: a metric to minimise or maximise, or a bound's robustness."""

    metric: str
    direction: str = "minimize"
    violate: Bound | None = None

    def value(self, metrics: dict[str, Any]) -> float:
        """The trial's objective (KeyError when the metric is not a number of the run)."""
        x = metric_value(metrics, self.metric)
        return x if self.violate is None else robustness(self.violate, x)

    def text(self) -> str:
        """``minimize min_border_distance_m`` or ``violate min_border_distance_m >= 0.2``."""
        if self.violate is not None:
            return f"violate {self.bound_text()}"
        return f"{self.direction} {self.metric}"

    def bound_text(self) -> str:
        """The bound to break (``min_border_distance_m >= 0.2``), or ``''``."""
        b = self.violate
        return "" if b is None else f"{b.key} {b.op} {b.value:g}"


def robustness(bound: Bound, x: float) -> float:
    """How far ``x`` keeps ``bound``: above 0 where it holds, below 0 where it is broken,
    0 at the limit (held by ``>=``, ``<=`` and ``==``; broken by ``>`` and ``<``: see
    :func:`breaks`). ``==`` holds within 1e-12, as in the checks."""
    if bound.op in (">=", ">"):
        return x - bound.value
    if bound.op in ("<=", "<"):
        return bound.value - x
    return 1e-12 - abs(x - bound.value)


def breaks(bound: Bound, r: float) -> bool:
    """Whether a trial of robustness ``r`` breaks ``bound`` (a counter-example)."""
    return r < 0.0 or (r == 0.0 and bound.op in (">", "<"))


@dataclass(frozen=True)
class SearchSpec:
    """A search file, read and checked."""

    name: str
    path: Path
    base_path: Path
    base: dict[str, Any]
    objective: Objective
    space: tuple[Param, ...]
    trials: int = 100
    seed: int = 0
    sampler: str = "tpe"
    timeout: float = 600.0
    worst: int = 5
    stop_at_first: bool = False
    bound: Bound | None = None  # drawn on the report's map
    road: dict[str, Any] | None = None
    #: what a resume compares: everything of the file but the trial budget
    fingerprint: dict[str, Any] = field(default_factory=dict)
    nodes: NodeTask | None = None  # kind = "nodes": the drive whose node fit is searched

    def distributions(self) -> dict[str, Any]:
        """The optuna distributions, by key."""
        return {p.key: p.distribution() for p in self.space}

    def run_of(self, params: dict[str, Any]) -> Any:
        """The run of a trial's parameters (a UserError: the combination is invalid); for a
        node search, its node distances."""
        if self.nodes is not None:
            return self.nodes.distances(params)
        return build_run(self.base, self.base_path, params, self.road)

    def start(self) -> dict[str, Any] | None:
        """The first trial's parameters (a node search starts where optimize-nodes does)."""
        if self.nodes is None:
            return None
        return {p.key: self.nodes.initial[int(p.key.rsplit(".", 1)[1])] for p in self.space}


@dataclass(frozen=True)
class NodeTask:
    """A node-distance search: the drive, its road and the windows' settings
    (:class:`sim.study.calibrate.NodeCost`)."""

    drive: str
    map: str | None = None
    direction: str | None = None
    window: int = 400
    step: int = 400
    cost: str = "paper"
    max_windows: int | None = None
    initial: tuple[float, ...] = (50.0, 100.0, 150.0)

    def distances(self, params: dict[str, Any]) -> tuple[float, ...]:
        """The node distances of a trial: the start, with the searched ones set."""
        d = list(self.initial)
        for k, v in params.items():
            d[int(k.rsplit(".", 1)[1])] = float(v)
        return tuple(d)

    def objective(self) -> Any:
        """The cost function (built once per search: its windows read the drive)."""
        from sim.config import drive_file as drive_io
        from sim.study.calibrate import NodeCost
        from sim.world.road import Road

        drive = drive_io.load(self.drive)
        net = self.map or drive.map
        if net is None:
            raise SearchError(f'{self.drive}: the drive names no map; give map = "NET"')
        road = Road.from_net(net, self.direction or drive.direction or "forward")
        try:
            return NodeCost(road, drive, self.window, self.step, self.cost, None, self.max_windows)  # type: ignore[arg-type]
        except ValueError as exc:
            raise SearchError(str(exc)) from None


class NodeTrials:
    """Node-distance trials, evaluated here one at a time (each is ~0.5 ms per window;
    the windows are built once): the :class:`Workers` interface for a node search."""

    def __init__(self, task: NodeTask) -> None:
        self.cost = task.objective()
        self.before = self.cost.mean(np.array(task.initial))[1]  # windows fitted at the start
        self._queue: list[tuple[int, tuple[float, ...]]] = []

    def __enter__(self) -> NodeTrials:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    @property
    def in_flight(self) -> int:
        return len(self._queue)

    def submit(self, tag: int, d: tuple[float, ...]) -> None:
        self._queue.append((tag, d))

    def done(self) -> list[tuple[int, dict[str, Any]]]:
        if not self._queue:
            return []
        tag, d = self._queue.pop(0)
        t0 = time.monotonic()
        arr = np.array(d)
        row: dict[str, Any] = {"key": "", "node_distances": json.dumps(list(d))}
        why = self.cost.feasible(arr)
        mean, fitted = (math.inf, 0) if why else self.cost.mean(arr)
        if not why and fitted < self.before:
            why = f"the fit fails in {self.before - fitted} more windows than at the start"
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
        return [(tag, row)]


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _param(p: Path, key: str, spec: Any) -> Param:
    where = f"{p}: [space] '{key}'"
    if not isinstance(spec, dict):
        raise SearchError(
            f"{where}: give {{ low = A, high = B }} (with step or log = true), or "
            f"{{ choices = [...] }}; got {spec!r}"[:400]
        )
    if "choices" in spec:
        if set(spec) != {"choices"}:
            raise SearchError(f"{where}: choices stands alone (no low, high, step or log)")
        ch = spec["choices"]
        if not isinstance(ch, list) or not ch or len(ch) > MAX_GRID:
            raise SearchError(f"{where}: choices must be a list of 1 to {MAX_GRID} values")
        if not all(isinstance(c, (str, int, float, bool)) for c in ch) or len(
            {json.dumps(c) for c in ch}
        ) != len(ch):
            raise SearchError(
                f"{where}: choices are distinct numbers, strings or booleans; got {ch!r}"[:400]
            )
        return Param(key, choices=tuple(ch))
    unknown = set(spec) - {"low", "high", "step", "log"}
    if unknown:
        raise SearchError(
            f"{where}: unknown key(s) {sorted(unknown)}; allowed: low, high, step, log, choices"
        )
    low: Any = spec.get("low")
    high: Any = spec.get("high")
    step: Any = spec.get("step")
    log: Any = spec.get("log")
    if not (_number(low) and _number(high)):
        raise SearchError(f"{where}: low and high must be finite numbers; got {low!r}, {high!r}")
    if low >= high:
        raise SearchError(f"{where}: low = {low} must be below high = {high}")
    if log is not None and not isinstance(log, bool):
        raise SearchError(f"{where}: log must be true or false, got {log!r}")
    if log and low <= 0:
        raise SearchError(f"{where}: a log range must stay above 0; got low = {low}")
    if step is not None:
        if not _number(step) or step <= 0:
            raise SearchError(f"{where}: step must be a number above 0, got {step!r}")
        if log:
            raise SearchError(f"{where}: give step or log = true, not both")
        n = (high - low) / step
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise SearchError(
                f"{where}: step {step} does not divide the range [{low}, {high}] ({n:.4g} steps)"
            )
        if n > MAX_GRID:
            raise SearchError(f"{where}: the range holds {n:.0f} steps; at most {MAX_GRID}")
    integer = all(isinstance(v, int) for v in (low, high)) and (
        step is None or isinstance(step, int)
    )
    return Param(
        key, float(low), float(high), None if step is None else float(step), bool(log),
        integer=integer,
    )  # fmt: skip


def _objective(p: Path, spec: Any) -> Objective:
    where = f"{p}: [search] objective"
    if not isinstance(spec, dict):
        raise SearchError(
            f'{where}: give {{ metric = "...", direction = "minimize" }} or '
            f'{{ violate = "metric >= bound" }}; got {spec!r}'[:400]
        )
    if "violate" in spec:
        if set(spec) != {"violate"}:
            raise SearchError(f"{where}: violate stands alone (no metric or direction)")
        text = spec["violate"]
        if not isinstance(text, str):
            raise SearchError(f'{where}: violate = "metric OP number", got {text!r}')
        bound = _bound(p, "objective.violate", text)
        return Objective(bound.key, "minimize", bound)
    unknown = set(spec) - {"metric", "direction"}
    if unknown:
        raise SearchError(
            f"{where}: unknown key(s) {sorted(unknown)}; allowed: metric, direction, violate"
        )
    metric, direction = spec.get("metric"), spec.get("direction", "minimize")
    if not isinstance(metric, str) or not metric:
        raise SearchError(f"{where}: needs metric, a numeric key of metrics.json")
    why = unknown_metric(metric)
    if why is not None:
        raise SearchError(f"{where}: {why}"[:500])
    if direction not in DIRECTIONS:
        raise SearchError(f"{where}: direction = {direction!r}; allowed: {list(DIRECTIONS)}")
    return Objective(metric, direction)


def bound_of(text: str) -> Bound:
    """A bound written ``"metric OP number"`` (a ValueError says what is wrong): the search
    file's ``violate`` and ``bound``, and ``ldmsim report --bound``."""
    parts = text.strip().split(None, 1)
    if len(parts) != 2:
        raise ValueError('write "metric OP number", e.g. "min_border_distance_m >= 0.2"')
    (bound,) = parse_bounds({parts[0]: parts[1]})
    if not math.isfinite(bound.value):
        raise ValueError("the bound must be finite")
    why = unknown_metric(bound.key)
    if why is not None:
        raise ValueError(why)
    return bound


def _bound(p: Path, key: str, text: str) -> Bound:
    try:
        return bound_of(text)
    except ValueError as exc:
        raise SearchError(f"{p}: [search] {key} = {text!r}: {exc}"[:500]) from None


def _integer(p: Path, head: dict[str, Any], key: str, default: int, lo: int, hi: int) -> int:
    v = head.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise SearchError(f"{p}: [search] {key} = {v!r}: allowed an integer in [{lo}, {hi}]")
    return v


def read_search(path: str | Path) -> SearchSpec:
    """Read and check a search file (see the module docstring)."""
    p = Path(path)
    data = read_toml(p, SearchError, "search file not found")
    unknown = set(data) - {"search", "space", "road"}
    if unknown:
        raise SearchError(f"{p}: unknown table(s) {sorted(unknown)}; allowed: search, space, road")
    head = data.get("search")
    if not isinstance(head, dict):
        raise SearchError(f"{p}: needs a [search] table (base, objective, trials, ...)")
    kind = head.get("kind", "scenario")
    if kind not in ("scenario", "nodes"):
        raise SearchError(f"{p}: [search] kind = {kind!r}; allowed: ['scenario', 'nodes']")
    if kind == "nodes":
        return _read_node_search(p, data, head)
    bad = set(head) - set(HEAD_KEYS)
    if bad:
        raise SearchError(f"{p}: [search] unknown key(s) {sorted(bad)}; allowed: {list(HEAD_KEYS)}")
    if not isinstance(head.get("base"), str) or not head["base"]:
        raise SearchError(f"{p}: [search] needs 'base', the scenario file to vary (a path)")
    name = head.get("name", p.stem)
    if not isinstance(name, str) or not name.strip():
        raise SearchError(f"{p}: [search] name must be a non-empty string, got {name!r}")
    if "objective" not in head:
        raise SearchError(
            f"{p}: [search] needs 'objective', e.g. "
            '{ metric = "min_border_distance_m", direction = "minimize" }'
        )
    objective = _objective(p, head["objective"])
    sampler = head.get("sampler", "tpe")
    if sampler not in SAMPLERS:
        raise SearchError(f"{p}: [search] sampler = {sampler!r}; allowed: {list(SAMPLERS)}")
    timeout = head.get("timeout", 600.0)
    if not _number(timeout) or not 0.0 < timeout <= 86400.0:
        raise SearchError(f"{p}: [search] timeout = {timeout!r}: allowed (0, 86400] s")
    stop = head.get("stop_at_first", False)
    if not isinstance(stop, bool):
        raise SearchError(f"{p}: [search] stop_at_first must be true or false, got {stop!r}")
    if stop and objective.violate is None:
        raise SearchError(
            f'{p}: [search] stop_at_first needs objective = {{ violate = "..." }} '
            "(the first counter-example of a bound)"
        )
    bound = head.get("bound")
    if bound is not None and not isinstance(bound, str):
        raise SearchError(f'{p}: [search] bound = "metric OP number", got {bound!r}')
    drawn = _bound(p, "bound", bound) if bound is not None else objective.violate
    raw_space = data.get("space")
    if not isinstance(raw_space, dict) or not raw_space:
        raise SearchError(f"{p}: [space] must be a table of at least one parameter")
    for k in raw_space:
        why = _known_key(k)
        if why is not None:
            raise SearchError(f"{p}: [space] '{k}': {why}"[:500])
    space = tuple(_param(p, k, v) for k, v in raw_space.items())
    if sampler == "grid":
        for prm in space:
            if not prm.choices and prm.step is None:
                raise SearchError(
                    f"{p}: [space] '{prm.key}': the grid sampler needs a step or choices"
                )
        size = math.prod(len(prm.grid()) for prm in space)
        if size > MAX_GRID:
            raise SearchError(f"{p}: the grid has {size} points; at most {MAX_GRID}")
    road = road_table(p, data.get("road"))
    try:
        base_path, base = read_base(p, "search", head["base"])
    except SweepError as exc:
        raise SearchError(str(exc)) from None
    fingerprint = {  # what makes the trials: a resume refuses a change of it
        "search": {k: v for k, v in head.items() if k not in RESUMABLE},
        "space": raw_space,
        "road": road,
        "base": base,
    }
    return SearchSpec(
        name=name,
        path=p,
        base_path=base_path,
        base=base,
        objective=objective,
        space=space,
        trials=_integer(p, head, "trials", 100, 1, MAX_TRIALS),
        seed=_integer(p, head, "seed", 0, 0, 2**32 - 1),
        sampler=sampler,
        timeout=float(timeout),
        worst=_integer(p, head, "worst", 5, 0, 1000),
        stop_at_first=stop,
        bound=drawn,
        road=road,
        fingerprint=json.loads(json.dumps(fingerprint, sort_keys=True, default=str)),
    )


def _read_node_search(p: Path, data: dict[str, Any], head: dict[str, Any]) -> SearchSpec:
    """A ``kind = "nodes"`` search file: the paper's node-distance optimisation (its ref.
    [25]) on a drive, the mean cost over its windows minimised by the search engine."""
    from planner.defaults import OPTIMIZE_INITIAL
    from planner.errors import PlannerConfigError
    from planner.params import check_node_distances

    bad = set(head) - set(NODE_KEYS)
    if bad:
        raise SearchError(
            f"{p}: [search] unknown key(s) {sorted(bad)} for kind = 'nodes'; allowed: "
            f"{list(NODE_KEYS)}"
        )
    if set(data) - {"search", "space"}:
        raise SearchError(f"{p}: a node search has [search] and [space] only")
    if not isinstance(head.get("drive"), str) or not head["drive"]:
        raise SearchError(f"{p}: [search] needs 'drive', the recorded drive (a path)")
    drive = str((p.parent / head["drive"]).resolve())
    net = head.get("map")
    if net is not None and not isinstance(net, str):
        raise SearchError(f"{p}: [search] map must be a path to a net, got {net!r}")
    direction = head.get("direction")
    if direction not in (None, "forward", "backward"):
        raise SearchError(f"{p}: [search] direction = {direction!r}; allowed: forward, backward")
    cost = head.get("cost", "paper")
    if cost not in ("paper", "authors"):
        raise SearchError(f"{p}: [search] cost = {cost!r}; allowed: paper, authors")
    objective = head.get("objective", {"metric": NODE_METRIC})
    if objective != {"metric": NODE_METRIC} and objective != {
        "metric": NODE_METRIC,
        "direction": "minimize",
    }:
        raise SearchError(
            f'{p}: [search] objective: a node search minimises {{ metric = "{NODE_METRIC}" }}'
        )
    initial = head.get("initial", list(OPTIMIZE_INITIAL))
    if not isinstance(initial, list) or not all(_number(v) for v in initial):
        raise SearchError(f"{p}: [search] initial must be a list of node distances [m]")
    try:
        check_node_distances(initial, 150.0)
    except PlannerConfigError as exc:
        raise SearchError(f"{p}: [search] initial: {exc}") from None
    sampler = head.get("sampler", "cmaes")
    if sampler not in SAMPLERS:
        raise SearchError(f"{p}: [search] sampler = {sampler!r}; allowed: {list(SAMPLERS)}")
    raw_space = data.get("space")
    if not isinstance(raw_space, dict) or not raw_space:
        raise SearchError(f"{p}: [space] must be a table of at least one node distance")
    keys = [f"planner.node_distances.{i}" for i in range(len(initial))]
    for k in raw_space:
        if k not in keys:
            raise SearchError(f"{p}: [space] '{k}': a node search varies {keys}")
    space = tuple(_param(p, k, v) for k, v in raw_space.items())
    for prm in space:
        x = initial[int(prm.key.rsplit(".", 1)[1])]
        if not prm.choices and not prm.low <= x <= prm.high:
            raise SearchError(
                f"{p}: [space] '{prm.key}': the start {x} (initial) is outside "
                f"[{prm.low:g}, {prm.high:g}]"
            )
    bound = head.get("bound")
    if bound is not None and not isinstance(bound, str):
        raise SearchError(f'{p}: [search] bound = "metric OP number", got {bound!r}')
    task = NodeTask(
        drive=drive,
        map=None if net is None else str((p.parent / net).resolve()),
        direction=direction,
        window=_integer(p, head, "window", 400, 10, 10**6),
        step=_integer(p, head, "step", 400, 1, 10**6),
        cost=cost,
        max_windows=None
        if "max_windows" not in head
        else _integer(p, head, "max_windows", 1, 1, 10**6),
        initial=tuple(float(v) for v in initial),
    )
    fingerprint = {
        "search": {k: v for k, v in head.items() if k not in RESUMABLE},
        "space": raw_space,
    }
    return SearchSpec(
        name=str(head.get("name", p.stem)),
        path=p,
        base_path=Path(drive),
        base={},
        objective=Objective(NODE_METRIC),
        space=space,
        trials=_integer(p, head, "trials", 200, 1, MAX_TRIALS),
        seed=_integer(p, head, "seed", 0, 0, 2**32 - 1),
        sampler=sampler,
        worst=0,
        bound=None if bound is None else _bound(p, "bound", bound),
        fingerprint=json.loads(json.dumps(fingerprint, sort_keys=True, default=str)),
        nodes=task,
    )


def node_search(
    task: NodeTask, trials: int, seed: int = 0, sampler: str = "cmaes", pinned_last: bool = False
) -> SearchSpec:
    """The search ``ldmsim optimize-nodes`` runs: every node distance of ``task.initial``
    searched between 1 m (plus one per node before it) and the view range; with
    ``pinned_last`` the last one (the preview) stays where ``task.initial`` puts it."""
    from sim.config.world import SensorParams

    view = SensorParams().view_range
    n = len(task.initial) - (1 if pinned_last else 0)
    top = task.initial[-1] - 1.0 if pinned_last else view
    space = tuple(Param(f"planner.node_distances.{i}", 1.0 + i, top) for i in range(n))
    return SearchSpec(
        name="optimize_nodes",
        path=Path(task.drive),
        base_path=Path(task.drive),
        base={},
        objective=Objective(NODE_METRIC),
        space=space,
        trials=trials,
        seed=seed,
        sampler=sampler,
        worst=0,
        fingerprint=json.loads(
            json.dumps({"task": task.__dict__, "sampler": sampler, "seed": seed}, default=str)
        ),
        nodes=task,
    )


# -- the study -------------------------------------------------------------------------------


def window(workers: int) -> int:
    """Trials out at once: one for one worker (it runs here, in turn), else two per
    worker (one running, one waiting in the pool: no worker idles while the parent tells
    a trial and asks the next)."""
    return 1 if workers <= 1 else 2 * workers


def make_sampler(spec: SearchSpec, workers: int, number: int = 0) -> Any:
    """The optuna sampler the file names, seeded for trial ``number``: a sampler is made
    anew for each trial (its state is the study's history, kept in the database), so a
    resumed search draws what the search would have drawn had it not stopped, and never
    the draws of its first trials again."""
    import numpy as np
    import optuna

    # spread by numpy's SeedSequence: Mersenne Twisters seeded 1, 2, 3, ... draw alike
    seed = int(np.random.SeedSequence([spec.seed, number]).generate_state(1)[0])
    if spec.sampler == "tpe":
        return optuna.samplers.TPESampler(seed=seed, constant_liar=workers > 1)
    if spec.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    if spec.sampler == "grid":  # one shuffle of the grid for the whole search: trial n, point n
        return _Grid({p.key: p.grid() for p in spec.space}, seed=spec.seed)
    return optuna.samplers.RandomSampler(seed=seed)


def _grid_sampler() -> Any:
    import optuna

    class Grid(optuna.samplers.GridSampler):
        """optuna's grid sampler without its ``study.stop()`` once the grid is done (that
        is for ``study.optimize``; here the budget is capped at the grid's size)."""

        def after_trial(self, *args: Any, **kwargs: Any) -> None:
            return None

    return Grid


def _Grid(space: dict[str, list[Any]], seed: int) -> Any:  # noqa: N802 (a class, made lazily)
    return _grid_sampler()(space, seed=seed)


@contextlib.contextmanager
def _quiet_optuna() -> Iterator[None]:
    import optuna

    level = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        try:
            yield
        finally:
            optuna.logging.set_verbosity(level)


def open_study(db: Path, spec: SearchSpec | None, workers: int, create: bool) -> Any:
    """The study in ``db`` (created when ``create``); a locked or corrupt database is a
    SearchError naming it."""
    direction: Literal["minimize", "maximize"] = (
        "maximize" if spec is not None and spec.objective.direction == "maximize" else "minimize"
    )
    with _quiet_optuna():
        return _open(db, spec, workers, create, direction)


def _open(db: Path, spec: SearchSpec | None, workers: int, create: bool, direction: Any) -> Any:
    import optuna
    import sqlalchemy.exc

    try:
        storage = optuna.storages.RDBStorage(
            f"sqlite:///{db.resolve()}", engine_kwargs={"connect_args": {"timeout": DB_TIMEOUT}}
        )
        if create:
            return optuna.create_study(
                storage=storage,
                study_name="ldmsim",
                direction=direction,
                sampler=make_sampler(spec, workers) if spec is not None else None,
            )
        return optuna.load_study(
            storage=storage,
            study_name="ldmsim",
            sampler=make_sampler(spec, workers) if spec is not None else None,
        )
    except sqlalchemy.exc.OperationalError as exc:
        if "locked" in str(exc):
            raise SearchError(f"{db}: the study database is locked by another process") from None
        raise SearchError(f"{db}: not a study database ({str(exc.orig)[:120]})") from None
    except (sqlalchemy.exc.DatabaseError, KeyError, ValueError, RuntimeError) as exc:
        why = str(getattr(exc, "orig", None) or exc).splitlines()[0][:160]
        raise SearchError(f"{db}: not a study database of ldmsim ({why})") from None


def _changes(before: dict[str, Any], now: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(before) | set(now)):
        a, b = before.get(k), now.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _changes(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}: {json.dumps(a)[:60]} -> {json.dumps(b)[:60]}")
    return out


@dataclass
class SearchOutcome:
    """What a search did: trial counts, the best trial and a counter-example found."""

    counts: dict[str, int]
    best: dict[str, Any] | None = None  # trial, value, params
    counter_example: int | None = None  # the first trial that broke the bound
    stopped_early: bool = False
    #: [s] the search's own work in this process: sampling, the study database, the rows
    bookkeeping_s: float = 0.0
    notes: list[str] = field(default_factory=list)  # what the user should know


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


def run_search(
    spec: SearchSpec,
    out: str | Path,
    trials: int | None = None,
    workers: int = 1,
    executor: str = "local",
    scheduler: str | None = None,
    resume: bool = False,
    progress: Callable[[int, int, str], None] | None = None,
) -> SearchOutcome:
    """Run a search into ``out`` (``study.db``, ``runs/``, ``worst/``, ``search.json``)."""
    out_dir = Path(out)
    if out_dir.exists() and not out_dir.is_dir():
        raise SearchError(f"{out_dir}: exists and is a file; -o names the search's folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SearchError(f"{out_dir}: cannot write here ({exc.strerror or exc})") from None
    if spec.nodes is None:
        check_workers(workers, executor)
    budget = spec.trials if trials is None else trials
    if not 1 <= budget <= MAX_TRIALS:
        raise SearchError(f"--trials {budget}: allowed 1 to {MAX_TRIALS}")
    if spec.sampler == "grid":
        budget = min(budget, math.prod(len(p.grid()) for p in spec.space))
    with _lock(out_dir, "search"), _quiet_optuna():
        return _run(spec, out_dir, budget, max(1, workers), executor, scheduler, resume, progress)


def _run(
    spec: SearchSpec,
    out_dir: Path,
    budget: int,
    workers: int,
    executor: str,
    scheduler: str | None,
    resume: bool,
    progress: Callable[[int, int, str], None] | None,
) -> SearchOutcome:
    import optuna

    notes: list[str] = []
    db = out_dir / STUDY
    if db.exists() and not resume:
        raise SearchError(f"{db}: a search is here already; use --resume (or another -o)")
    if resume and not db.exists():
        raise SearchError(f"{db}: no study to resume here")
    created = not db.exists()
    if created and done_keys(out_dir):
        raise SearchError(
            f"{out_dir / 'runs'}: holds {len(done_keys(out_dir))} rows of another search or "
            "sweep; use another -o"
        )
    db_study = open_study(db, spec, workers, create=created)
    before = db_study.user_attrs.get("search")
    ran_with = db_study.user_attrs.get("workers")
    if isinstance(ran_with, int) and ran_with != workers and spec.nodes is None:
        notes.append(
            f"note: this search ran with {ran_with} workers; with {workers} the trials from "
            f"here differ from those {ran_with} would draw (they are as valid)"
        )
    if before is None:
        db_study.set_user_attr("search", spec.fingerprint)
        db_study.set_user_attr("workers", workers)
    else:
        changed = _changes(before, spec.fingerprint)
        if changed:
            raise SearchError(
                f"{spec.path}: differs from the file this search ran ({'; '.join(changed[:3])})"
                f"; a resume may change only {list(RESUMABLE)}"[:600]
            )
    (out_dir / "search.json").write_text(
        json.dumps(
            {
                "name": spec.name,
                "file": str(spec.path),
                "objective": spec.objective.text(),
                "metric": spec.objective.metric,
                "direction": spec.objective.direction,
                "bound": None
                if spec.bound is None
                else [spec.bound.key, spec.bound.op, spec.bound.value],
                "space": [p.key for p in spec.space],
                "sampler": spec.sampler,
                "seed": spec.seed,
            },
            indent=2,
        )
        + "\n"
    )
    dists = spec.distributions()
    State = optuna.trial.TrialState
    study, mirror = _in_memory(db_study, spec, workers, db)
    all_trials = study.get_trials(deepcopy=False)
    done = [t for t in all_trials if t.state.is_finished()]
    asked = [t for t in all_trials if t.state == State.RUNNING]  # asked, never told: again
    counts = {"ok": 0, "failed": 0, "skipped": len(done)}
    outcome = SearchOutcome(counts, notes=notes)
    if spec.objective.violate is not None:  # counter-examples found before a resume
        b = spec.objective.violate
        found = [
            t.number
            for t in done
            if t.state == State.COMPLETE and t.value is not None and breaks(b, t.value)
        ]
        if found:
            outcome.counter_example = min(found)
    to_ask = budget - len(done) - len(asked)
    # rows of trials not told: asked before a kill (in the database, or asked again now
    # with the same draw: the database may lag the rows by the last few trials)
    written: dict[str, dict[str, Any]] = {}
    if resume:
        with contextlib.suppress(SweepError):
            told_before = {f"trial-{t.number:06d}" for t in done}
            written = {
                r["key"]: r
                for r in load_rows(out_dir).to_dict("records")
                if r["key"] not in told_before
            }
    store = RowStore(out_dir)
    results: dict[int, dict[str, Any]] = {}  # trial number -> row, not told yet
    order: list[int] = []  # trials out, by number
    params_of: dict[int, dict[str, Any]] = {}
    total = max(0, budget - len(done))
    told = [0]

    def take(number: int, row: dict[str, Any]) -> None:
        row = trial_row(spec, number, params_of[number], row)
        t0 = time.perf_counter()
        store.add(row)
        outcome.bookkeeping_s += time.perf_counter() - t0
        results[number] = row

    try:
        pool: Any = (
            NodeTrials(spec.nodes)
            if spec.nodes is not None
            else Workers(workers, executor, scheduler, spec.timeout)
        )
    except BaseException:  # no workers (a scheduler that does not answer): no study either
        if created:
            db.unlink(missing_ok=True)
        raise
    if spec.start() is not None and not all_trials:  # the first trial is the start
        study.enqueue_trial(spec.start())
    with pool:

        def start(number: int, params: dict[str, Any]) -> None:
            params_of[number] = params
            order.append(number)
            key = f"trial-{number:06d}"
            if key in written and _same_params(written[key], params):  # finished, not told
                results[number] = written[key]
                return
            try:
                run = spec.run_of(params)
            except UserError as exc:  # an invalid combination: a failed trial, with why
                take(
                    number,
                    {"key": "", "status": "failed", "error": str(exc), "end_reason": "invalid"},
                )
                return
            pool.submit(number, run)

        def ask_one() -> None:
            nonlocal to_ask
            if asked:
                t = asked.pop(0)
                params = dict(t.params)
                if set(params) != set(dists):  # the mirror writes a trial whole: not ours
                    raise SearchError(
                        f"{db}: trial {t.number} is running without its parameters "
                        f"({sorted(params)}); this database was not written by ldmsim search"
                    )
                start(t.number, params)
            elif to_ask > 0 and not (spec.stop_at_first and outcome.counter_example is not None):
                t0 = time.perf_counter()
                study.sampler = make_sampler(spec, workers, len(study.get_trials(deepcopy=False)))
                t = study.ask(dists)
                mirror.asked(study._storage.get_trial(t._trial_id))
                outcome.bookkeeping_s += time.perf_counter() - t0
                to_ask -= 1
                start(t.number, dict(t.params))

        try:
            for _ in range(window(workers)):
                ask_one()
            while order:
                while order[0] not in results:
                    back = pool.done()
                    if not back:  # pragma: no cover (a trial out is in results or the pool)
                        raise RuntimeError(f"trial {order[0]} is neither running nor done")
                    for number, row in back:
                        take(number, row)
                number = order.pop(0)
                row = results.pop(number)
                t0 = time.perf_counter()
                _tell(study, number, row)
                mirror.told(
                    study._storage.get_trial(
                        study._storage.get_trial_id_from_study_id_trial_number(
                            study._study_id, number
                        )
                    )
                )
                outcome.bookkeeping_s += time.perf_counter() - t0
                mirror.check()
                counts["ok" if row["status"] == "ok" else "failed"] += 1
                told[0] += 1
                if (
                    spec.objective.violate is not None
                    and row.get("objective") is not None
                    and breaks(spec.objective.violate, row["objective"])
                    and outcome.counter_example is None
                ):
                    outcome.counter_example = number
                    if spec.stop_at_first:
                        outcome.stopped_early = True
                if progress is not None:
                    v = row.get("objective")
                    text = f"{v:.4g}" if isinstance(v, float) else row.get("error", "")[:60]
                    progress(told[0], total, f"trial {number} {row['status']} {text}")
                ask_one()
        finally:
            store.close()
            mirror.close()
    outcome.best = best_trial(study)
    return outcome


def _same_params(row: dict[str, Any], params: dict[str, Any]) -> bool:
    """Whether a row was written for these parameters (its ``axis.*`` values)."""
    return all(row.get(f"axis.{k}") == json.dumps(v) for k, v in params.items())


def _in_memory(db_study: Any, spec: SearchSpec, workers: int, db: Path) -> tuple[Any, Mirror]:
    """The study the search samples from, in memory (optuna's SQLite storage costs tens of
    milliseconds an ask), with every trial of ``db_study``; and the thread that keeps the
    database in step with it."""
    import optuna

    study = optuna.create_study(direction=db_study.direction, sampler=make_sampler(spec, workers))
    ids = {}
    for t in db_study.get_trials(deepcopy=False):
        study._storage.create_new_trial(study._study_id, template_trial=t)
        ids[t.number] = t._trial_id
    return study, Mirror(db_study, ids, db)


class Mirror:
    """The study's SQLite database kept in step with the in-memory study by a thread of its
    own, in the order things happened: each trial once asked (with its parameters, state
    running), then told. A kill loses at most the last few of them; the rows have them,
    and a resume asks them again with the same draws (:func:`make_sampler`)."""

    def __init__(self, db_study: Any, ids: dict[int, int], db: Path) -> None:
        import queue
        import threading

        self.storage = db_study._storage
        self.study_id = db_study._study_id
        self.ids = dict(ids)  # trial number -> the database's trial id
        self.db = db
        self.error: BaseException | None = None
        self._queue: queue.Queue[tuple[str, Any] | None] = queue.Queue()
        # started by the first write, after the worker processes are forked: a process
        # forked while this thread holds a lock (SQLite's, the import lock) waits forever
        self._thread = threading.Thread(target=self._work, name="ldmsim-study-db", daemon=True)

    def _put(self, item: tuple[str, Any] | None) -> None:
        if self._thread.ident is None and item is not None:  # not started yet
            self._thread.start()
        self._queue.put(item)

    def asked(self, frozen: Any) -> None:
        """A trial asked (a FrozenTrial, running, with its parameters)."""
        self._put(("asked", frozen))

    def told(self, frozen: Any) -> None:
        """A trial told (its final state and value)."""
        self._put(("told", frozen))

    def _work(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            if self.error is not None:
                continue
            what, arg = item
            for attempt in range(LOCK_RETRIES + 1):
                try:
                    self._write(what, arg)
                    break
                except Exception as exc:  # said in the main thread (check, close)
                    if "locked" in str(exc) and attempt < LOCK_RETRIES:
                        time.sleep(1.0)  # another process holds the database: wait, again
                        continue
                    self.error = exc
                    break

    def _write(self, what: str, arg: Any) -> None:
        if what == "asked":
            self.ids[arg.number] = self.storage.create_new_trial(self.study_id, template_trial=arg)
        else:
            values = None if arg.values is None else list(arg.values)
            self.storage.set_trial_state_values(self.ids[arg.number], arg.state, values)

    def check(self) -> None:
        """Raise now if the database could not be written (the search stops; its rows are
        kept and ``--resume`` goes on from them)."""
        if self.error is not None:
            why = str(getattr(self.error, "orig", None) or self.error).splitlines()[0][:160]
            raise SearchError(
                f"{self.db}: the study database could not be written ({why}); the rows are "
                "kept: --resume goes on from them"
            )

    def close(self) -> None:
        """Write what is queued and stop; a database that could not be written is said."""
        if self._thread.ident is not None:
            self._queue.put(None)
            self._thread.join()
        self.check()


def _tell(study: Any, number: int, row: dict[str, Any]) -> None:
    import optuna

    if row.get("status") == "ok" and row.get("objective") is not None:
        study.tell(number, float(row["objective"]))
    else:
        study.tell(number, state=optuna.trial.TrialState.FAIL)


def best_trial(study: Any) -> dict[str, Any] | None:
    """The best finished trial: its number, value and parameters (None: none finished)."""
    import optuna

    good = [t for t in study.get_trials(deepcopy=False, states=[optuna.trial.TrialState.COMPLETE])]
    if not good:
        return None
    t = study.best_trial
    return {"trial": t.number, "value": t.value, "params": dict(t.params)}


# -- what a search leaves behind ------------------------------------------------------------


def ranked(spec: SearchSpec, rows: Any) -> Any:
    """The ok rows, the search's extreme first (lowest objective, or highest when
    maximising)."""
    return rank_rows(rows, spec.objective.direction)


def rank_rows(rows: Any, direction: str) -> Any:
    """The ok rows of a search folder by objective, lowest first (highest for
    ``maximize``), ties by trial number."""
    ok = rows[(rows["status"] == "ok") & rows["objective"].notna()].copy()
    ok["objective"] = ok["objective"].astype(float)
    return ok.sort_values(
        ["objective", "trial"], ascending=[direction != "maximize", True], kind="stable"
    )


def expectation(spec: SearchSpec, value: float, metric_x: float) -> tuple[str, str] | None:
    """The ``[expect]`` bound that fails on exactly this trial: the search's bound where
    the trial breaks it, else one strict bound past the trial's own value (to the last
    bit): ``> x`` where the search went for low values, ``< x`` where for high ones. None
    where no bound can fail on it (a trial that holds an ``==`` bound)."""
    b = spec.objective.violate
    if b is not None and not b.holds(metric_x):
        return b.key, f"{b.op} {b.value!r}"
    if b is not None:  # robustness was minimised: this trial holds the bound
        if b.op == "==":
            return None
        op = ">" if b.op in (">=", ">") else "<"
        return b.key, f"{op} {metric_x!r}"
    op = ">" if spec.objective.direction == "minimize" else "<"
    return spec.objective.metric, f"{op} {value!r}"


def write_worst(spec: SearchSpec, out: str | Path, k: int | None = None) -> list[Path]:
    """``out/worst/``: the ``k`` worst trials as standalone scenario folders (the road's
    files copied in, an ``[expect]`` table that fails on exactly that trial)."""
    from sim.batch.sweep import materialise
    from sim.config.tomlio import dumps_toml
    from sim.mapbuild.generated import map_files

    out_dir = Path(out)
    k = spec.worst if k is None else k
    if spec.nodes is not None:  # a node search has no scenario to keep
        return []
    rows = load_rows(out_dir)
    worst_dir = out_dir / "worst"
    tmp = out_dir / ".worst.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    folders = []
    rank = 0
    for _, row in ranked(spec, rows).iterrows():
        if rank == k:
            break
        rank += 1
        number = int(row["trial"])
        name = f"{rank:02d}_trial{number}"
        folder = tmp / name
        (folder / "road").mkdir(parents=True)
        scenario = json.loads(row["scenario"])
        road = json.loads(row["road"]) if isinstance(row.get("road"), str) and row["road"] else None
        scenario = materialise(scenario, road)
        net = Path(scenario["route"]["map"])
        for f in map_files(net):
            shutil.copy2(f, folder / "road" / f.name)
        scenario["route"]["map"] = f"road/{net.name}"
        metrics = dict(row)
        metrics["curves"] = json.loads(row.get("curves") or "[]")
        metric_x = metric_value(metrics, spec.objective.metric)
        gate = expectation(spec, float(row["objective"]), metric_x)
        if gate is None:
            shutil.rmtree(folder)
            rank -= 1
            continue
        key, bound = gate
        scenario["expect"] = {key: bound}
        scenario["name"] = f"{spec.name}_worst{rank}_trial{number}"
        params = {
            c[len("axis.") :]: json.loads(row[c])
            for c in rows.columns
            if c.startswith("axis.") and isinstance(row[c], str)
        }
        note = (
            f"Trial {number} of the search {spec.name} ({spec.path.name}): {spec.objective.text()}"
            f" = {float(row['objective'])!r}.\nIts parameters: {json.dumps(params)}.\n"
            f"The [expect] bound ({key} {bound}) fails on exactly this case: a CI gate that "
            "stays red until the planner moves it (`ldmsim check` on this folder)."
        )
        (folder / "scenario.toml").write_text(
            dumps_toml(_drop_none(scenario), note), encoding="utf-8"
        )
        folders.append(worst_dir / name)
    shutil.rmtree(worst_dir, ignore_errors=True)
    tmp.rename(worst_dir)
    return folders


def _drop_none(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: _drop_none(v) for k, v in d.items() if v is not None}
    if isinstance(d, list):
        return [_drop_none(v) for v in d]
    return d


def importances(study: Any) -> dict[str, float]:
    """optuna's parameter importances (its default evaluator); {} below 2 finished trials."""
    import optuna

    good = study.get_trials(deepcopy=False, states=[optuna.trial.TrialState.COMPLETE])
    if len(good) < 2:
        return {}
    with _quiet_optuna():
        try:
            return dict(optuna.importance.get_param_importances(study))
        except (RuntimeError, ValueError):
            return {}

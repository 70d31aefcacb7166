"""Reading a search file: ``[search]``, ``[space]`` and ``[road]`` (a scenario search) or a
node search's drive (``kind = "nodes"``), every key checked, naming the file and key."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sim.batch.search.spec import (
    DIRECTIONS,
    MAX_GRID,
    NODE_METRIC,
    RESUMABLE,
    NodeSearchFile,
    NodeTask,
    Objective,
    Param,
    SearchError,
    SearchFile,
    SearchSpec,
)
from sim.batch.sweep import check_keys, known_key, read_base, road_table
from sim.config.bounds import Bound, parse_bounds
from sim.config.catalog import unknown_metric
from sim.config.errors import SweepError
from sim.config.tomlio import read_toml
from sim.config.validate import validate
from sim.config.world import VIEW_RANGE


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
        kinds = {"bool" if isinstance(c, bool) else "str" if isinstance(c, str) else "number"
                 for c in ch}  # fmt: skip
        if len(kinds) > 1:
            raise SearchError(
                f"{where}: choices are all numbers, all strings or all booleans; got {ch!r}"[:400]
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
            f'{where}: give {{ metric = "...", direction = "minimize" }}, '
            f'{{ violate = "metric >= bound" }} or {{ requirement = "name" }}; got {spec!r}'[:400]
        )
    if "requirement" in spec:  # falsification: the requirement's robustness below 0
        name = spec["requirement"]
        if set(spec) != {"requirement"} or not isinstance(name, str) or not name:
            raise SearchError(
                f'{where}: requirement = "name" stands alone (a requirement of the base '
                f"scenario); got {spec!r}"[:400]
            )
        key = f"requirements.{name}.robustness"
        return Objective(key, "minimize", Bound(key, ">=", 0.0), requirement=name)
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
            f"{where}: unknown key(s) {sorted(unknown)}; allowed: metric, direction, violate, "
            "requirement"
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


def read_search(path: str | Path, sets: Sequence[str] = ()) -> SearchSpec:
    """Read and check a search file (see the package docstring); ``sets``: the command
    line's ``--set`` options for its base scenario (a node search has none)."""
    p = Path(path)
    data = read_toml(p, SearchError, "search file not found")
    head = data.get("search")
    kind = head.get("kind", "scenario") if isinstance(head, dict) else "scenario"
    if kind == "nodes":
        if sets:
            raise SearchError(f"{p}: a node search has no base scenario for --set")
        return _read_node_search(p, data)
    if kind != "scenario":
        raise SearchError(f"{p}: [search] kind = {kind!r}; allowed: ['scenario', 'nodes']")
    f = validate(SearchFile, data, p, SearchError)
    spec = f.search
    objective = _objective(p, spec.objective)
    if spec.stop_at_first and objective.violate is None:
        raise SearchError(
            f'{p}: [search] stop_at_first needs objective = {{ violate = "..." }} '
            "(the first counter-example of a bound)"
        )
    drawn = _bound(p, "bound", spec.bound) if spec.bound is not None else objective.violate
    space = _space(p, f.space)
    if spec.sampler == "grid":
        for prm in space:
            if not prm.choices and prm.step is None:
                raise SearchError(
                    f"{p}: [space] '{prm.key}': the grid sampler needs a step or choices"
                )
        size = math.prod(len(prm.grid()) for prm in space)
        if size > MAX_GRID:
            raise SearchError(f"{p}: the grid has {size} points; at most {MAX_GRID}")
    road = road_table(p, f.road)
    try:
        base_path, base = read_base(p, "search", spec.base, sets)
        first = {q.key: q.choices[0] if q.choices else q.low for q in space}
        check_keys(base, first)  # a list element out of range, a table: before any trial
    except SweepError as exc:
        raise SearchError(f"{p}: [space] {str(exc).removeprefix(str(p) + ': ')}") from None
    if objective.requirement is not None:
        have = sorted(base.get("requirements") or {})
        if objective.requirement not in have:
            raise SearchError(
                f"{p}: [search] objective: requirement {objective.requirement!r} is not one "
                f"of the base scenario's [requirements] {have}"
            )
    fingerprint = {  # what makes the trials: a resume refuses a change of it (the file's
        # keys as written: a default that moves does not orphan a study)
        "search": {k: v for k, v in data["search"].items() if k not in RESUMABLE},
        "space": data["space"],
        "road": road,
        "base": base,
    }
    return SearchSpec(
        name=spec.name or p.stem,
        path=p,
        base_path=base_path,
        base=base,
        objective=objective,
        space=space,
        trials=spec.trials,
        seed=spec.seed,
        sampler=spec.sampler,
        timeout=spec.timeout,
        worst=spec.worst,
        stop_at_first=spec.stop_at_first,
        bound=drawn,
        road=road,
        fingerprint=json.loads(json.dumps(fingerprint, sort_keys=True, default=str)),
    )


def _space(p: Path, raw: dict[str, Any]) -> tuple[Param, ...]:
    """The ``[space]`` of a scenario search: each key a scenario's or a road's."""
    for k in raw:
        why = known_key(k)
        if why is not None:
            raise SearchError(f"{p}: [space] '{k}': {why}"[:500])
    space = tuple(_param(p, k, v) for k, v in raw.items())
    for q in space:  # a generated road's option: its range is the recipe's
        _road_range(p, q)
    return space


def _road_range(p: Path, q: Param) -> None:
    """A ``road.*`` dimension whose ends a generated road takes (a range from 0 for
    ``radius_min`` failed every trial below 30 m): a SearchError naming the key."""
    from sim.config.errors import MapError
    from sim.mapbuild import generated

    if not q.key.startswith(generated.PREFIX):
        return
    option = q.key[len(generated.PREFIX) :]
    ends = q.choices if q.choices else (q.low, q.high)
    for value in ends:
        v = int(value) if q.integer and isinstance(value, float) else value
        try:
            generated.recipe_of({option: v}, "road")
        except MapError as exc:
            why = str(exc).removeprefix("road: ")
            if " > " in why:  # against another option's default: the space may set it too
                continue
            raise SearchError(f"{p}: [space] '{q.key}': {why} (such trials would fail)") from None


def _read_node_search(p: Path, data: dict[str, Any]) -> SearchSpec:
    """A ``kind = "nodes"`` search file: the paper's node-distance optimisation (its ref.
    [25]) on a drive, the mean cost over its windows minimised by the search engine."""
    from planner.defaults import OPTIMIZE_INITIAL

    f = validate(NodeSearchFile, data, p, SearchError)
    spec = f.search
    drive = str((p.parent / spec.drive).resolve())
    if spec.objective not in (
        {"metric": NODE_METRIC},
        {"metric": NODE_METRIC, "direction": "minimize"},
    ):
        raise SearchError(
            f'{p}: [search] objective: a node search minimises {{ metric = "{NODE_METRIC}" }}'
        )
    initial = list(OPTIMIZE_INITIAL) if spec.initial is None else spec.initial
    try:
        check_initial(initial)
    except ValueError as exc:
        raise SearchError(f"{p}: [search] initial: {exc}") from None
    keys = [f"planner.node_distances.{i}" for i in range(len(initial))]
    for k in f.space:
        if k not in keys:
            raise SearchError(f"{p}: [space] '{k}': a node search varies {keys}")
    space = tuple(_param(p, k, v) for k, v in f.space.items())
    for prm in space:
        x = initial[int(prm.key.rsplit(".", 1)[1])]
        if not prm.choices and not prm.low <= x <= prm.high:
            raise SearchError(
                f"{p}: [space] '{prm.key}': the start {x:g} (initial) is outside "
                f"[{prm.low:g}, {prm.high:g}]"
            )
    task = NodeTask(
        drive=drive,
        map=None if spec.map is None else str((p.parent / spec.map).resolve()),
        direction=spec.direction,
        window=spec.window,
        step=spec.step,
        cost=spec.cost,
        max_windows=spec.max_windows,
        initial=tuple(float(v) for v in initial),
    )
    fingerprint = {
        "search": {k: v for k, v in data["search"].items() if k not in RESUMABLE},
        "space": data["space"],
    }
    return SearchSpec(
        name=spec.name or p.stem,
        path=p,
        base_path=Path(drive),
        base={},
        objective=Objective(NODE_METRIC),
        space=space,
        trials=spec.trials,
        seed=spec.seed,
        sampler=spec.sampler,
        worst=0,
        bound=None if spec.bound is None else _bound(p, "bound", spec.bound),
        fingerprint=json.loads(json.dumps(fingerprint, sort_keys=True, default=str)),
        nodes=task,
    )


def check_initial(initial: list[float]) -> None:
    """Where a node search starts: node distances the planner takes, within the camera's
    view range (a ValueError says why not). ``optimize-nodes --initial`` and a node
    search's ``initial`` share it."""
    from planner.errors import PlannerConfigError
    from planner.params import check_node_distances

    try:
        if not all(math.isfinite(v) for v in initial):
            raise PlannerConfigError("node distances are finite numbers [m]")
        check_node_distances(initial, VIEW_RANGE)
    except PlannerConfigError as exc:
        raise ValueError(str(exc)) from None


def node_search(
    task: NodeTask, trials: int, seed: int = 0, sampler: str = "cmaes", pinned_last: bool = False
) -> SearchSpec:
    """The search ``ldmsim optimize-nodes`` runs: every node distance of ``task.initial``
    searched between 1 m (plus one per node before it) and the view range; with
    ``pinned_last`` the last one (the preview) stays where ``task.initial`` puts it."""
    view = VIEW_RANGE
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

"""A sweep file's keys and axes: the dotted keys a run may set, the axes' values, and
their expansion into runs, each keyed by its fully resolved scenario."""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import typing
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field

from sim.config import scenario as scenario_io
from sim.config.errors import SweepError, UserError
from sim.config.tomlio import read_toml
from sim.config.validate import FileModel, RunTimeout, validate


@dataclass(frozen=True)
class Run:
    """One expanded run: its key, the axis values and the resolved scenario."""

    key: str
    values: dict[str, Any]
    scenario: dict[str, Any]  # validated scenario as a dict (paths absolute)
    source: str  # the base scenario file, for relative paths
    #: the generated road's options (``road.*``; sim.mapbuild.generated), None: the map's
    road: dict[str, Any] | None = None


@dataclass(frozen=True)
class Expansion:
    """A sweep expanded: the valid runs and the rejected combinations with reasons."""

    name: str
    runs: list[Run]
    invalid: list[tuple[dict[str, Any], str]]
    timeout: float
    path: str = ""
    axes: list[str] = field(default_factory=list)


MAX_RUNS = 100_000  # a sweep expands to at most this many runs


class SweepHead(FileModel):
    """``[sweep]`` of a sweep file."""

    name: str | None = Field(None, min_length=1, max_length=200)  # the file's stem
    base: str = Field(min_length=1, description="the scenario file to vary, a path")
    mode: Literal["product", "zip"] = "product"  # every combination, or the axes in step
    timeout: RunTimeout = 600.0  # [s] per run


class SweepFile(FileModel):
    """A sweep file: ``[sweep]``, ``[axes]`` and the generated road's fixed ``[road]``."""

    sweep: SweepHead = Field(description="a [sweep] table with the base scenario")
    axes: dict[str, Any] = Field(min_length=1, description="an [axes] table of at least one axis")
    road: dict[str, Any] | None = None


def _finite_numbers(values: Any, n: int) -> bool:
    return (
        isinstance(values, list)
        and len(values) == n
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        and all(math.isfinite(v) for v in values)
    )


def _axis_values(path: Path, key: str, spec: Any) -> list[Any]:
    if isinstance(spec, list):
        if not spec:
            raise SweepError(f"{path}: axis '{key}' is empty")
        if len(spec) > MAX_RUNS:
            raise SweepError(f"{path}: axis '{key}' has {len(spec)} values; at most {MAX_RUNS}")
        return spec
    if isinstance(spec, dict) and set(spec) == {"range"}:
        r = spec["range"]
        if not (_finite_numbers(r, 3) and r[2] != 0):
            raise SweepError(
                f"{path}: axis '{key}': range = [start, stop, step] of finite numbers, "
                f"step != 0; got {r!r}"
            )
        start, stop, step = r
        span = (stop - start) / step
        if not math.isfinite(span) or span > MAX_RUNS:
            raise SweepError(f"{path}: axis '{key}': range {r} holds more than {MAX_RUNS} values")
        n = math.floor(span + 1e-9) + 1
        if n < 1:
            raise SweepError(f"{path}: axis '{key}': range {r} holds no value")
        if n > MAX_RUNS:
            raise SweepError(
                f"{path}: axis '{key}': range {r} holds {n} values; at most {MAX_RUNS}"
            )
        vals = [start + i * step for i in range(n)]
        return [int(v) if all(isinstance(x, int) for x in r) else float(v) for v in vals]
    if isinstance(spec, dict) and set(spec) == {"linspace"}:
        r = spec["linspace"]
        if not (_finite_numbers(r, 3) and isinstance(r[2], int) and 1 <= r[2] <= MAX_RUNS):
            raise SweepError(
                f"{path}: axis '{key}': linspace = [a, b, n] with finite a, b and an integer "
                f"n in [1, {MAX_RUNS}]; got {r!r}"
            )
        return [float(v) for v in np.linspace(r[0], r[1], r[2])]
    raise SweepError(
        f"{path}: axis '{key}' must be a list, {{range = [start, stop, step]}} or "
        f"{{linspace = [a, b, n]}}, got {spec!r}"[:400]
    )


def known_key(dotted: str) -> str | None:
    """Why a dotted key names no scenario key nor a generated road's option (None: it
    does). A list's element is ``key.N`` (``planner.node_distances.1``)."""
    from pydantic import BaseModel

    from sim.config.scenario import Scenario
    from sim.config.validate import members as union_members
    from sim.mapbuild import generated

    if dotted.startswith(generated.PREFIX):
        return generated.unknown_option(dotted)
    parts = dotted.split(".")
    if len(parts) > 1 and parts[-1].isdigit():  # an element of a list key
        parts = parts[:-1]
    model: Any = Scenario
    for i, part in enumerate(parts):
        fields = model.model_fields
        if part not in fields:
            where = ".".join(parts[:i]) or "the scenario"
            allowed = sorted(k for k in fields if k != "source")
            return f"'{part}' is not a key of {where}; allowed: {allowed}"
        if i == len(parts) - 1:
            return None
        ann = fields[part].annotation
        members = union_members(ann)
        if members:  # a planner or controller: any member's key
            merged: dict[str, Any] = {}
            for m in members.values():
                merged.update(m.model_fields)

            class _Any:
                model_fields = merged

            model = _Any
        elif isinstance(ann, type) and issubclass(ann, BaseModel):
            model = ann
        elif typing.get_origin(ann) is dict or ann is dict:
            return None  # a table of free keys (expect)
        else:
            where = ".".join(parts[: i + 1])
            return f"'{where}' is a value, not a table: '{'.'.join(parts[i + 1 :])}' names nothing"
    return None


def _set(d: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node: Any = d
    for p in parts[:-1]:
        if isinstance(node, list):
            raise SweepError(f"axis '{dotted}': '{p}' is inside a list")
        node = node.setdefault(p, {})
        if not isinstance(node, (dict, list)):
            raise SweepError(f"axis '{dotted}': '{p}' is not a table")
    last = parts[-1]
    if isinstance(node, list):  # key.N: element N of a list the base scenario gives
        i = int(last) if last.isdigit() else -1
        if not 0 <= i < len(node):
            raise SweepError(
                f"axis '{dotted}': the base scenario's list has {len(node)} elements; "
                f"allowed index 0 to {len(node) - 1}"
            )
        node[i] = value
    else:
        node[last] = value


def _with_list(d: dict[str, Any], dotted: str) -> None:
    """Give ``key`` of ``key.N`` its default list where the base scenario has none (the
    node distances, say), so that one element of it can be set."""
    parts = dotted.split(".")
    if len(parts) < 3 or not parts[-1].isdigit():
        return
    node: Any = d
    for p in parts[:-2]:
        node = node.get(p, {}) if isinstance(node, dict) else {}
    if isinstance(node, dict) and parts[-2] not in node:
        default = _default_list(d, parts[:-1])
        if default is not None:
            node[parts[-2]] = default


def _default_list(d: dict[str, Any], parts: list[str]) -> list[Any] | None:
    from sim.config import scenario as scenario_io

    try:  # the base as it is validates: its defaults give the list
        resolved = scenario_io.Scenario.model_validate(d).model_dump(mode="json")
    except Exception:  # the base alone does not validate: no default to offer
        return None
    node: Any = resolved
    for p in parts:
        node = node.get(p) if isinstance(node, dict) else None
    return list(node) if isinstance(node, list) else None


def split_road(values: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``values`` as (generated road options, scenario keys)."""
    from sim.mapbuild.generated import PREFIX

    road = {k[len(PREFIX) :]: v for k, v in values.items() if k.startswith(PREFIX)}
    rest = {k: v for k, v in values.items() if not k.startswith(PREFIX)}
    return road, rest


def check_keys(base: dict[str, Any], values: dict[str, Any]) -> None:
    """The dotted scenario keys of ``values`` can be set on ``base`` (a list element in
    range, a table where a table is): a SweepError naming the key otherwise, before any
    run (a search's every trial failed on such a key)."""
    _, keys = split_road(values)
    d = copy.deepcopy(base)
    for k in keys:
        _with_list(d, k)
    for k, v in keys.items():
        _set(d, k, v)


def build_run(
    base: dict[str, Any],
    base_path: Path,
    values: dict[str, Any],
    fixed_road: dict[str, Any] | None = None,
) -> Run:
    """The run of ``values`` (dotted scenario keys and ``road.*`` options) on ``base``;
    a UserError (a bad value, a bad road option, a plugin that refuses) says why not."""
    from sim.mapbuild import generated

    road_values, keys = split_road(values)
    d = copy.deepcopy(base)
    recipe = None
    if road_values or fixed_road:
        table = {**(fixed_road or {}), **road_values}
        recipe = generated.recipe_of(table, "road")
        d = generated.on_generated_road(d, recipe)
    for k in keys:
        _with_list(d, k)
    for k, v in keys.items():
        _set(d, k, v)
    resolved = scenario_io.from_dict(d, base_path).model_dump(mode="json")
    road = asdict(recipe) if recipe is not None else None
    key = run_key(resolved if road is None else {**resolved, "road": road})
    return Run(key, values, resolved, str(base_path), road)


def _absolutise(data: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    d = copy.deepcopy(data)
    for section, key in (("route", "map"), ("planner", "params"), ("planner", "reference")):
        v = d.get(section, {}).get(key)
        if isinstance(v, str) and not Path(v).is_absolute():
            d[section][key] = str((base_dir / v).resolve())
    return d


def read_base(
    path: Path, table: str, name: str, sets: Sequence[str] = ()
) -> tuple[Path, dict[str, Any]]:
    """The base scenario a sweep or search file names (its paths made absolute), with the
    command line's ``--set`` options applied (and checked: a mistake names the option);
    one that is not there is an error naming the file and the key."""
    base_path = (path.parent / name).resolve()
    if not base_path.is_file():
        raise SweepError(
            f"{path}: [{table}] base = {name!r}: no scenario file at {base_path}"[:400]
        )
    base = _absolutise(read_toml(base_path, SweepError), base_path.parent)
    if sets:
        from sim.config.overrides import apply_sets
        from sim.config.scenario import with_sets

        with_sets(base, base_path, sets)  # each option named where it breaks the base
        base = apply_sets(base, sets)
    return base_path, base


def road_table(path: Path, table: Any) -> dict[str, Any] | None:
    """A file's ``[road]`` table: fixed options of a generated road (every run drives it)."""
    from sim.mapbuild import generated

    if table is None:
        return None
    if not isinstance(table, dict):
        raise SweepError(f"{path}: [road] must be a table of generated-road options")
    for k in table:
        why = generated.unknown_option(generated.PREFIX + str(k))
        if why is not None:
            raise SweepError(f"{path}: [road] {why}")
    generated.recipe_of(table, f"{path}: [road]")  # a MapError naming the file and option
    return dict(table)


def materialise(scenario: dict[str, Any], road: dict[str, Any] | None) -> dict[str, Any]:
    """A run's scenario with its generated road (if any) built on this machine."""
    if road is None:
        return scenario
    from sim.mapbuild import generated
    from sim.mapbuild.recipe import Recipe

    return generated.materialise(scenario, Recipe(**road))


def run_key(resolved: dict[str, Any]) -> str:
    """SHA-256 (16 hex digits) of a resolved scenario."""
    return hashlib.sha256(json.dumps(resolved, sort_keys=True).encode()).hexdigest()[:16]


def expand(path: str | Path, sets: Sequence[str] = ()) -> Expansion:
    """Expand a sweep file into validated runs and rejected combinations; ``sets``: the
    command line's ``--set`` options for its base scenario."""
    p = Path(path)
    data = read_toml(p, SweepError, "sweep file not found")
    f = validate(SweepFile, data, p, SweepError)
    fixed_road = road_table(p, f.road)
    head, mode, timeout, raw_axes = f.sweep, f.sweep.mode, f.sweep.timeout, f.axes
    for k in raw_axes:
        why = known_key(k)
        if why is not None:
            raise SweepError(f"{p}: axis '{k}': {why}"[:400])
    base_path, base = read_base(p, "sweep", head.base, sets)
    axes = {k: _axis_values(p, k, v) for k, v in raw_axes.items()}
    names = list(axes)
    total = (
        math.prod(len(v) for v in axes.values())
        if mode == "product"
        else len(next(iter(axes.values())))
    )
    if total > MAX_RUNS:
        raise SweepError(f"{p}: the axes make {total} runs; a sweep makes at most {MAX_RUNS}")
    if mode == "zip":
        lengths = {len(v) for v in axes.values()}
        if len(lengths) > 1:
            raise SweepError(f"{p}: mode 'zip' needs axes of one length, got {sorted(lengths)}")
        combos: Iterable[tuple[Any, ...]] = zip(*axes.values(), strict=True)
    else:
        combos = itertools.product(*axes.values())
    runs, invalid = [], []
    seen: set[str] = set()
    for combo in combos:
        values = dict(zip(names, combo, strict=True))
        try:
            run = build_run(base, base_path, values, fixed_road)
        except UserError as exc:  # a bad value, or a plugin that refuses its options
            invalid.append((values, str(exc).replace(str(base_path) + ": ", "")))
            continue
        if run.key in seen:
            continue
        seen.add(run.key)
        runs.append(run)
    return Expansion(head.name or p.stem, runs, invalid, timeout, str(p), names)

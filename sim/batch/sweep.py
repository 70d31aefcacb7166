"""Scenario batches and sweeps: expansion, execution, resumable results.

A sweep file (TOML) names a base scenario and axes over its keys::

    [sweep]
    name = "retrigger"
    base = "../m62_ldm_pure_pursuit.toml"   # relative to this file
    mode = "product"                        # or "zip" (axes of equal length, in step)
    timeout = 300                           # [s] per run

    [axes]
    "planner.period" = { range = [5, 60, 5] }          # start, stop (inclusive), step
    "planner.node_distances" = [[10, 39, 137], [10, 50, 137]]
    seed = [0, 1, 2]

An axis is a dotted key of the scenario (``planner.period``, ``controller.kind``,
``sensor.noise_std``, ``seed``, ...) with a list of values, a ``range`` or a
``linspace = [a, b, n]``. Every combination becomes a scenario, validated like a scenario
file; invalid combinations are listed with the reason before anything runs.

Each run has a key: the SHA-256 of its fully resolved scenario (JSON, sorted keys). Its
result is one row (:class:`RowStore`): appended as one line of ``<dir>/runs/rows.jsonl``
the moment the run ends (flushed: a killed sweep keeps every row it finished), and every
``ROW_BATCH`` rows moved into one ``<dir>/runs/part-*.parquet`` (written beside and
swapped in whole, then the journal emptied; a row caught in both is read once).
:func:`load_rows` reads them all (and the one-file-per-row folders of earlier versions).
A run that raises or passes its timeout becomes a row with ``status = "failed"`` and the
error; the sweep goes on. ``--resume`` skips keys that already have a row, so a killed
sweep finishes where it stopped and no run appears twice.

Executors: ``local`` (a process pool; libsumo allows one simulation per process) and
``dask`` (``distributed``: a ``LocalCluster``, or a running scheduler by address, e.g.
one started by ``dask-jobqueue``'s ``SLURMCluster``; see the README).
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import itertools
import json
import math
import os
import socket
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim.config import scenario as scenario_io
from sim.config.errors import PluginError, SweepError, UserError, failed_end_reason
from sim.config.tomlio import read_toml
from sim.run.pool import (
    WorkerLostError,
    open_pool,
)
from sim.run.runner import from_interrupt, strict_json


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


def _known_key(dotted: str) -> str | None:
    """Why a dotted key names no scenario key nor a generated road's option (None: it
    does). A list's element is ``key.N`` (``planner.node_distances.1``)."""
    from pydantic import BaseModel

    from sim.config.scenario import Scenario, _members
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
        members = _members(ann)
        if members:  # a planner or controller: any member's key
            merged: dict[str, Any] = {}
            for m in members.values():
                merged.update(m.model_fields)

            class _Any:
                model_fields = merged

            model = _Any
        elif isinstance(ann, type) and issubclass(ann, BaseModel):
            model = ann
        else:
            return None  # a table of free keys (expect)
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


def read_base(path: Path, table: str, name: str) -> tuple[Path, dict[str, Any]]:
    """The base scenario a sweep or search file names (its paths made absolute); one that
    is not there is an error naming the file and the key."""
    base_path = (path.parent / name).resolve()
    if not base_path.is_file():
        raise SweepError(
            f"{path}: [{table}] base = {name!r}: no scenario file at {base_path}"[:400]
        )
    return base_path, _absolutise(read_toml(base_path, SweepError), base_path.parent)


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


def expand(path: str | Path) -> Expansion:
    """Expand a sweep file into validated runs and rejected combinations."""
    p = Path(path)
    data = read_toml(p, SweepError, "sweep file not found")
    unknown = set(data) - {"sweep", "axes", "road"}
    if unknown:
        raise SweepError(f"{p}: unknown table(s) {sorted(unknown)}; allowed: sweep, axes, road")
    fixed_road = road_table(p, data.get("road"))
    head = data.get("sweep", {})
    if not isinstance(head, dict):
        raise SweepError(f"{p}: [sweep] must be a table")
    bad = set(head) - {"name", "base", "mode", "timeout"}
    if bad:
        raise SweepError(
            f"{p}: [sweep] unknown key(s) {sorted(bad)}; allowed: name, base, mode, timeout"
        )
    if not isinstance(head.get("base"), str) or not head["base"]:
        raise SweepError(f"{p}: [sweep] needs 'base', the scenario file to vary (a path)")
    if "name" in head and not isinstance(head["name"], str):
        raise SweepError(f"{p}: [sweep] name must be a string, got {head['name']!r}")
    mode = head.get("mode", "product")
    if mode not in ("product", "zip"):
        raise SweepError(f"{p}: [sweep] mode must be 'product' or 'zip', got {mode!r}")
    timeout = head.get("timeout", 600.0)
    if (
        isinstance(timeout, bool)
        or not isinstance(timeout, (int, float))
        or not 0.0 < timeout <= 86400.0
    ):
        raise SweepError(f"{p}: [sweep] timeout = {timeout!r}: allowed (0, 86400] s")
    timeout = float(timeout)
    raw_axes = data.get("axes", {})
    if not isinstance(raw_axes, dict) or not raw_axes:
        raise SweepError(f"{p}: [axes] must be a table of at least one axis")
    for k in raw_axes:
        why = _known_key(k)
        if why is not None:
            raise SweepError(f"{p}: axis '{k}': {why}"[:400])
    base_path, base = read_base(p, "sweep", head["base"])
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
    return Expansion(str(head.get("name", p.stem)), runs, invalid, timeout, str(p), names)


# -- execution ----------------------------------------------------------------------------


def execute(run: Run, timeout: float) -> dict[str, Any]:
    """Run one expanded run; always returns a row (failed runs carry their error)."""
    from sim.run.runner import run_scenario

    t0 = time.monotonic()
    row: dict[str, Any] = {
        "key": run.key,
        **{f"axis.{k}": json.dumps(v) for k, v in run.values.items()},
    }
    try:
        sc = scenario_io.from_dict(materialise(run.scenario, run.road), run.source)
        found = scenario_io.plugins_of(sc)
        row["plugins"] = json.dumps({r: p.provenance() for r, p in found.items()}, sort_keys=True)
        metrics = dict(run_scenario(sc, timeout=timeout).metrics)
        curves = metrics.pop("curves")
        row.update({k: v for k, v in metrics.items() if isinstance(v, (int, float))})
        row["end_reason"] = str(metrics.get("end_reason", ""))
        row["curves"] = json.dumps(curves)
        row["status"] = "ok"
        row["error"] = ""
    except Exception as exc:  # recorded, and the sweep goes on
        if from_interrupt(exc):  # a Ctrl-C inside compiled code: the sweep stops
            raise KeyboardInterrupt from exc
        row["status"] = "failed"
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["end_reason"] = failed_end_reason(exc)
        if isinstance(exc, PluginError):  # not importable where the run ran: say where
            row["error"] += f" (on {socket.gethostname()}, pid {os.getpid()})"
    row["elapsed_s"] = time.monotonic() - t0
    row["scenario"] = json.dumps(run.scenario, sort_keys=True)
    row["road"] = json.dumps(run.road, sort_keys=True) if run.road is not None else ""
    return row


def plugin_changes(exp: Expansion, out_dir: Path) -> list[str]:
    """Warnings for a resumed sweep whose plugins' modules changed since its rows ran
    (their hash, version or entry differs from the one recorded in the rows)."""
    if not exp.runs:
        return []
    try:
        now = scenario_io.plugins_of(
            scenario_io.from_dict(exp.runs[0].scenario, exp.runs[0].source)
        )
    except UserError:
        return []
    if not now:
        return []
    rows = load_rows(out_dir)
    if "plugins" not in rows.columns:
        return []
    seen: dict[tuple[str, str], set[tuple[Any, Any]]] = {}
    for text in rows["plugins"].dropna():
        for role, rec in (json.loads(text) if text else {}).items():
            seen.setdefault((role, rec["entry"]), set()).add((rec["module_hash"], rec["version"]))
    out = []
    for role, p in now.items():
        before = seen.get((role, p.entry))
        if before and any(h != p.module_hash or v != p.version for h, v in before):
            out.append(
                f"warning: the {role} plugin {p.entry} changed since these rows ran "
                f"(module hash {sorted(str(h) for h, _ in before)} -> {p.module_hash}); "
                "the finished rows are kept as they are"
            )
    return out


ROW_BATCH = 500  # rows per Parquet part


class RowStore:
    """The rows of a sweep folder: a flushed journal, compacted into Parquet parts."""

    def __init__(self, out: Path) -> None:
        self.runs = out / "runs"
        self.runs.mkdir(parents=True, exist_ok=True)
        self.journal = self.runs / JOURNAL
        # the journal as a kill left it: its complete rows that no part holds yet, written
        # anew (a cut last line would swallow the next row appended to it)
        in_parts = _part_keys(self.runs)
        rows = {r["key"]: r for r in _journal_rows(self.journal) if r["key"] not in in_parts}
        self._pending = list(rows.values())
        tmp = self.runs / f".{JOURNAL}.{os.getpid()}.tmp"
        tmp.write_text("".join(json.dumps(r) + "\n" for r in self._pending), encoding="utf-8")
        os.replace(tmp, self.journal)
        self._file = self.journal.open("a", encoding="utf-8")

    def add(self, row: dict[str, Any]) -> None:
        """Keep ``row`` (on disk before this returns)."""
        self._file.write(json.dumps(row) + "\n")
        self._file.flush()
        self._pending.append(row)
        if len(self._pending) >= ROW_BATCH:
            self.compact()

    def compact(self) -> None:
        """Move the journal's rows into a new Parquet part and empty the journal."""
        import pandas as pd

        if not self._pending:
            return
        name = f"part-{time.time_ns():020d}-{os.getpid()}.parquet"
        tmp = self.runs / f".{name}.tmp"
        pd.DataFrame(self._pending).to_parquet(tmp, index=False)
        os.replace(tmp, self.runs / name)
        self._file.close()
        self._file = self.journal.open("w", encoding="utf-8")  # the rows are in the part
        self._pending = []

    def close(self) -> None:
        """Compact what is left and close the journal."""
        self.compact()
        self._file.close()


JOURNAL = "rows.jsonl"


def _journal_rows(journal: Path) -> list[dict[str, Any]]:
    """The complete lines of a journal (a line cut by a kill is not a row)."""
    if not journal.is_file():
        return []
    rows = []
    for line in journal.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and "key" in row:
            rows.append(row)
    return rows


def _part_keys(runs: Path) -> set[str]:
    """Keys of the rows in a folder's Parquet files (parts, and a row per file of earlier
    versions)."""
    import pyarrow
    import pyarrow.parquet as pq

    keys: set[str] = set()
    for f in runs.glob("*.parquet"):
        if f.name.startswith("part-"):
            try:
                table = pq.read_table(f, columns=["key"])
            except (OSError, ValueError, pyarrow.ArrowException) as exc:
                why = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
                raise SweepError(
                    f"{f}: not a Parquet file of rows ({why}); move it aside"
                ) from None
            keys.update(str(k) for k in table.column(0).to_pylist())
        else:
            keys.add(f.stem)
    return keys


def done_keys(out: Path) -> set[str]:
    """Keys that already have a row in a sweep folder (the journal read first: a part
    swapped in meanwhile is then seen too)."""
    runs = out / "runs"
    if not runs.is_dir():
        return set()
    keys = {str(r["key"]) for r in _journal_rows(runs / JOURNAL)}
    return keys | _part_keys(runs)


def run_sweep(
    exp: Expansion,
    out: str | Path,
    workers: int = 1,
    executor: str = "local",
    scheduler: str | None = None,
    resume: bool = False,
    progress: Callable[[int, int, str], None] | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    warn: Callable[[str], None] | None = None,
) -> dict[str, int]:
    """Run an expanded sweep into ``out``; returns counts of ok, failed and skipped runs.
    ``warn`` gets what the user should know (a plugin changed since the rows resumed)."""
    out_dir = Path(out)
    if out_dir.exists() and not out_dir.is_dir():
        raise SweepError(f"{out_dir}: exists and is a file; -o names the sweep's folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SweepError(f"{out_dir}: cannot write here ({exc.strerror or exc})") from None
    if not exp.runs:
        raise SweepError(
            f"{exp.path}: no valid run ({len(exp.invalid)} combinations rejected, listed above)"
        )
    with _lock(out_dir):
        return _run_sweep(
            exp, out_dir, workers, executor, scheduler, resume, progress, on_row,
            warn or (lambda line: print(line, file=sys.stderr)),
        )  # fmt: skip


@contextlib.contextmanager
def _lock(out_dir: Path, what: str = "sweep") -> Iterator[None]:
    """``<out>/.sweep.lock`` while a sweep (or a search) runs: a second one into the folder
    says who holds it; a lock whose process is gone is taken over."""
    lock = out_dir / ".sweep.lock"
    me = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.time()}
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                holder = json.loads(lock.read_text())
            except (OSError, ValueError):
                holder = {}
            pid, host = holder.get("pid"), holder.get("host")
            alive = host == me["host"] and isinstance(pid, int) and _alive(pid)
            if alive or (host and host != me["host"]):
                since = time.strftime("%H:%M:%S", time.localtime(holder.get("since", 0)))
                raise SweepError(
                    f"{out_dir}: another {what} (pid {pid} on {host}, since {since}) is writing "
                    "here; wait for it or use another -o"
                ) from None
            lock.unlink(missing_ok=True)  # its process is gone
            continue
        with os.fdopen(fd, "w") as f:
            json.dump(me, f)
        break
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _run_sweep(
    exp: Expansion,
    out_dir: Path,
    workers: int,
    executor: str,
    scheduler: str | None,
    resume: bool,
    progress: Callable[[int, int, str], None] | None,
    on_row: Callable[[dict[str, Any]], None] | None,
    warn: Callable[[str], None],
) -> dict[str, int]:
    (out_dir / "sweep.json").write_text(
        json.dumps(
            strict_json(
                {
                    "name": exp.name,
                    "file": exp.path,
                    "axes": exp.axes,
                    "runs": len(exp.runs),
                    "invalid": [{"values": v, "reason": r} for v, r in exp.invalid],
                }
            ),
            indent=2,
            allow_nan=False,
        )
        + "\n"
    )
    existing = done_keys(out_dir)
    if existing and not resume:
        raise SweepError(f"{out_dir} already holds {len(existing)} runs; use --resume")
    if existing:
        for line in plugin_changes(exp, out_dir):
            warn(line)
    todo = [r for r in exp.runs if r.key not in existing]
    counts = {"ok": 0, "failed": 0, "skipped": len(exp.runs) - len(todo)}
    finished = [0]

    store = RowStore(out_dir)

    def take(row: dict[str, Any]) -> None:
        store.add(row)
        counts[row["status"]] += 1
        finished[0] += 1
        if progress is not None:
            progress(finished[0], len(todo), f"{row['key']} {row['status']}")
        if on_row is not None:
            on_row(row)

    try:
        _execute_all(exp, todo, workers, executor, scheduler, take)
    finally:
        store.close()
    return counts


def lost(exc: WorkerLostError) -> SweepError:
    """A lost worker, as a batch says it: its finished rows are on disk."""
    return SweepError(f"{exc}; the rows finished so far are kept: --resume goes on from them")


def _execute_all(
    exp: Expansion,
    todo: list[Run],
    workers: int,
    executor: str,
    scheduler: str | None,
    take: Callable[[dict[str, Any]], None],
) -> None:
    # locally a few runs in flight per worker, each row let go once taken: the parent's
    # memory does not grow with the sweep; dask gets them all (its scheduler spreads them
    # over however many workers the cluster has)
    with open_pool(workers, executor, scheduler) as pool:
        queue = iter(todo)
        depth = len(todo) if executor == "dask" else 4 * pool.workers
        for r in itertools.islice(queue, depth):
            pool.submit(r.key, execute, r, exp.timeout)
        while pool.in_flight:
            try:
                finished = pool.done()
            except WorkerLostError as exc:
                raise lost(exc) from None
            for _, row in finished:
                take(row)
            for r in itertools.islice(queue, len(finished)):
                pool.submit(r.key, execute, r, exp.timeout)


def _read_part(f: Path) -> Any:
    """One Parquet part of a folder's rows; a broken one is a SweepError naming it."""
    import pandas as pd
    import pyarrow

    try:
        return pd.read_parquet(f)
    except (OSError, ValueError, pyarrow.ArrowException) as exc:
        why = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise SweepError(f"{f}: not a Parquet file of rows ({why}); move it aside") from None


def load_rows(out: str | Path) -> Any:
    """All rows of a sweep folder as a pandas DataFrame (one per key, sorted by key)."""
    import pandas as pd

    runs = Path(out) / "runs"
    journal = _journal_rows(runs / JOURNAL)  # first: a part swapped in meanwhile is read too
    frames = [_read_part(f) for f in sorted(runs.glob("*.parquet"))]
    if journal:
        frames.append(pd.DataFrame(journal))
    if not frames:
        raise SweepError(f"{out}: no runs")
    rows = pd.concat(frames, ignore_index=True).drop_duplicates("key", keep="last")
    return rows.sort_values("key", kind="stable").reset_index(drop=True)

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
result is one row, written atomically as ``<dir>/runs/<key>.parquet``: together the
files are a Parquet dataset (``pandas.read_parquet(<dir>/runs)``). A run that raises or
passes its timeout becomes a row with ``status = "failed"`` and the error; the sweep goes
on. ``--resume`` skips keys that already have a row, so a killed sweep finishes where it
stopped and no run appears twice.

Executors: ``local`` (a process pool; libsumo allows one simulation per process) and
``dask`` (``distributed``: a ``LocalCluster``, or a running scheduler by address, e.g.
one started by ``dask-jobqueue``'s ``SLURMCluster``; see the README).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import os
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim.config import scenario as scenario_io
from sim.config.errors import ScenarioError, SweepError
from sim.config.tomlio import read_toml


@dataclass(frozen=True)
class Run:
    """One expanded run: its key, the axis values and the resolved scenario."""

    key: str
    values: dict[str, Any]
    scenario: dict[str, Any]  # validated scenario as a dict (paths absolute)
    source: str  # the base scenario file, for relative paths


@dataclass(frozen=True)
class Expansion:
    """A sweep expanded: the valid runs and the rejected combinations with reasons."""

    name: str
    runs: list[Run]
    invalid: list[tuple[dict[str, Any], str]]
    timeout: float
    path: str = ""
    axes: list[str] = field(default_factory=list)


def _axis_values(path: Path, key: str, spec: Any) -> list[Any]:
    if isinstance(spec, list):
        if not spec:
            raise SweepError(f"{path}: axis '{key}' is empty")
        return spec
    if isinstance(spec, dict) and set(spec) == {"range"}:
        r = spec["range"]
        if not (isinstance(r, list) and len(r) == 3 and r[2] != 0):
            raise SweepError(f"{path}: axis '{key}': range = [start, stop, step], step != 0")
        start, stop, step = r
        n = int(np.floor((stop - start) / step + 1e-9)) + 1
        vals = [start + i * step for i in range(max(n, 0))]
        return [int(v) if all(isinstance(x, int) for x in r) else float(v) for v in vals]
    if isinstance(spec, dict) and set(spec) == {"linspace"}:
        a, b, n = spec["linspace"]
        return [float(v) for v in np.linspace(a, b, int(n))]
    raise SweepError(
        f"{path}: axis '{key}' must be a list, {{range = [start, stop, step]}} or "
        f"{{linspace = [a, b, n]}}, got {spec!r}"
    )


def _set(d: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node = d
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise SweepError(f"axis '{dotted}': '{p}' is not a table")
    node[parts[-1]] = value


def _absolutise(data: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    d = copy.deepcopy(data)
    for section, key in (("route", "map"), ("planner", "params"), ("planner", "reference")):
        v = d.get(section, {}).get(key)
        if isinstance(v, str) and not Path(v).is_absolute():
            d[section][key] = str((base_dir / v).resolve())
    return d


def run_key(resolved: dict[str, Any]) -> str:
    """SHA-256 (16 hex digits) of a resolved scenario."""
    return hashlib.sha256(json.dumps(resolved, sort_keys=True).encode()).hexdigest()[:16]


def expand(path: str | Path) -> Expansion:
    """Expand a sweep file into validated runs and rejected combinations."""
    p = Path(path)
    data = read_toml(p, SweepError, "sweep file not found")
    unknown = set(data) - {"sweep", "axes"}
    if unknown:
        raise SweepError(f"{p}: unknown table(s) {sorted(unknown)}; allowed: sweep, axes")
    head = data.get("sweep", {})
    bad = set(head) - {"name", "base", "mode", "timeout"}
    if bad:
        raise SweepError(
            f"{p}: [sweep] unknown key(s) {sorted(bad)}; allowed: name, base, mode, timeout"
        )
    if "base" not in head:
        raise SweepError(f"{p}: [sweep] needs 'base', the scenario to vary")
    mode = head.get("mode", "product")
    if mode not in ("product", "zip"):
        raise SweepError(f"{p}: [sweep] mode must be 'product' or 'zip', got {mode!r}")
    timeout = float(head.get("timeout", 600.0))
    if not 0.0 < timeout <= 86400.0:
        raise SweepError(f"{p}: [sweep] timeout = {timeout} is outside (0, 86400] s")
    base_path = (p.parent / head["base"]).resolve()
    base = read_toml(base_path, SweepError, "base scenario not found")
    base = _absolutise(base, base_path.parent)
    axes = {k: _axis_values(p, k, v) for k, v in data.get("axes", {}).items()}
    names = list(axes)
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
        d = copy.deepcopy(base)
        for k, v in values.items():
            _set(d, k, v)
        try:
            sc = scenario_io.from_dict(d, base_path)
        except ScenarioError as exc:
            invalid.append((values, str(exc).replace(str(base_path) + ": ", "")))
            continue
        resolved = sc.model_dump(mode="json")
        key = run_key(resolved)
        if key in seen:
            continue
        seen.add(key)
        runs.append(Run(key, values, resolved, str(base_path)))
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
        sc = scenario_io.from_dict(run.scenario, run.source)
        metrics = dict(run_scenario(sc, timeout=timeout).metrics)
        curves = metrics.pop("curves")
        row.update({k: v for k, v in metrics.items() if isinstance(v, (int, float))})
        row["curves"] = json.dumps(curves)
        row["status"] = "ok"
        row["error"] = ""
    except Exception as exc:  # recorded, and the sweep goes on
        row["status"] = "failed"
        row["error"] = f"{type(exc).__name__}: {exc}"
    row["elapsed_s"] = time.monotonic() - t0
    row["scenario"] = json.dumps(run.scenario, sort_keys=True)
    return row


def _write_row(out: Path, row: dict[str, Any]) -> None:
    import pandas as pd

    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    tmp = runs / f".{row['key']}.{os.getpid()}.tmp"
    pd.DataFrame([row]).to_parquet(tmp, index=False)
    os.replace(tmp, runs / f"{row['key']}.parquet")


def done_keys(out: Path) -> set[str]:
    """Keys that already have a row in a sweep folder."""
    runs = out / "runs"
    return {f.stem for f in runs.glob("*.parquet")} if runs.is_dir() else set()


def run_sweep(
    exp: Expansion,
    out: str | Path,
    workers: int = 1,
    executor: str = "local",
    scheduler: str | None = None,
    resume: bool = False,
    progress: Callable[[int, int, str], None] | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, int]:
    """Run an expanded sweep into ``out``; returns counts of ok, failed and skipped runs."""
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "sweep.json").write_text(
        json.dumps(
            {
                "name": exp.name,
                "file": exp.path,
                "axes": exp.axes,
                "runs": len(exp.runs),
                "invalid": [{"values": v, "reason": r} for v, r in exp.invalid],
            },
            indent=2,
        )
        + "\n"
    )
    existing = done_keys(out_dir)
    if existing and not resume:
        raise SweepError(f"{out_dir} already holds {len(existing)} runs; use --resume")
    todo = [r for r in exp.runs if r.key not in existing]
    counts = {"ok": 0, "failed": 0, "skipped": len(exp.runs) - len(todo)}
    finished = [0]

    def take(row: dict[str, Any]) -> None:
        _write_row(out_dir, row)
        counts[row["status"]] += 1
        finished[0] += 1
        if progress is not None:
            progress(finished[0], len(todo), f"{row['key']} {row['status']}")
        if on_row is not None:
            on_row(row)

    if executor == "dask":
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_completed

        cluster = None
        if scheduler:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            )
            client = Client(cluster)
        try:
            futures = [client.submit(execute, r, exp.timeout, pure=False) for r in todo]
            for fut in dask_completed(futures):
                take(fut.result())
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    elif workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futs = [pool.submit(execute, r, exp.timeout) for r in todo]
            for f in as_completed(futs):
                take(f.result())
    else:
        for r in todo:
            take(execute(r, exp.timeout))
    return counts


def load_rows(out: str | Path) -> Any:
    """All rows of a sweep folder as a pandas DataFrame."""
    import pandas as pd

    runs = Path(out) / "runs"
    files = sorted(runs.glob("*.parquet"))
    if not files:
        raise SweepError(f"{out}: no runs")
    return pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)

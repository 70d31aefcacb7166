"""Running a sweep: each run executed into a row, on the worker pool
(:mod:`sim.run.pool`), the rows kept as they come."""

from __future__ import annotations

import itertools
import json
import os
import socket
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sim.batch.sweep.keys import Expansion, Run, materialise
from sim.batch.sweep.lock import folder_lock
from sim.batch.sweep.rows import RowStore, done_keys, load_rows
from sim.config import scenario as scenario_io
from sim.config.errors import PluginError, SweepError, UserError, failed_end_reason
from sim.run.pool import WorkerLostError, open_pool
from sim.run.runner import from_interrupt, strict_json

#: a row's robustness of a requirement that is infinite (vacuous: every window it looks at
#: lies past the run's end): violated is a counter-example a search can rank, and finite
VACUOUS = 1e300


def execute(run: Run, timeout: float, isolate: bool = False) -> dict[str, Any]:
    """Run one expanded run; always returns a row (failed runs carry their error).
    ``isolate``: a run with a plugin goes in a forked child (:mod:`sim.run.isolate`)."""
    from sim.run.isolate import run_isolated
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
        if isolate and found:
            metrics = dict(run_isolated(sc, timeout=timeout).metrics)
        else:
            metrics = dict(run_scenario(sc, timeout=timeout).metrics)
        curves = metrics.pop("curves")
        row.update({k: v for k, v in metrics.items() if isinstance(v, (int, float))})
        for name, r in (metrics.get("requirements") or {}).items():  # a column each
            for part in ("robustness", "satisfied", "first_violation_s"):
                if part in r:
                    row[f"requirements.{name}.{part}"] = float(r[part])
            if r.get("vacuous"):  # +-inf: every window past the run's end (finite in rows)
                row[f"requirements.{name}.robustness"] = VACUOUS if r["satisfied"] else -VACUOUS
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
    with folder_lock(out_dir):
        return _run_sweep(
            exp, out_dir, workers, executor, scheduler, resume, progress, on_row,
            warn or (lambda line: print(line, file=sys.stderr)),
        )  # fmt: skip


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


def lost(exc: WorkerLostError, foreign: bool = False) -> SweepError:
    """A lost worker, as a batch says it: its finished rows are on disk. ``foreign``: the
    runs had plugins, which may end their process themselves."""
    why = (
        " (or a plugin in it ended its process: os._exit, a crash; --workers 1 runs each "
        "plugin run in a process of its own and makes it that run's error)"
        if foreign else ""
    )  # fmt: skip
    return SweepError(f"{exc}{why}; the rows finished so far are kept: --resume goes on from them")


def _runs_foreign_code(todo: list[Run]) -> bool:
    """Whether any run has a plugin or an FMU (each distinct planner, controller and
    vehicle table looked at once)."""
    from sim.config.scenario import runs_foreign_code

    seen: set[str] = set()
    for r in todo:
        parts = {k: r.scenario.get(k) for k in ("planner", "controller", "vehicle")}
        key = json.dumps(parts, sort_keys=True, default=str)
        if key not in seen:
            seen.add(key)
            if runs_foreign_code(parts):
                return True
    return False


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
    foreign = _runs_foreign_code(todo)
    with open_pool(workers, executor, scheduler) as pool:
        # in this process (one local worker), a plugin's run goes in a child of its own: a
        # plugin that ends its process (os._exit, a crash) is its row's error, not the end
        # of the sweep's process; in a worker process it is a lost worker, said as such
        alone = foreign and executor == "local" and workers == 1
        queue = iter(todo)
        depth = len(todo) if executor == "dask" else 4 * pool.workers
        for r in itertools.islice(queue, depth):
            pool.submit(r.key, execute, r, exp.timeout, alone)
        while pool.in_flight:
            try:
                finished = pool.done()
            except WorkerLostError as exc:
                raise lost(exc, foreign) from None
            for _, row in finished:
                take(row)
            for r in itertools.islice(queue, len(finished)):
                pool.submit(r.key, execute, r, exp.timeout, alone)

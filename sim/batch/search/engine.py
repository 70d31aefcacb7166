"""The search loop: ask the sampler, run the trial on the kind's pool, tell in trial order.

At most ``W`` trials are out at once (:func:`sim.batch.search.samplers.window`); trial
``n + W`` is asked right after trial ``n`` is told, and trials are told in their order,
so the sampler sees the same history whichever worker finishes first.
"""

from __future__ import annotations

import contextlib
import json
import math
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sim.batch.search.samplers import make_sampler, window
from sim.batch.search.spec import MAX_TRIALS, RESUMABLE, STUDY, SearchError, SearchSpec, breaks
from sim.batch.search.storage import (
    Stored,
    best_trial,
    in_memory,
    open_stored,
    quiet_optuna,
    tell,
)
from sim.batch.search.task import TrialKind, check_pool, trial_kind, trial_row
from sim.batch.sweep import RowStore, done_keys, folder_lock, load_rows, lost
from sim.config.errors import SweepError, UserError
from sim.run.pool import WorkerLostError, WorkerPool

Progress = Callable[[int, int, str], None]


@dataclass
class SearchOutcome:
    """What a search did: trial counts, the best trial and a counter-example found."""

    counts: dict[str, int]
    best: dict[str, Any] | None = None  # trial, value, params
    counter_example: int | None = None  # the first trial that broke the bound
    counter_row: dict[str, Any] | None = None  # its row (this run's; not one resumed from)
    told: int = 0  # trials told in this run
    stopped_early: bool = False
    #: [s] the search's own work in this process: sampling, the study database, the rows
    bookkeeping_s: float = 0.0
    notes: list[str] = field(default_factory=list)  # what the user should know


def run_search(
    spec: SearchSpec,
    out: str | Path,
    trials: int | None = None,
    workers: int = 1,
    executor: str = "local",
    scheduler: str | None = None,
    resume: bool = False,
    progress: Progress | None = None,
) -> SearchOutcome:
    """Run a search into ``out`` (``study.db``, ``runs/``, ``worst/``, ``search.json``)."""
    out_dir = Path(out)
    if out_dir.exists() and not out_dir.is_dir():
        raise SearchError(f"{out_dir}: exists and is a file; -o names the search's folder")
    if not resume and out_dir.is_dir() and not (out_dir / STUDY).exists():
        other = sorted(p.name for p in out_dir.iterdir() if p.name not in SEARCH_FILES)
        if other:
            raise SearchError(
                f"{out_dir}: holds {', '.join(other[:3])}{' ...' if len(other) > 3 else ''}, "
                "not a search's files; use another -o"
            )
    check_pool(spec, workers, executor)
    budget = _budget(spec, trials)
    made = True
    try:
        out_dir.mkdir(parents=True)  # made here, by this process (atomic: two searches race)
    except FileExistsError:
        made = False
    except OSError as exc:
        raise SearchError(f"{out_dir}: cannot write here ({exc.strerror or exc})") from None
    return _run_search(spec, out_dir, budget, workers, executor, scheduler, resume, progress, made)


#: what a search folder holds (a new search takes a folder of nothing else)
SEARCH_FILES = (STUDY, "runs", "worst", "search.json", ".sweep.lock", "report")


def _run_search(
    spec: SearchSpec, out_dir: Path, budget: int, workers: int, executor: str,
    scheduler: str | None, resume: bool, progress: Progress | None, made: bool = False,
) -> SearchOutcome:  # fmt: skip
    workers = max(1, workers)
    with folder_lock(out_dir, "search"), quiet_optuna():  # the folder is this search's now
        try:
            return _in_folder(spec, out_dir, workers, executor, scheduler, resume, progress, budget)
        except BaseException:
            if made and not done_keys(out_dir):  # it failed before a trial ended: it goes
                shutil.rmtree(out_dir, ignore_errors=True)
            raise


def _budget(spec: SearchSpec, trials: int | None) -> int:
    """The trials to run: ``--trials`` or the file's, the grid's size at most."""
    budget = spec.trials if trials is None else trials
    if not 1 <= budget <= MAX_TRIALS:
        raise SearchError(f"--trials {budget}: allowed 1 to {MAX_TRIALS}")
    if spec.sampler == "grid":
        budget = min(budget, math.prod(len(p.grid()) for p in spec.space))
    return budget


def _in_folder(
    spec: SearchSpec, out_dir: Path, workers: int, executor: str, scheduler: str | None,
    resume: bool, progress: Progress | None, budget: int,
) -> SearchOutcome:  # fmt: skip
    """The search in its locked folder: the study opened, the pool started, the trials."""
    db, created, notes = _open_folder(spec, out_dir, workers, resume)
    try:
        kind = trial_kind(spec, workers, executor, scheduler)
        pool = kind.pool()
    except BaseException:  # no workers (a scheduler that does not answer): no study either
        if created:
            (out_dir / STUDY).unlink(missing_ok=True)
        raise
    with pool:
        engine = Engine(spec, out_dir, db, kind, pool, workers, budget, resume, notes)
        return engine.run(progress)


def _open_folder(
    spec: SearchSpec, out_dir: Path, workers: int, resume: bool
) -> tuple[Stored, bool, list[str]]:
    """The folder's study (a new one, or the one to resume, checked against the file),
    whether it was made now, and notes for the user; ``search.json`` written."""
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
    stored = open_stored(db, spec, workers, create=created)
    study = stored.study
    before = study.user_attrs.get("search")
    ran_with = study.user_attrs.get("workers")
    if isinstance(ran_with, int) and ran_with != workers and spec.nodes is None:
        notes.append(
            f"note: this search ran with {ran_with} workers; with {workers} the trials from "
            f"here differ from those {ran_with} would draw (they are as valid)"
        )
    if before is None:
        study.set_user_attr("search", spec.fingerprint)
        study.set_user_attr("workers", workers)
    else:
        changed = _changes(before, spec.fingerprint)
        if changed:
            raise SearchError(
                f"{spec.path}: differs from the file this search ran ({'; '.join(changed[:3])})"
                f"; a resume may change only {list(RESUMABLE)}"[:600]
            )
    (out_dir / "search.json").write_text(json.dumps(_summary(spec), indent=2) + "\n")
    return stored, created, notes


def _summary(spec: SearchSpec) -> dict[str, Any]:
    """``search.json``: what the report needs of the search file."""
    b = spec.bound
    return {
        "name": spec.name,
        "file": str(spec.path),
        "objective": spec.objective.text(),
        "metric": spec.objective.metric,
        "direction": spec.objective.direction,
        "bound": None if b is None else [b.key, b.op, b.value],
        "space": [p.key for p in spec.space],
        "sampler": spec.sampler,
        "seed": spec.seed,
    }


def _changes(before: dict[str, Any], now: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(before) | set(now)):
        a, b = before.get(k), now.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _changes(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}: {json.dumps(a)[:60]} -> {json.dumps(b)[:60]}")
    return out


def _same_params(row: dict[str, Any], params: dict[str, Any]) -> bool:
    """Whether a row was written for these parameters (its ``axis.*`` values)."""
    return all(row.get(f"axis.{k}") == json.dumps(v) for k, v in params.items())


class Engine:
    """One search's ask/run/tell loop over an open study and pool."""

    def __init__(
        self,
        spec: SearchSpec,
        out_dir: Path,
        db: Stored,
        kind: TrialKind,
        pool: WorkerPool,
        workers: int,
        budget: int,
        resume: bool,
        notes: list[str],
    ) -> None:
        import optuna

        self.spec, self.kind, self.pool, self.workers = spec, kind, pool, workers
        self.path = out_dir / STUDY
        self.dists = spec.distributions()
        self.mem, self.mirror = in_memory(db, spec, workers, self.path)
        self.study = self.mem.study
        running = optuna.trial.TrialState.RUNNING
        trials = self.study.get_trials(deepcopy=False)
        done = [t for t in trials if t.state.is_finished()]
        self.asked = [t for t in trials if t.state == running]  # asked, never told: again
        self.counts = {"ok": 0, "failed": 0, "skipped": len(done)}
        self.outcome = SearchOutcome(self.counts, notes=notes)
        self.outcome.counter_example = self._found_before(done)
        self.to_ask = budget - len(done) - len(self.asked)
        self.total = max(0, budget - len(done))
        self.written = _untold_rows(out_dir, done) if resume else {}
        self.store = RowStore(out_dir)
        self.results: dict[int, dict[str, Any]] = {}  # trial number -> row, not told yet
        self.order: list[int] = []  # trials out, by number
        self.params_of: dict[int, dict[str, Any]] = {}
        self.told = 0
        first = kind.start()
        if first is not None and not trials:  # the first trial is the kind's start
            self.study.enqueue_trial(first)

    def _found_before(self, done: list[Any]) -> int | None:
        """The first counter-example among the trials told before a resume."""
        import optuna

        b = self.spec.objective.violate
        if b is None:
            return None
        complete = optuna.trial.TrialState.COMPLETE
        found = [
            t.number
            for t in done
            if t.state == complete and t.value is not None and breaks(b, t.value)
        ]
        return min(found) if found else None

    def run(self, progress: Progress | None) -> SearchOutcome:
        """Ask, run and tell until the budget is spent (or the first counter-example)."""
        try:
            for _ in range(window(self.workers)):
                self._ask_one()
            while self.order:
                self._wait_for(self.order[0])
                number = self.order.pop(0)
                row = self.results.pop(number)
                self._tell(number, row)
                if progress is not None:
                    v = row.get("objective")
                    text = f"{v:.4g}" if isinstance(v, float) else row.get("error", "")[:60]
                    progress(self.told, self.total, f"trial {number} {row['status']} {text}")
                self._ask_one()
        finally:
            self.store.close()
            self.mirror.close()
        self.outcome.best = best_trial(self.study)
        return self.outcome

    def _take(self, number: int, row: dict[str, Any]) -> None:
        row = trial_row(self.spec, number, self.params_of[number], row)
        t0 = time.perf_counter()
        self.store.add(row)
        self.outcome.bookkeeping_s += time.perf_counter() - t0
        self.results[number] = row

    def _start(self, number: int, params: dict[str, Any]) -> None:
        self.params_of[number] = params
        self.order.append(number)
        key = f"trial-{number:06d}"
        if key in self.written and _same_params(self.written[key], params):  # not told yet
            self.results[number] = self.written[key]
            return
        try:
            fn, args = self.kind.call(params)
        except UserError as exc:  # an invalid combination: a failed trial, with why
            failed = {"key": "", "status": "failed", "error": str(exc), "end_reason": "invalid"}
            self._take(number, failed)
            return
        self.pool.submit(number, fn, *args)

    def _ask_one(self) -> None:
        spec, outcome = self.spec, self.outcome
        if self.asked:
            t = self.asked.pop(0)
            params = dict(t.params)
            if set(params) != set(self.dists):  # the mirror writes a trial whole: not ours
                raise SearchError(
                    f"{self.path}: trial {t.number} is running without its parameters "
                    f"({sorted(params)}); this database was not written by ldmsim search"
                )
            self._start(t.number, params)
        elif self.to_ask > 0 and not (spec.stop_at_first and outcome.counter_example is not None):
            t0 = time.perf_counter()
            number = len(self.study.get_trials(deepcopy=False))
            self.study.sampler = make_sampler(spec, self.workers, number)
            t = self.study.ask(self.dists)
            self.mirror.asked(self.mem.trial(t.number))
            outcome.bookkeeping_s += time.perf_counter() - t0
            self.to_ask -= 1
            self._start(t.number, dict(t.params))

    def _wait_for(self, number: int) -> None:
        """Take rows from the pool until trial ``number``'s is in."""
        while number not in self.results:
            try:
                back = self.pool.done()
            except WorkerLostError as exc:
                raise lost(exc) from None
            if not back:  # pragma: no cover (a trial out is in results or the pool)
                raise RuntimeError(f"trial {number} is neither running nor done")
            for n, row in back:
                self._take(n, row)

    def _tell(self, number: int, row: dict[str, Any]) -> None:
        t0 = time.perf_counter()
        tell(self.study, number, row)
        self.mirror.told(self.mem.trial(number))
        self.outcome.bookkeeping_s += time.perf_counter() - t0
        self.mirror.check()
        self.counts["ok" if row["status"] == "ok" else "failed"] += 1
        self.told += 1
        b = self.spec.objective.violate
        v = row.get("objective")
        first = self.outcome.counter_example is None
        self.outcome.told = self.told
        if b is not None and v is not None and breaks(b, v) and first:
            self.outcome.counter_example = number
            self.outcome.counter_row = row
            if self.spec.stop_at_first:
                self.outcome.stopped_early = True


def _untold_rows(out_dir: Path, done: list[Any]) -> dict[str, dict[str, Any]]:
    """Rows of trials not told: asked before a kill (in the database, or asked again now
    with the same draw: the database may lag the rows by the last few trials)."""
    with contextlib.suppress(SweepError):
        told_before = {f"trial-{t.number:06d}" for t in done}
        return {
            r["key"]: r
            for r in load_rows(out_dir).to_dict("records")
            if r["key"] not in told_before
        }
    return {}

"""The study: its SQLite database (``DIR/study.db``), the copy in memory the sampler works
on (optuna's SQLite storage costs tens of milliseconds an ask), and the thread that keeps
the database in step with it (:class:`Mirror`), all through optuna's public storage API.
"""

from __future__ import annotations

import contextlib
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from sim.batch.search.samplers import make_sampler
from sim.batch.search.spec import SearchError, SearchSpec

DB_TIMEOUT = 10.0  # [s] a locked study database is waited for this long, then named
LOCK_RETRIES = 6  # the mirror's writes wait this many times more (a second each)
STUDY_NAME = "ldmsim"  # the study's name in the database
MEMORY_NAME = "ldmsim-memory"


@contextlib.contextmanager
def quiet_optuna() -> Iterator[None]:
    """optuna's info lines and experimental warnings off, for the duration."""
    import optuna

    level = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        try:
            yield
        finally:
            optuna.logging.set_verbosity(level)


@dataclass(frozen=True)
class Stored:
    """A study and the storage it lives in, with the study's id there."""

    study: Any
    storage: Any
    study_id: int

    def trial(self, number: int) -> Any:
        """The stored FrozenTrial of trial ``number``."""
        return self.storage.get_trial(
            self.storage.get_trial_id_from_study_id_trial_number(self.study_id, number)
        )


def check_study_file(db: Path) -> None:
    """``db`` is a study database ldmsim wrote (SQLite, optuna's tables, the ``ldmsim``
    study), looked at read-only: a zero-byte or foreign file is refused naming it, and left
    as it was."""
    import sqlite3

    def look(mode: str) -> tuple[set[str], set[str]]:
        uri = f"{db.resolve().as_uri()}?mode={mode}"  # percent-encoded: a '#' or '?' in it
        with sqlite3.connect(uri, uri=True, timeout=DB_TIMEOUT) as con:
            tables = {r[0] for r in con.execute("select name from sqlite_master")}
            if "studies" not in tables:
                return tables, set()
            return tables, {r[0] for r in con.execute("select study_name from studies")}

    try:
        try:
            tables, names = look("ro")
        except sqlite3.OperationalError as exc:
            if "readonly" not in str(exc):
                raise
            # a killed search left a hot journal: SQLite rolls it back on a read-write open
            # (its own recovery; nothing of optuna's is written)
            tables, names = look("rw")
    except sqlite3.Error as exc:
        if "locked" in str(exc):
            raise SearchError(f"{db}: the study database is locked by another process") from None
        raise SearchError(f"{db}: not a study database of ldmsim ({exc}); move it aside") from None
    if STUDY_NAME not in names:
        what = "an empty file" if not tables else f"no '{STUDY_NAME}' study in it"
        raise SearchError(f"{db}: not a study database of ldmsim ({what}); move it aside")


def open_study(db: Path, spec: SearchSpec | None, workers: int, create: bool) -> Any:
    """The study in ``db`` (created when ``create``); a locked or corrupt database is a
    SearchError naming it."""
    return open_stored(db, spec, workers, create).study


def open_stored(db: Path, spec: SearchSpec | None, workers: int, create: bool) -> Stored:
    """:func:`open_study` with its storage (the mirror writes to it)."""
    direction: Literal["minimize", "maximize"] = (
        "maximize" if spec is not None and spec.objective.direction == "maximize" else "minimize"
    )
    with quiet_optuna():
        return _open(db, spec, workers, create, direction)


def _open(db: Path, spec: SearchSpec | None, workers: int, create: bool, direction: Any) -> Stored:
    import optuna
    import sqlalchemy.exc

    sampler = make_sampler(spec, workers) if spec is not None else None
    if not create:
        check_study_file(db)  # read-only first: optuna writes its schema into what it opens
    try:
        storage = optuna.storages.RDBStorage(
            f"sqlite:///{db.resolve()}", engine_kwargs={"connect_args": {"timeout": DB_TIMEOUT}}
        )
        if create:
            study = optuna.create_study(
                storage=storage, study_name=STUDY_NAME, direction=direction, sampler=sampler
            )
        else:
            study = optuna.load_study(storage=storage, study_name=STUDY_NAME, sampler=sampler)
        return Stored(study, storage, storage.get_study_id_from_name(STUDY_NAME))
    except sqlalchemy.exc.OperationalError as exc:
        if "locked" in str(exc):
            raise SearchError(f"{db}: the study database is locked by another process") from None
        raise SearchError(f"{db}: not a study database ({str(exc.orig)[:120]})") from None
    except (sqlalchemy.exc.DatabaseError, KeyError, ValueError, RuntimeError) as exc:
        why = str(getattr(exc, "orig", None) or exc).splitlines()[0][:160]
        raise SearchError(f"{db}: not a study database of ldmsim ({why})") from None


def in_memory(db: Stored, spec: SearchSpec, workers: int, path: Path) -> tuple[Stored, Mirror]:
    """The study the search samples from, in memory, with every trial of ``db``; and the
    thread that keeps the database in step with it."""
    import optuna

    storage = optuna.storages.InMemoryStorage()
    study = optuna.create_study(
        storage=storage,
        study_name=MEMORY_NAME,
        direction=db.study.direction,
        sampler=make_sampler(spec, workers),
    )
    mem = Stored(study, storage, storage.get_study_id_from_name(MEMORY_NAME))
    for t in db.study.get_trials(deepcopy=False):
        storage.create_new_trial(mem.study_id, template_trial=t)
    return mem, Mirror(db, path)


class Mirror:
    """The study's SQLite database kept in step with the in-memory study by a thread of its
    own, in the order things happened: each trial once asked (with its parameters, state
    running), then told. A kill loses at most the last few of them; the rows have them,
    and a resume asks them again with the same draws (:func:`make_sampler`)."""

    def __init__(self, db: Stored, path: Path) -> None:
        import queue
        import threading

        self.db = db
        self.path = path
        self.ids: dict[int, int] = {}  # trial number -> the database's trial id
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
        storage = self.db.storage
        if what == "asked":
            self.ids[arg.number] = storage.create_new_trial(self.db.study_id, template_trial=arg)
            return
        trial_id = self.ids.get(arg.number)
        if trial_id is None:  # asked before a resume: it is in the database already
            trial_id = storage.get_trial_id_from_study_id_trial_number(self.db.study_id, arg.number)
        values = None if arg.values is None else list(arg.values)
        storage.set_trial_state_values(trial_id, arg.state, values)

    def check(self) -> None:
        """Raise now if the database could not be written (the search stops; its rows are
        kept and ``--resume`` goes on from them)."""
        if self.error is not None:
            why = str(getattr(self.error, "orig", None) or self.error).splitlines()[0][:160]
            raise SearchError(
                f"{self.path}: the study database could not be written ({why}); the rows are "
                "kept: --resume goes on from them"
            )

    def close(self) -> None:
        """Write what is queued and stop; a database that could not be written is said."""
        if self._thread.ident is not None:
            self._queue.put(None)
            self._thread.join()
        self.check()


def tell(study: Any, number: int, row: dict[str, Any]) -> None:
    """Tell the sampler a trial's row: its objective, or a failed trial."""
    import optuna

    if row.get("status") == "ok" and row.get("objective") is not None:
        study.tell(number, float(row["objective"]))
    else:
        study.tell(number, state=optuna.trial.TrialState.FAIL)


def best_trial(study: Any) -> dict[str, Any] | None:
    """The best finished trial: its number, value and parameters (None: none finished)."""
    import optuna

    good = study.get_trials(deepcopy=False, states=[optuna.trial.TrialState.COMPLETE])
    if not good:
        return None
    t = study.best_trial
    return {"trial": t.number, "value": t.value, "params": dict(t.params)}


def importances(study: Any) -> dict[str, float]:
    """optuna's parameter importances (its default evaluator); {} below 2 finished trials."""
    import optuna

    good = study.get_trials(deepcopy=False, states=[optuna.trial.TrialState.COMPLETE])
    if len(good) < 2:
        return {}
    with quiet_optuna():
        try:
            return dict(optuna.importance.get_param_importances(study))
        except (RuntimeError, ValueError):
            return {}

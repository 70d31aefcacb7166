"""``ldmsim sbft generate``: a test generator written for the SBFT CPS tool competition run
unmodified against ldmsim, in either edition of its API.

- **2022 and later:** ``Generator(executor=, map_size=)``; ``executor.get_remaining_time()``
  is ``{"time-budget": seconds}``.
- **2021:** ``Generator(time_budget=, executor=, map_size=)``; it is the seconds.

The edition is read from the constructor (a ``time_budget`` parameter: 2021) unless
``--api`` names it. ``start()`` loops ``while not executor.is_over()`` and calls
``executor.execute_test(test)`` -> ``(outcome, description, execution_data)``.

**Budgets.** ``--time-budget`` is wall-clock seconds from the generator's start;
``--test-budget`` counts executed tests (invalid ones are not executed). When the budget
is spent the generator is stopped: ``execute_test`` raises :class:`BudgetSpent` (a
``BaseException``: a generator's ``except Exception`` does not swallow it), and a
generator that spends its time elsewhere is interrupted (``SIGUSR1``) once it is not in
a test, again every 0.5 s until it stops; one that still goes on ``GRACE`` seconds later
(a bare ``except:``) is ended with its statistics written, exit 4. With a test budget
alone, a generator that executes no test for ``IDLE_LIMIT`` seconds is stopped, and so is
one that makes ``MAX_INVALID_IN_A_ROW`` invalid tests in a row (invalid tests are not
executed, so they never spend a test budget). Both budgets may be given: the first spent
ends it. A test runs at most ``TEST_TIMEOUT`` seconds (or what is left of the time budget).
The statistics are written and the exit is 0.

**Outputs** in ``-o``: ``test.NNNN.json`` per test (the competition's keys, ldmsim's
metrics under ``ldmsim``), ``generation_stats.csv`` (the competition's columns) and
``generation_stats.json`` (also the real generation and execution times and the
simulated times of each test).
"""

from __future__ import annotations

import collections
import csv
import importlib
import inspect
import json
import os
import random
import signal
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim.config.errors import PLUGIN_EXIT, PluginRunError, UserError
from sim.config.supervise import verdict
from sim.ecosystem.sbft import road as sbft_road
from sim.ecosystem.sbft.execute import ERROR, FAIL, FIELDS, INVALID, PASS, execute, sut_table
from sim.ecosystem.sbft.tests import RoadTest

IDLE_LIMIT = 600.0  # [s] with a test budget alone: a generator that executes no test
MAX_INVALID_IN_A_ROW = 10_000  # invalid tests in a row that end a generation
GRACE = 10.0  # [s] a generator stopped that goes on anyway (a bare except) is ended after
TEST_TIMEOUT = 300.0  # [s] wall time of one test (a system under test that hangs)
STATS = ("test_generated", "test_valid", "test_invalid", "test_passed", "test_failed",
         "test_in_error", "total_execution_time")  # fmt: skip


#: a record as the competition's generators read it: by field (``state.oob_percentage``)
#: or as a tuple, in the competition's field order (the JSON file holds plain lists)
SimulationDataRecord = collections.namedtuple("SimulationDataRecord", FIELDS)  # type: ignore[misc]


class BudgetSpent(BaseException):
    """The budget is spent: the generator is stopped."""


@dataclass
class Options:
    """``ldmsim sbft generate``'s options, checked before anything runs."""

    time_budget: float | None = None  # [s]
    test_budget: int | None = None
    map_size: float = 200.0  # [m]
    oob_tolerance: float = 0.95
    speed_limit: float = 70.0  # [km/h]
    scenario: str | None = None
    seed: int | None = None

    def check(self) -> None:
        if self.time_budget is None and self.test_budget is None:
            raise UserError("sbft generate: give --time-budget SECONDS or --test-budget N")
        if self.time_budget is not None and not 0.0 < self.time_budget <= 1e7:
            raise UserError(f"--time-budget {self.time_budget:g}: allowed 0 < seconds <= 1e7")
        if self.test_budget is not None and not 1 <= self.test_budget <= 10_000_000:
            raise UserError(f"--test-budget {self.test_budget}: allowed 1 to 10000000 tests")
        if not 10.0 <= self.map_size <= 1e5:
            raise UserError(f"--map-size {self.map_size:g}: allowed 10 to 100000 m")
        if not 0.0 <= self.oob_tolerance <= 1.0:
            raise UserError(f"--oob-tolerance {self.oob_tolerance:g}: allowed 0 to 1")
        if not 0.0 < self.speed_limit <= 300.0:
            raise UserError(f"--speed-limit {self.speed_limit:g} km/h: allowed above 0, up to 300")


@dataclass
class Stats:
    """What a generation did: the competition's counts and ldmsim's times."""

    generated: int = 0
    valid: int = 0
    invalid: int = 0
    passed: int = 0
    failed: int = 0
    errors: int = 0
    execution_real_s: list[float] = field(default_factory=list)
    simulated_s: list[float] = field(default_factory=list)
    generation_real_s: list[float] = field(default_factory=list)  # between tests

    def row(self) -> list[Any]:
        return [self.generated, self.valid, self.invalid, self.passed, self.failed,
                self.errors, round(sum(self.execution_real_s), 6)]  # fmt: skip


class Executor:
    """The executor a generator is given (the module docstring)."""

    def __init__(self, out: Path, opts: Options, edition: str) -> None:
        self.out, self.opts, self.edition = out, opts, edition
        self.sut, self.source = sut_table(opts.scenario, opts.speed_limit)
        self.stats = Stats()
        self.start = time.monotonic()
        self.last = self.start  # the end of the last test (or the start)
        self.in_test = False
        self.stopped = ""  # why the generator was stopped ("" : it returned)
        self.invalid_in_a_row = 0

    def _time_left(self) -> float:
        if self.opts.time_budget is None:
            return float("inf")
        return self.opts.time_budget - (time.monotonic() - self.start)

    def is_over(self) -> bool:
        """Whether the budget is spent (or the generator makes nothing but invalid tests)."""
        tests = self.opts.test_budget
        over = self._time_left() <= 0.0 or (tests is not None and self.stats.valid >= tests)
        if over:
            self.stopped = self.stopped or "budget"
        elif self.invalid_in_a_row >= MAX_INVALID_IN_A_ROW:
            self.stopped, over = self.stopped or "invalid", True
        return over

    def idle(self) -> bool:
        """A generator with a test budget alone that has executed no test for IDLE_LIMIT."""
        alone = self.opts.time_budget is None
        return alone and time.monotonic() - self.last > IDLE_LIMIT

    def get_remaining_time(self) -> Any:
        """The seconds left (2021), or ``{"time-budget": seconds}`` (2022 and later)."""
        left = max(self._time_left(), 0.0)
        return left if self.edition == "2021" else {"time-budget": left}

    def execute_test(self, test: Any) -> tuple[str, str, list[Any]]:
        """Check and drive a test; its outcome, description and records."""
        if self.is_over():
            self.stopped = self.stopped or "budget"
            raise BudgetSpent
        now = time.monotonic()
        self.stats.generation_real_s.append(now - self.last)
        self.in_test = True
        try:
            return self._execute(test if isinstance(test, RoadTest) else RoadTest(test))
        finally:
            self.in_test = False
            self.last = time.monotonic()

    def _execute(self, test: RoadTest) -> tuple[str, str, list[Any]]:
        st = self.stats
        st.generated += 1
        test.id = st.generated
        checked = sbft_road.check(test.road_points, self.opts.map_size)
        test.set_validity(checked.valid, checked.message)
        if not checked.valid:
            st.invalid += 1
            self.invalid_in_a_row += 1
            test.test_outcome, test.description = INVALID, checked.message
        else:
            st.valid += 1
            self.invalid_in_a_row = 0
            left = self._time_left()
            timeout = TEST_TIMEOUT if left == float("inf") else max(min(TEST_TIMEOUT, left), 1.0)
            done = execute(checked.nodes, self.sut, self.source, self.opts.oob_tolerance,
                           timeout)  # fmt: skip
            st.execution_real_s.append(done.real_s)
            st.simulated_s.append(done.simulated_s)
            st.passed += done.outcome == PASS
            st.failed += done.outcome == FAIL
            st.errors += done.outcome == ERROR
            test.test_outcome, test.description = done.outcome, done.description
            test.execution_data = done.records
            test.ldmsim = {k: v for k, v in done.metrics.items() if k != "curves"}
        (self.out / f"test.{test.id:04d}.json").write_text(test.to_json())
        records = [SimulationDataRecord(*r) for r in test.execution_data]
        return str(test.test_outcome), str(test.description), records

    def write_stats(self) -> None:
        st = self.stats
        with (self.out / "generation_stats.csv").open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(STATS)
            w.writerow(st.row())
        extra = {
            **dict(zip(STATS, st.row(), strict=True)),
            "generation_real_times": st.generation_real_s,
            "execution_real_times": st.execution_real_s,
            "execution_simulated_times": st.simulated_s,
            "stopped": self.stopped or "returned",
            "edition": self.edition,
            "wall_s": time.monotonic() - self.start,
        }
        (self.out / "generation_stats.json").write_text(json.dumps(extra, indent=1) + "\n")


@contextmanager
def _pipeline(module_path: str | None) -> Any:
    """``code_pipeline`` importable as ldmsim's own while the generator runs; the module
    path first on ``sys.path``; both as they were afterwards."""
    # by name: the API package is built on this module (no import cycle)
    code_pipeline = importlib.import_module("sim.ecosystem.sbft.code_pipeline")
    before = {k: v for k, v in sys.modules.items() if k.split(".")[0] == "code_pipeline"}
    path = list(sys.path)
    sys.modules["code_pipeline"] = code_pipeline
    for sub in ("tests_generation", "executors"):
        sys.modules[f"code_pipeline.{sub}"] = importlib.import_module(
            f"sim.ecosystem.sbft.code_pipeline.{sub}"
        )
    if module_path is not None:
        sys.path.insert(0, str(Path(module_path).resolve()))
    try:
        yield
    finally:
        sys.path[:] = path
        for k in [k for k in sys.modules if k.split(".")[0] == "code_pipeline"]:
            del sys.modules[k]
        sys.modules.update(before)


def load_generator(module_name: str, class_name: str) -> Any:
    """The generator class (inside :func:`_pipeline`); one line naming what is missing."""
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.startswith("code_pipeline"):
            raise UserError(
                f"--module-name {module_name}: it imports {exc.name}, which ldmsim's "
                "code_pipeline does not provide (it has code_pipeline.tests_generation."
                "RoadTestFactory and code_pipeline.executors.AbstractTestExecutor)"
            ) from None
        raise UserError(
            f"--module-name {module_name}: cannot import it ({exc}); give --module-path"
        ) from None
    except ImportError as exc:
        raise UserError(f"--module-name {module_name}: cannot import it ({exc})") from None
    except BaseException as exc:  # the module's own code broke on import
        raise _generator_error(exc, f"importing {module_name}") from None
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        raise UserError(f"--module-name {module_name}: has no class {class_name!r}")
    return cls


def edition_of(cls: type, api: str | None) -> str:
    """The API edition: ``--api``, else 2021 where the constructor takes ``time_budget``."""
    if api is not None:
        return api
    try:
        params = inspect.signature(cls).parameters
    except (TypeError, ValueError):
        return "2022"
    return "2021" if "time_budget" in params else "2022"


def _generator_error(exc: BaseException, when: str) -> PluginRunError:
    import traceback

    frames = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)[-6:])
    return PluginRunError(
        f"error in the test generator while {when}: {type(exc).__name__}: {exc}", frames
    )


@contextmanager
def _budget_watch(ex: Executor) -> Any:
    """Interrupts a generator that spends its budget (or ``IDLE_LIMIT``) outside a test."""
    main = threading.main_thread()
    if threading.current_thread() is not main:
        yield
        return
    done = threading.Event()

    def fire(signum: int, frame: Any) -> None:
        if not done.is_set():  # once the generator is left, a late signal does nothing
            raise BudgetSpent

    def watch() -> None:
        first = None  # when the generator was first told to stop
        while not done.wait(0.05 if first is None else 0.5):
            if ex.in_test:
                continue
            if first is None:
                idle = ex.idle()
                if not (ex.is_over() or idle):
                    continue
                ex.stopped = ex.stopped or ("idle" if idle else "budget")
                first = time.monotonic()
            elif time.monotonic() - first > GRACE:  # it swallows the stop: end it here
                ex.write_stats()
                print(f"ldmsim: error in the test generator: it went on {GRACE:g} s after its "
                      "budget's end (it catches BaseException); its statistics are written",
                      file=sys.stderr, flush=True)  # fmt: skip
                verdict(PLUGIN_EXIT)  # the process's exit code (sim.config.supervise)
                os._exit(PLUGIN_EXIT)
            signal.pthread_kill(main.ident or 0, signal.SIGUSR1)  # again, until it stops

    previous = signal.signal(signal.SIGUSR1, fire)
    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()  # first: the handler stops raising, the watcher stops sending
        thread.join()
        signal.signal(signal.SIGUSR1, previous)


def generate(
    module_name: str, class_name: str, out: str | Path, opts: Options,
    module_path: str | None = None, api: str | None = None,
    progress: Any = None,
) -> Executor:  # fmt: skip
    """Run the generator (the module docstring); returns its executor (its statistics)."""
    opts.check()
    if opts.scenario is not None:
        sut_table(opts.scenario, opts.speed_limit)  # a broken scenario before anything runs
    target = Path(out)
    if target.exists() and (not target.is_dir() or any(target.iterdir())):
        raise UserError(f"-o {target}: exists and is not an empty folder")
    target.mkdir(parents=True, exist_ok=True)
    with _pipeline(module_path):
        cls = load_generator(module_name, class_name)
        edition = edition_of(cls, api)
        ex = Executor(target, opts, edition)
        if progress is not None:
            ex_execute = ex._execute

            def counted(test: RoadTest) -> tuple[str, str, list[Any]]:
                result = ex_execute(test)
                progress(ex.stats)
                return result

            ex._execute = counted  # type: ignore[method-assign]
        if opts.seed is not None:
            random.seed(opts.seed)
            np.random.seed(opts.seed % 2**32)  # noqa: NPY002 (the generator's global one)
        try:
            with _budget_watch(ex):
                kwargs: dict[str, Any] = {"executor": ex, "map_size": int(opts.map_size)}
                if edition == "2021":
                    kwargs["time_budget"] = opts.time_budget
                try:
                    gen = cls(**kwargs)
                except (BudgetSpent, KeyboardInterrupt):
                    raise
                except BaseException as exc:
                    raise _generator_error(exc, "constructing it") from None
                try:
                    gen.start()
                except (BudgetSpent, KeyboardInterrupt):
                    raise
                except BaseException as exc:
                    raise _generator_error(exc, "running start()") from None
        except BudgetSpent:
            pass
        finally:
            for _ in range(3):  # a stop signal in flight as the generator was left
                try:
                    ex.write_stats()
                    break
                except BudgetSpent:
                    continue
    return ex

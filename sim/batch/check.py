"""CI smoke gates: scenario files with an ``[expect]`` table of metric bounds.

::

    [expect]
    border_violation_ratio = 0          # a number: equal (to 1e-12)
    rms_tracking_error_m = "<= 0.05"    # a string: <=, <, >=, >, == and a number
    "curves.2.min_border_distance_m" = ">= 0.5"   # a curve's metric, by curve number

``ldmsim check scenarios/smoke/ [more.toml ...] [--junit results.xml]`` runs every
scenario of the folders (their ``*.toml``, and ``*/scenario.toml``: a search's ``worst/``)
and files given, prints each metric
against its bound and exits non-zero naming what broke; a scenario that raises is
reported and the others still run.
"""

from __future__ import annotations

import itertools
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sim.config.bounds import metric_value, parse_bounds
from sim.config.errors import ScenarioError


@dataclass(frozen=True)
class BoundResult:
    """One bound of one scenario: what was measured and whether it held."""

    key: str
    op: str
    bound: float
    value: float | None  # None: the metric is missing
    ok: bool
    message: str
    shown: str = ""  # the line the check prints (the message where empty)

    @property
    def said(self) -> str:
        return self.shown or self.message


@dataclass(frozen=True)
class RequirementResult:
    """One requirement of one scenario: its robustness and whether it held."""

    name: str
    formula: str
    robustness: float | None  # None: vacuous (every window past the run's end)
    satisfied: bool
    first_violation_s: float | None

    @property
    def passed(self) -> bool:
        """It held, and over something: a requirement whose every window lies past the
        run's end is true of nothing (rtamt's +inf) and passes no gate."""
        return self.satisfied and self.robustness is not None

    @property
    def message(self) -> str:
        value = "vacuous" if self.robustness is None else f"{self.robustness:.6g}"
        if self.passed:
            return f"requirement {self.name}: robustness {value}, held"
        if self.satisfied:
            return (
                f"requirement {self.name}: vacuous: every window it looks at lies past the "
                f"run's end, so it measured nothing ({self.formula})"
            )
        at = (
            ""
            if self.first_violation_s is None
            else f", first at t = {self.first_violation_s:.2f} s"
        )
        return f"requirement {self.name}: robustness {value}, violated{at} ({self.formula})"


@dataclass
class ScenarioResult:
    """The bounds of one scenario file, or the error that stopped it."""

    file: Path
    name: str
    bounds: list[BoundResult] = field(default_factory=list)
    error: str = ""  # the scenario could not be run
    seconds: float = 0.0
    ended: str = ""  # how the run ended (sim.run.metrics.end_line)
    end_reason: str = ""  # completed, left_lane, left_road, ..., timeout, planner_error
    requirements: list[RequirementResult] = field(default_factory=list)

    @property
    def completed(self) -> bool:
        """The run reached its stop on its road (``end_reason`` completed)."""
        return self.end_reason == "completed"

    @property
    def passed(self) -> bool:
        """It ran, it completed, every bound and every requirement held."""
        return (
            not self.error
            and self.completed
            and all(b.ok for b in self.bounds)
            and all(r.passed for r in self.requirements)
        )


@dataclass
class CheckReport:
    """What ``ldmsim check`` found."""

    scenarios: list[ScenarioResult] = field(default_factory=list)

    def failures(self) -> list[str]:
        """One line per broken bound or broken scenario."""
        out = []
        for s in self.scenarios:
            if s.error:
                out.append(f"{label(s.file)}: {s.error}")
            elif not s.completed:  # a run that left its lane or slid does not pass
                out.append(f"{label(s.file)}: the run did not complete: {s.ended}")
            out += [f"{label(s.file)}: {b.message}" for b in s.bounds if not b.ok]
            out += [f"{label(s.file)}: {r.message}" for r in s.requirements if not r.passed]
        return out

    def count(self) -> int:
        """Bounds checked."""
        return sum(len(s.bounds) for s in self.scenarios)

    def tally(self) -> str:
        """``3 passed, 1 failed, 0 errored in 12.3 s``, as pytest sums up."""
        errored = sum(bool(s.error) for s in self.scenarios)
        failed = sum(not s.error and not s.passed for s in self.scenarios)
        passed = len(self.scenarios) - errored - failed
        seconds = sum(s.seconds for s in self.scenarios)
        return f"{passed} passed, {failed} failed, {errored} errored in {seconds:.1f} s"


def label(f: Path) -> str:
    """How a scenario file is named in the output: its name, with its folder for a
    ``scenario.toml`` (one of a search's ``worst/`` folders)."""
    parent = f.resolve().parent.name  # run inside the folder: its name, not "/"
    return f"{parent}/{f.name}" if f.name == "scenario.toml" and parent else f.name


def scenario_files(paths: Iterable[str | Path]) -> list[Path]:
    """The scenario files of files and folders (a folder's ``*.toml``, sorted)."""
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():  # its scenario files, and the scenario.toml of each folder in it
            found = sorted(p.glob("*.toml")) + sorted(p.glob("*/scenario.toml"))
            if not found:
                raise ScenarioError(f"{p}: no scenario files (*.toml) in this folder")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise ScenarioError(f"{p}: no such scenario file or folder")
    return files


def selects(expr: str, names: Iterable[str]) -> bool:
    """Whether ``-k expr`` selects a scenario of ``names`` (its file's stem, its name), as
    pytest's ``-k`` does: words matched as case-insensitive substrings, with ``and``,
    ``or``, ``not`` and parentheses. A UserError says what a broken expression is."""
    import re

    from sim.config.errors import UserError

    text = " ".join(names).lower()
    tokens = re.findall(r"\(|\)|[^\s()]+", expr)
    if not tokens:
        raise UserError(f"-k {expr!r}: give a word of a scenario's name (and, or, not, ())")
    code = []
    for tok in tokens:
        if tok in ("and", "or", "not", "(", ")"):
            code.append(tok)
        else:
            code.append(repr(tok.lower() in text))
    import warnings

    try:  # only True, False, and, or, not and parentheses reach eval
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # "True (False)": a SyntaxWarning, then a call
            return bool(eval(" ".join(code), {"__builtins__": {}}, {}))
    except Exception:  # a syntax error, or "True (False)" calling a bool
        raise UserError(
            f"-k {expr!r}: not an expression of words with and, or, not and parentheses"
        ) from None


def check_paths(
    paths: Iterable[str | Path],
    out: Callable[[str], None] = print,
    timeout: float | None = None,
    select: str | None = None,
    first_failure: bool = False,
    sets: Sequence[str] = (),
    workers: int = 1,
) -> CheckReport:
    """Run the scenarios of files and folders against their bounds (see the module doc);
    ``select``: only those ``-k`` selects (:func:`selects`); ``first_failure``: stop after
    the first scenario that fails or errs (``-x``); ``sets``: ``--set`` options for every
    scenario; ``workers``: scenarios run at once (local processes), their results said and
    judged in file order, as one worker would."""
    from sim.config import scenario as scenario_io

    report = CheckReport()
    files = scenario_files(paths)
    # every gate file read before any run: a mistake in one is the input's (exit 2), not a
    # broken bound (exit 1), and no run is spent before it is said
    loaded = {f: scenario_io.load(f, sets) for f in files}
    if select is not None:
        files = [f for f in files if selects(select, (f.stem, loaded[f].name, label(f)))]
        if not files:
            from sim.config.errors import NothingSelectedError

            raise NothingSelectedError(
                f"-k {select!r} selects none of the {len(loaded)} scenario(s)"
            )
    for f, outcome in _outcomes(files, loaded, timeout, workers):
        report.scenarios.append(_judge(f, loaded[f], outcome, out))
        if first_failure and not report.scenarios[-1].passed:
            break  # before the next scenario runs
    return report


def run_gate(sc: Any, timeout: float | None) -> dict[str, Any]:
    """One scenario's run for its gate: its metrics, or its error (what the parent says),
    and its wall time. Picklable both ways: a pool's worker runs it."""
    from sim.config import scenario as scenario_io
    from sim.config.errors import failed_end_reason
    from sim.run.isolate import run_isolated
    from sim.run.runner import from_interrupt, run_scenario

    t0 = time.monotonic()
    try:
        if scenario_io.plugins_of(sc):  # someone else's code: a process of its own
            metrics = run_isolated(sc, timeout=timeout).metrics
        else:
            metrics = run_scenario(sc, timeout=timeout).metrics
    except Exception as exc:  # a broken scenario is reported, the batch goes on
        if from_interrupt(exc):  # a Ctrl-C inside compiled code: the batch stops
            raise KeyboardInterrupt from exc
        return {
            "error": f"raised {type(exc).__name__}: {exc}",
            "detail": "".join(traceback.format_exception_only(exc)).rstrip(),
            "end_reason": failed_end_reason(exc),
            "seconds": time.monotonic() - t0,
        }
    return {"metrics": metrics, "seconds": time.monotonic() - t0}


def _outcomes(
    files: list[Path], loaded: dict[Path, Any], timeout: float | None, workers: int
) -> Iterator[tuple[Path, dict[str, Any]]]:
    """Each file's :func:`run_gate`, in file order (``workers`` of them at once)."""
    if workers <= 1:
        for f in files:
            yield f, run_gate(loaded[f], timeout)
        return
    from sim.run.pool import open_pool

    done: dict[int, dict[str, Any]] = {}
    with open_pool(workers) as pool:
        queue = iter(enumerate(files))
        for k, f in itertools.islice(queue, 2 * workers):
            pool.submit(k, run_gate, loaded[f], timeout)
        for k, f in enumerate(files):
            while k not in done:
                for tag, outcome in pool.done():
                    done[tag] = outcome
                    for j, g in itertools.islice(queue, 1):
                        pool.submit(j, run_gate, loaded[g], timeout)
            yield f, done.pop(k)


def _judge(f: Path, sc: Any, outcome: dict[str, Any], out: Callable[[str], None]) -> ScenarioResult:
    """A scenario's result from its run: its ending, every bound and requirement, said."""
    from sim.run.metrics import end_line

    result = ScenarioResult(f, sc.name, seconds=outcome["seconds"])
    bounds = parse_bounds(sc.expect)
    if not bounds and not sc.requirements:
        out(f"{label(f)}: no [expect] bounds; run only")
    if "error" in outcome:
        result.error, result.end_reason = outcome["error"], outcome["end_reason"]
        out(f"{label(f)}: {result.error}")
        out(outcome["detail"])
        return result
    metrics = outcome["metrics"]
    result.ended, result.end_reason = end_line(metrics), str(metrics["end_reason"])
    out(f"{label(f)}: {result.ended}")
    for b in bounds:
        r = _bound(b, metrics)
        result.bounds.append(r)
        out(f"{label(f)}: {r.said}  {'ok' if r.ok else 'FAIL'}")
    result.requirements = _requirements(sc.requirements, metrics)
    for q in result.requirements:
        out(f"{label(f)}: {q.message}  {'ok' if q.passed else 'FAIL'}")
    return result


def _bound(b: Any, metrics: dict[str, Any]) -> BoundResult:
    """One bound against the run's metrics."""
    try:
        v = metric_value(metrics, b.key)
    except KeyError as exc:
        why = str(exc.args[0]) if exc.args else str(exc)
        return BoundResult(b.key, b.op, b.value, None, False, f"{b.key}: {why}")
    ok = b.holds(v)
    x, bound = f"{v:.6g}", f"{b.value:g}"
    if x == bound and v != b.value:  # alike to six digits: show where they part
        x, bound = repr(v), repr(b.value)
    message = f"{b.key} = {x} " + (f"{b.op} {bound}" if ok else f"breaks {b.op} {bound}")
    return BoundResult(b.key, b.op, b.value, v, ok, message, f"{b.key} = {x} {b.op} {bound}")


def _requirements(formulas: dict[str, str], metrics: dict[str, Any]) -> list[RequirementResult]:
    """The scenario's requirements as the run's metrics give them."""
    got = metrics.get("requirements") or {}
    out = []
    for name, text in formulas.items():
        r = got.get(name, {})
        out.append(RequirementResult(
            name, text, r.get("robustness"), bool(r.get("satisfied", False)),
            r.get("first_violation_s"),
        ))  # fmt: skip
    return out


def check_folder(folder: str | Path, out: Callable[[str], None] = print) -> list[str]:
    """Run the scenarios of a folder against their bounds; returns the failures."""
    return check_paths([folder], out).failures()


def write_junit(report: CheckReport, path: str | Path) -> Path:
    """The report as JUnit XML: a test suite per scenario, a test case per bound.

    A broken bound is a ``<failure>`` with the measured value and the bound; each scenario
    has a ``run`` test case, a ``<failure>`` where the run did not complete (it left its
    lane, slid, ran out of steps); a scenario that could not run is one ``<error>`` test
    case. GitHub Actions, GitLab and Jenkins read this format.
    """
    from xml.etree import ElementTree as ET

    root = ET.Element("testsuites", name="ldmsim check")
    totals = {"tests": 0, "failures": 0, "errors": 0}
    for s in report.scenarios:
        cases = len(s.bounds) + len(s.requirements) + 1  # + the run itself
        failures = sum(not b.ok for b in s.bounds) + int(not s.error and not s.completed)
        failures += sum(not r.passed for r in s.requirements)
        errors = 1 if s.error else 0
        suite = ET.SubElement(
            root,
            "testsuite",
            name=s.name,
            file=str(s.file),
            tests=str(cases),
            failures=str(failures),
            errors=str(errors),
            time=f"{s.seconds:.3f}",
        )
        props = ET.SubElement(suite, "properties")
        ET.SubElement(props, "property", name="end_reason", value=s.end_reason or "error")
        if s.ended:
            ET.SubElement(props, "property", name="ended", value=s.ended)
            ET.SubElement(suite, "system-out").text = s.ended
        totals["tests"] += cases
        totals["failures"] += failures
        totals["errors"] += errors
        if s.error:
            case = ET.SubElement(suite, "testcase", classname=s.name, name="run", time="0")
            ET.SubElement(case, "error", message=s.error, type="ScenarioError").text = s.error
            continue
        run = ET.SubElement(
            suite, "testcase", classname=s.name, name="run", time=f"{s.seconds:.3f}"
        )
        if not s.completed:
            ET.SubElement(
                run, "failure", message=f"the run did not complete: {s.ended}", type="NotCompleted"
            ).text = f"end_reason = {s.end_reason}"
        for b in s.bounds:
            case = ET.SubElement(
                suite, "testcase", classname=s.name, name=f"{b.key} {b.op} {b.bound:g}", time="0"
            )
            if not b.ok:
                measured = "missing" if b.value is None else f"{b.value:.6g}"
                ET.SubElement(
                    case, "failure", message=b.message, type="BoundBroken"
                ).text = f"measured {measured}; bound {b.op} {b.bound:g}"
        for q in s.requirements:
            _requirement_case(suite, s.name, q)
    for k, v in totals.items():
        root.set(k, str(v))
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(out, encoding="utf-8", xml_declaration=True)
    return out


def _requirement_case(suite: Any, classname: str, q: RequirementResult) -> None:
    """A requirement as a JUnit test case: its robustness and first violation in its
    properties, a failure where it is violated."""
    from xml.etree import ElementTree as ET

    case = ET.SubElement(suite, "testcase", classname=classname, name=f"requirement {q.name}",
                         time="0")  # fmt: skip
    props = ET.SubElement(case, "properties")
    ET.SubElement(props, "property", name="formula", value=q.formula)
    value = "vacuous" if q.robustness is None else repr(q.robustness)
    ET.SubElement(props, "property", name="robustness", value=value)
    if q.first_violation_s is not None:
        ET.SubElement(props, "property", name="first_violation_s", value=repr(q.first_violation_s))
    if not q.passed:
        ET.SubElement(
            case, "failure", message=q.message, type="RequirementViolated"
        ).text = q.formula

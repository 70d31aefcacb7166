"""The one run path: scenario -> parts -> closed loop (with traffic) -> metrics -> files.

:func:`run_scenario` is used by every command that simulates (``run``, ``check``,
``sweep`` locally and on dask, ``evaluate``, the benchmarks); the gymnasium environment
steps the same :class:`sim.run.loop.Simulation` built by the same :func:`setup`.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planner.types import Planner
from sim.config.catalog import select
from sim.config.errors import RunTimeoutError, ScenarioError
from sim.config.scenario import Scenario, plugins_of
from sim.run.assemble import Setup, setup
from sim.run.loop import Simulation
from sim.run.metrics import evaluate, traffic_metrics
from sim.run.result import SimResult
from sim.world.road import Road, scenario_road


@dataclass(frozen=True)
class RunOutput:
    """What a run gives: its record, its metrics, its road and its planner (with its log)."""

    result: SimResult
    metrics: dict[str, Any]
    road: Road
    planner: Planner
    #: the per-step signals the scenario's requirements named (timeseries.parquet's too)
    signals: dict[str, Any] = field(default_factory=dict)


def traffic_horizon(sc: Scenario, road: Road) -> float:
    """How long [s] SUMO's arrivals are drawn for: the route's duration, else twice the
    time the slowest set-point needs for the whole road (at least the run's longest)."""
    if sc.route.duration is not None:
        return sc.route.duration
    return 2.0 * road.length / max(sc.speed.slowest, 1.0)


def run_scenario(
    sc: Scenario,
    *,
    timeout: float | None = None,
    output: str | Path | None = None,
    metrics: bool = True,
    road: Road | None = None,
    force: bool = False,
    fast: bool = True,
) -> RunOutput:
    """Run a scenario: build its parts, drive it (among SUMO traffic if enabled), score it.

    Parameters
    ----------
    sc : Scenario
        A validated scenario.
    timeout : float, optional
        Wall-clock seconds after which the run is abandoned (``RunTimeoutError``).
    output : path, optional
        A folder to write ``metrics.json``, ``timeseries.parquet`` and ``scenario.json``.
    metrics : bool
        Compute the metrics (a caller that scores the record itself may skip them).
    road : Road, optional
        The scenario's road, already loaded.
    force : bool
        Replace an existing run folder at ``output`` (it is refused otherwise).
    fast : bool
        Take the loop's compiled path where it applies (:mod:`sim.run.fast`); ``False``
        runs every step in Python (the same record: a test compares the two).
    """
    deadline = None if timeout is None else time.monotonic() + timeout
    target = Path(output).absolute() if output is not None else None  # before any plugin runs
    staging = _staging(target, force, _inputs(sc)) if target is not None else None
    cwd = os.getcwd()
    try:
        with _watchdog(timeout, sc.source or sc.name):
            run = _run(sc, deadline, metrics, road, fast)
        _same_folder(sc, cwd)
        if staging is not None and target is not None:
            write_outputs(staging, sc, run)
            _replace(staging, target)
    finally:
        if os.getcwd() != cwd:
            os.chdir(cwd)
        if staging is not None and staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
    return run


def _same_folder(sc: Scenario, cwd: str) -> None:
    """A run's plugins left the working folder where it was: one that changed it is the
    plugin's error (ldmsim's relative paths would land elsewhere)."""
    now = os.getcwd()
    if now != cwd:
        from sim.config.errors import PluginRunError
        from sim.config.scenario import plugin_names

        who = plugin_names(sc)
        raise PluginRunError(
            f"error in {who}: the run changed the working folder from {cwd} to {now} "
            "(a plugin must not chdir)"
        )


@contextlib.contextmanager
def _watchdog(timeout: float | None, name: str = "the run") -> Iterator[None]:
    """The run's deadline for code that never returns to the loop's checks (a plugin that
    hangs in Python): SIGALRM raises :class:`RunTimeoutError` where it is stuck. Only in
    the main thread of a POSIX process (a dask worker's thread keeps the loop's checks)."""
    usable = (
        timeout is not None
        and hasattr(signal, "setitimer")
        and threading.current_thread() is threading.main_thread()
    )
    if not usable:
        yield
        return
    assert timeout is not None

    def fire(signum: int, frame: Any) -> None:
        raise RunTimeoutError(
            f"{name}: run abandoned after {timeout:g} s: timeout (still running{_where(frame)})"
        )

    previous = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, timeout + 1.0)  # the loop's own check comes first
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


_OURS = tuple(
    str(Path(__file__).resolve().parents[2] / p) for p in ("sim", "planner", "controllers")
)


def _where(frame: Any) -> str:
    """Where code that is not ldmsim's was stuck when the deadline fired: the outermost
    frame of it that ldmsim called (a plugin's method, its file and line), or nothing."""
    outer = None
    while frame is not None:
        if str(frame.f_code.co_filename).startswith(_OURS):
            if outer is not None:
                break
        else:
            outer = frame
        frame = frame.f_back
    if outer is None:
        return ""
    return f" in {outer.f_code.co_name} at {outer.f_code.co_filename}:{outer.f_lineno}"


RUN_FILES = ("metrics.json", "timeseries.parquet", "scenario.json")


def _inputs(sc: Scenario) -> list[Path]:
    """The files a run reads that a run folder could hold: its scenario file and its map."""
    found = [Path(sc.source)] if sc.source else []
    with contextlib.suppress(ScenarioError):  # a missing map is the run's own error
        found.append(sc.map_path())
    return found


def _staging(out: Path, force: bool, inputs: Sequence[Path] = ()) -> Path:
    """A fresh folder beside ``out`` to write the run into (checked before any work).
    ``--force`` replaces a run folder whole, but never one that holds a file the run reads
    (``inputs``: its scenario, its map) nor the current folder."""
    if out.exists() and not out.is_dir():
        raise ScenarioError(f"{out}: exists and is a file; -o names the folder of a run")
    if out.is_dir() and any(out.iterdir()):
        if not any((out / f).exists() for f in RUN_FILES):
            raise ScenarioError(
                f"{out}: a folder that is not a run folder and not empty; choose another -o"
            )
        if not force:
            raise ScenarioError(f"{out}: holds a run already; use --force to replace it")
        folder, here = out.resolve(), Path.cwd()
        for p in (here, *inputs):
            if p.exists() and (p.resolve() == folder or folder in p.resolve().parents):
                what = "is the current folder" if p == here else f"holds {p}, which the run reads"
                raise ScenarioError(
                    f"{out}: --force replaces a run folder whole, and this one {what}; write "
                    "the run elsewhere"
                )
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
        mask = os.umask(0)  # the run folder's mode as mkdir gives it (mkdtemp's is private)
        os.umask(mask)
        staging.chmod(0o777 & ~mask)
    except OSError as exc:
        raise ScenarioError(f"{out}: cannot write here ({exc.strerror or exc})") from None
    return staging


def _replace(staging: Path, out: Path) -> None:
    """Put the new run in place of ``out`` whole: never a mix of old and new files."""
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
    os.replace(staging, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _close(parts: Any) -> None:
    """The run's parts that hold outside resources (an FMU: its instance, its library, its
    extracted files) let go of them as the run ends."""
    from sim.run.fmu import FMUController

    inner = getattr(parts.controller, "inner", parts.controller)  # a guarded one's own
    if isinstance(inner, FMUController):
        inner.close()


def _run(
    sc: Scenario, deadline: float | None, metrics: bool, road: Road | None, fast: bool = True
) -> RunOutput:
    from sim.config.scenario import requirements_of

    formulas = requirements_of(sc)
    signals: dict[str, Any] = {}
    if not sc.traffic.enabled:
        s = setup(sc, road=road)
        try:
            result = _simulate(s, deadline, fast=fast)
        finally:
            _close(s)
        out = evaluate(result, s.road, formulas, signals) if metrics else {}
    else:
        from sim.world.traffic import SumoTraffic

        road = road or scenario_road(sc.net(), sc.route)
        vehicle = sc.vehicle
        with SumoTraffic(
            sc.map_path(),
            {"forward": list(road.edges), "backward": list(road.opposite_edges)},
            {"forward": list(road.edge_lengths), "backward": list(road.opposite_lengths)},
            sc.traffic,
            sc.dt,
            traffic_horizon(sc, road),
            sc.route.start,
            vehicle.length,
            vehicle.width,
            road.lanes[0] if road.lanes else 0,
        ) as tr:
            s = setup(sc, oncoming=lambda: tr.oncoming_near, road=road)
            try:
                result = _simulate(s, deadline, traffic=tr)
            finally:
                _close(s)
            log = tr.log
        out = evaluate(result, s.road, formulas, signals) if metrics else {}
        if metrics:
            out.update(
                traffic_metrics(
                    log,
                    result,
                    s.road,
                    s.vehicle,
                    time_gap=sc.traffic.oncoming_time_gap,
                    every=sc.traffic.step_every,
                )
            )
    out = {"scenario": sc.name, "seed": sc.seed, **out}
    return RunOutput(result, out, s.road, s.planner, signals)


def _simulate(
    s: Setup, deadline: float | None, traffic: Any | None = None, fast: bool = True
) -> SimResult:
    sc = s.scenario
    sim = Simulation(
        s.road,
        s.planner,
        s.controller,
        s.model,
        s.vehicle,
        s.sensor,
        dt=sc.dt,
        route=sc.route,
        speed=sc.speed,
        traffic=traffic,
        deadline=deadline,
        fast=fast,
    )
    return sim.run()


def from_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` was raised because of a Ctrl-C: its cause or context chain holds a
    ``KeyboardInterrupt`` (numba hands one back as a ``SystemError`` when the signal
    arrives inside compiled code). Handlers that record errors and go on re-raise these."""
    from sim.config.errors import PluginRunError

    if isinstance(exc, PluginRunError):  # a plugin's own KeyboardInterrupt is its error
        return False
    seen: BaseException | None = exc
    for _ in range(8):
        if isinstance(seen, KeyboardInterrupt):
            return True
        seen = (seen.__cause__ or seen.__context__) if seen is not None else None
    return False


def strict_json(value: Any) -> Any:
    """``value`` with every non-finite float replaced by ``None`` (strict JSON).

    ``null`` in a metrics file means "not measured": e.g. the smallest gap to an
    oncoming car on a run that met none.
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    return value


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_outputs(out: Path, sc: Scenario, run: RunOutput) -> None:
    """``metrics.json``, ``timeseries.parquet`` and the resolved ``scenario.json``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out.mkdir(parents=True, exist_ok=True)
    tmp = out / f".timeseries.{os.getpid()}.tmp.parquet"
    table = run.result.to_table()
    for name, values in sorted(run.signals.items()):  # a requirement's signals, by name
        if name not in table.column_names:
            table = table.append_column(name, pa.array(values, type=pa.float64()))
    pq.write_table(table, tmp)
    os.replace(tmp, out / "timeseries.parquet")
    scenario = sc.model_dump(mode="json")
    scenario["map"] = str(sc.map_path().resolve())
    if sc.overrides:  # the --set options it ran with (already in the keys above)
        scenario["overrides"] = list(sc.overrides)
    found = plugins_of(sc)
    if found:  # what ran: the plugin's entry, its distribution's version, its module's hash
        scenario["plugins"] = {role: p.provenance() for role, p in found.items()}
    _atomic_write(out / "scenario.json", json.dumps(scenario, indent=2) + "\n")
    text = json.dumps(strict_json(run.metrics), indent=2, allow_nan=False)
    _atomic_write(out / "metrics.json", text + "\n")


#: the summary table's columns (the route and each curve) and its traffic line
SUMMARY_COLUMNS = select(
    "border_violation_ratio",
    "planned_border_violation_ratio",
    "min_border_distance_m",
    "planned_min_border_distance_m",
    "rms_tracking_error_m",
    "max_lateral_accel_mps2",
    "planned_max_lateral_accel_mps2",
    "max_lateral_jerk_0p5s_mps3",
    "comfort_violation_ratio",
)
TRAFFIC_COLUMNS = select(
    "collisions_sumo",
    "collisions_footprint",
    "min_lateral_gap_oncoming_m",
    "centre_line_crossings_with_oncoming",
)


def findings(metrics: dict[str, Any]) -> list[str]:
    """Lines for what a run's planner could not hold, the lane changes it drove where its
    lane ended, and grip beyond the road's."""
    out = []
    unmet, limited = metrics.get("planner_accel_unmet") or 0, metrics.get("planner_accel_limited")
    if unmet:
        out.append(
            f"planner: max_lateral_accel not met on {unmet} of {limited} limited replans "
            "(even the plan that holds the car's offset asks more at the speed it will have)"
        )
    unkept, kept = metrics.get("planner_margin_unmet") or 0, metrics.get("planner_margin_kept")
    if unkept:
        out.append(
            f"planner: the lane margin not kept on {unkept} of {kept} replans it scaled back "
            "(the lane is narrower than the body and twice the margin, or the car was too "
            "near a border to reach it)"
        )
    unmet_speed = metrics.get("speed_curve_unmet") or 0
    if unmet_speed:
        out.append(
            f"speed: the curve speed limit (speed.curve_lateral_accel) not met on {unmet_speed} "
            "steps: the route left no room to brake for it at speed.max_decel"
        )
    changes = metrics.get("lane_changes") or []
    if changes:
        where = "; ".join(
            f"edge {c['edge']} lane {c['from_lane']} -> {c['to_lane']} at s = "
            f"{c['s_start']:.0f}-{c['s_end']:.0f} m"
            for c in changes[:3]
        )
        more = f" and {len(changes) - 3} more" if len(changes) > 3 else ""
        out.append(f"lanes: {len(changes)} change(s) where the lane ended ({where}{more})")
    short = [c for c in changes if c.get("needed", 0.0) > c["s_end"] - c["s_start"] + 1.0]
    if short:
        c = short[0]
        out.append(
            f"lanes: the change on edge {c['edge']} is {c['s_end'] - c['s_start']:.0f} m of the "
            f"{c['needed']:.0f} m it asks at the lane's speed (its lane ends sooner"
            f"{'; and ' + str(len(short) - 1) + ' more' if len(short) > 1 else ''})"
        )
    beyond = metrics.get("beyond_grip_ratio") or 0.0
    if beyond > 0.0:
        out.append(
            f"grip: {100.0 * beyond:.1f} % of the steps asked more than the road gives "
            f"(at most {metrics['max_friction_use']:.2f} x mu g)"
        )
    return out


def summary_table(metrics: dict[str, Any]) -> str:
    """A plain-text table: the whole route, then each evaluation curve; counters, traffic.

    Border distances are the body's (driven) and the body placed on the planned path
    ("plan"); R79: the share of steps beyond 3 m/s^2 or 5 m/s^3 (0.5 s average).
    """
    head = f"{'':>9} " + " ".join(f"{m.short:>14}" for m in SUMMARY_COLUMNS)
    rows = [head]

    def row(name: str, rec: dict[str, Any]) -> str:
        return f"{name:>9} " + " ".join(f"{m.format(rec.get(m.key)):>14}" for m in SUMMARY_COLUMNS)

    rows.append(row("route", metrics))
    rows += [row(f"curve {c['number']}", c) for c in metrics["curves"]]
    counters: tuple[str, ...] = ("steps", "replans", "planner_fallbacks")
    counters += ("planner_accel_limited", "planner_short_preview", "sensor_short_fits")
    when_any = ("planner_accel_unmet", "planner_margin_kept", "planner_margin_unmet")
    shown = [k for k in counters if metrics.get(k) is not None]
    shown += [k for k in when_any if metrics.get(k)]  # the limits' counters where they acted
    rows.append(", ".join(f"{k} {metrics[k]}" for k in shown))
    rows += findings(metrics)
    for key, why in (metrics.get("unmeasured") or {}).items():  # n/a in the table: why
        rows.append(f"not measured: {key} ({why})")
    traffic = [
        f"{m.heading} {m.format(metrics[m.key])}" for m in TRAFFIC_COLUMNS if m.key in metrics
    ]
    if traffic:
        rows.append("traffic: " + ", ".join(traffic))
    rows += requirement_lines(metrics)
    return "\n".join(rows)


def requirement_lines(metrics: dict[str, Any]) -> list[str]:
    """The requirements' table: name, robustness, held or violated and where first."""
    reqs = metrics.get("requirements") or {}
    if not reqs:
        return []
    width = max(len(n) for n in reqs)
    rows = [f"requirements{'':>{max(width - 12, 0)}}    robustness  verdict"]
    for name, r in reqs.items():
        value = f"{r['robustness']:12.4g}" if "robustness" in r else f"{'vacuous':>12}"
        verdict = "held" if r["satisfied"] else "violated"
        if "first_violation_s" in r:
            verdict += f" first at t = {r['first_violation_s']:.2f} s"
        rows.append(f"{name:<{max(width, 12)}}  {value}  {verdict}")
    return rows

"""The paper's evaluation, end to end, on a population of drivers.

For each driver: calibrate LDM (curve samples only, as the authors, with an intercept that
the LDM then drops, see :func:`planner.calibration.fit_ldm`) and ELDM on the
*backward* drive (training), run the LDM, the ELDM and the mid-lane baseline in closed
loop on the *forward* direction of the map (pure pursuit, kinematic bicycle, a clean
camera), and score them on the ten evaluation curves only against the driver's forward
drive (the reference):

- Table 1 (safety): border violations and minimum border distance, with the body's
  corners (ours) and the authors' lateral-only check on the planned path;
- Table 2 (human-likeness): average and maximum distance planned-to-human and
  driven-to-human (at the same station: the lateral distance between the paths), and
  side correctness (both on the same side of the mid-lane, with a 0.05 m dead zone where
  both inside it also counts as correct).

The paper's own Table 1 and 2, measured on real drivers, are reproduced beside ours.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.calibration import CURVE_THRESHOLD, ELDMFit, LDMFit, fit_eldm, fit_ldm
from planner.clothoid import FitFailure, G1Fitter, sample_chain
from planner.errors import CalibrationError
from planner.geometry import lane_geometry
from planner.params import DEFAULT_NODES
from planner.types import VehicleState, poly_eval
from sim.config import drive_file as drive_io
from sim.config import scenario as scenario_io
from sim.config.errors import RunTimeoutError
from sim.config.scenario import Scenario
from sim.config.world import SensorParams
from sim.run.metrics import corridor, summarize
from sim.run.pool import open_pool
from sim.run.runner import run_scenario, strict_json
from sim.study.calibrate import PlanningSamples, camera_offsets, planning_samples
from sim.study.drivers import read_population
from sim.study.scores import MODEL_ORDER, SUMMARY, TABLES, ModelScore, table
from sim.world.road import Road
from sim.world.sensor import LaneSensor

FloatArray = NDArray[np.float64]
MODELS = MODEL_ORDER
#: the smooth LDM beside the paper's: g2 path, lane-bounded offsets with the body 0.3 m
#: inside the lane on the whole plan (scenarios/m62_ldm_smooth_*)
SMOOTH = {"path": "g2", "offset_bound": "lane", "margin": 0.3}
DEAD_ZONE = 0.05  # [m] side correctness
S_CURVE = (2, 3)


def side_correctness(a: FloatArray, b: FloatArray, dead_zone: float = DEAD_ZONE) -> float:
    """Share of samples where ``a`` and ``b`` are on the same side (dead zone counts as 0)."""
    side_a = np.where(np.abs(a) < dead_zone, 0, np.sign(a))
    side_b = np.where(np.abs(b) < dead_zone, 0, np.sign(b))
    return float(np.mean(side_a == side_b))


def _curve_mask(road: Road, s: FloatArray) -> NDArray[np.bool_]:
    sel = np.zeros(s.size, dtype=bool)
    for c in road.curves:
        sel |= (s >= c.s_start) & (s <= c.s_end)
    return sel


@dataclass(frozen=True)
class PluginPlanner:
    """A planner of one's own beside the paper's models (``evaluate --planner FILE``): the
    ``[planner]`` table of a scenario file that names it, and that file."""

    table: dict[str, Any]
    source: str

    @classmethod
    def read(cls, path: str | Path) -> PluginPlanner:
        """The ``[planner]`` table of ``path``; it must name a plugin."""
        from sim.config.errors import ScenarioError
        from sim.config.tomlio import read_toml

        data = read_toml(path, ScenarioError, "scenario file not found")
        table = data.get("planner")
        if not isinstance(table, dict) or table.get("kind") in ("midlane", "ldm", "eldm"):
            raise ScenarioError(
                f"{path}: --planner needs a [planner] table that names a plugin (kind = "
                "'python' with entry, or a registered name); the built-in ones are run anyway"
            )
        return cls(dict(table), str(path))

    def calibrated(self, samples: Any) -> dict[str, Any]:
        """The table, its options updated by the plugin's ``calibrate(samples)`` hook
        (the drive's planning samples: ``U``, ``D``, ...) where it has one."""
        from sim.config import plugins

        table = dict(self.table)
        where = f"{self.source}: [planner]"
        target = plugins.resolve("planner", table["kind"], table.get("entry"), where).target
        hook = getattr(target, "calibrate", None)
        if callable(hook):
            fitted = hook(samples)
            if not isinstance(fitted, dict):
                raise CalibrationError(
                    f"{self.source}: [planner] {table.get('entry') or table['kind']}."
                    f"calibrate returned {type(fitted).__name__}, not a table of options"
                )
            table["options"] = {**dict(table.get("options") or {}), **fitted}
        return table


def model_scenario(
    net: str,
    model: str,
    ldm: Any,
    eldm: Any,
    curvature_source: str = "cubic",
    route: dict[str, Any] | None = None,
    speed: dict[str, Any] | None = None,
    plugin: tuple[dict[str, Any], str] | None = None,
) -> Scenario:
    """The closed-loop scenario of one model on the forward drive: pure pursuit, kinematic
    bicycle, a clean camera (every other key at the scenario defaults; ``route`` and
    ``speed`` tables replace theirs). ``plugin``: the plugin's ``[planner]`` table and
    its file, for ``model = "plugin"``."""
    if model == "plugin":
        assert plugin is not None
        theirs: dict[str, Any] = {
            "name": "evaluate_plugin",
            "route": {"map": str(Path(net).resolve()), "direction": "forward", **(route or {})},
            "planner": plugin[0],
            "controller": {"kind": "pure_pursuit"},
        }
        if speed is not None:
            theirs["speed"] = speed
        return scenario_io.from_dict(theirs, plugin[1])
    planner: dict[str, Any] = {"kind": "ldm" if model.startswith("ldm") else model}
    if model != "midlane":
        planner["curvature_source"] = curvature_source
    if model.startswith("ldm"):
        planner.update(P=ldm.P.tolist(), curvature_unit="1/m")
        if model == "ldm_smooth":
            planner.update(SMOOTH)
    elif model == "eldm":
        planner.update(
            P_left=eldm.P_left.tolist(),
            P_right=eldm.P_right.tolist(),
            straight=eldm.straight.tolist(),
            curvature_unit="1/m",
        )
    table: dict[str, Any] = {
        "name": f"evaluate_{model}",
        "route": {"map": net, "direction": "forward", **(route or {})},
        "planner": planner,
        "controller": {"kind": "pure_pursuit"},
    }
    if speed is not None:
        table["speed"] = speed
    return scenario_io.from_dict(table)


Progress = Callable[[int, int, str], None]  # (done, total, what was done)


def evaluate_driver(
    net: str,
    folder: str,
    record: dict[str, Any],
    models: tuple[str, ...] = MODELS,
    timeout: float | None = None,
    curvature_source: str = "cubic",
    plugin: PluginPlanner | None = None,
) -> dict[str, Any]:
    """Calibrate, validate and score one driver (module docstring) with ``models``
    (``"plugin"``: ``plugin``'s planner)."""
    roads = {d: Road.from_net(net, d) for d in ("forward", "backward")}
    train = drive_io.load_checked(Path(folder) / record["backward"])
    ref = drive_io.load_checked(Path(folder) / record["forward"])
    held = planning_samples(
        roads["backward"], train, DEFAULT_NODES, curvature_source=curvature_source
    )
    return _score(
        net,
        roads["forward"],
        ref,
        {"driver": record["name"], "family": record.get("family", "optimal_control")},
        models,
        timeout,
        curvature_source,
        held=held,
        plugin=plugin,
    )


#: the models of one recorded drive (no drive the other way for a held-out fit)
DRIVE_MODELS = ("ldm", "ldm_smooth", "eldm", "midlane")
CASE_HALF_WINDOW = 400.0  # [m] the case study of a recorded drive: its sharpest curve ± this
PROFILE_STEP = 10.0  # [m] the human's speed as the models' speed profile, every this


def evaluate_drive(
    drive_path: str | Path,
    net: str | Path | None = None,
    direction: str | None = None,
    models: tuple[str, ...] = DRIVE_MODELS,
    timeout: float | None = None,
    curvature_source: str = "cubic",
    offsets: str = "auto",
    plugin: PluginPlanner | None = None,
) -> dict[str, Any]:
    """The paper's evaluation on one recorded drive: calibrate LDM and ELDM on it (in
    sample, as the paper's Eq. 10), run them and the baselines in closed loop on its road
    (``net``, by default the drive's own, e.g. from ``ldmsim map from-drive``) and score
    them against the human who drove it.

    The human's offset from the mid-lane comes from the drive's lane camera when it has
    one (``offsets``, as :func:`sim.study.calibrate.planning_samples`), else from its x, y.
    A road with evaluation curves is scored on them; one without (a rebuilt road) on its
    curve stations (road curvature beyond the authors' 2.5e-4 1/m).
    """
    from sim.study.placement import place_drive

    ref = drive_io.load_checked(drive_path)
    placed = place_drive(ref, drive_path, net, direction)
    where, way, road, s_drive = placed.net, placed.way, placed.road, placed.s
    meta = {"driver": ref.driver or Path(drive_path).stem, "family": "recorded"}
    start = float(np.clip(s_drive[0], 0.0, road.length))
    # the models drive the road from where the human started, at the human's speed
    grid = np.arange(start, float(s_drive.max()), PROFILE_STEP)
    order = np.argsort(s_drive, kind="stable")
    v = np.interp(grid, s_drive[order], ref.columns["speed"][order])
    profile = [[float(a), float(b)] for a, b in zip(grid, np.clip(v, 1.0, 60.0), strict=True)]
    drive = {"route": {"direction": way, "start": start}, "speed": {"profile": profile}}
    return _score(
        str(where), road, ref, meta, models, timeout, curvature_source, offsets, drive=drive,
        plugin=plugin,
    )  # fmt: skip


def _human_reference(road: Road, ref: Any, source: str) -> tuple[FloatArray, FloatArray]:
    """The human's offset from the mid-lane by station (sorted; lost-lane samples out)."""
    s_h, d_h = road.to_frenet(ref.x, ref.y)
    if source == "camera":
        s_h, d_h, _ = camera_offsets(ref, s_h)
    keep = np.isfinite(d_h)
    s_h, d_h = s_h[keep], d_h[keep]
    order = np.argsort(s_h, kind="stable")
    return s_h[order], d_h[order]


def _runs(sel: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """The contiguous runs ``[start, stop)`` of True in ``sel``."""
    edges = np.diff(np.concatenate(([0], sel.astype(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()
    return list(zip(starts, stops, strict=True))


def _same_sample(
    result: Any, ref: Any, road: Road, sel: NDArray[np.bool_], d_index: FloatArray | None,
    t_ref: Any,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """The authors' alignment, made honest: the planned point against the human's at the
    same sample, the samples counted from the entry of each scored curve (each run of
    ``sel``: the paper evaluates per curve), so that the car's and the human's different
    lines do not make their stations drift apart over the route. Returns the distances
    [m] and the along-road drift [m] that remains inside the curves (the human's station
    at the same sample against the car's). The human's sample at a curve's entry is where
    it passed the car's entry station, interpolated between its samples (else the sample
    spacing, 1.25 m at 25 m/s, would be most of the drift).

    Samples are on the loop's clock for synthetic drives (the human's sample ``i`` at
    ``i dt``), at the same time since the curve entry for a recorded drive (any rate);
    across the lane where the human's offsets come from the camera (GPS is metres off)."""
    s_h = road.to_frenet(ref.x, ref.y)[0]
    if t_ref is None:
        t_h = np.arange(ref.x.size, dtype=float) * result.dt
    else:
        t_h = np.asarray(t_ref, dtype=float) - float(t_ref[0])
    seen = None if d_index is None else np.isfinite(d_index)
    s_order = np.maximum.accumulate(s_h)  # the human drives forward: its station by time
    dist, drift = [], []
    for lo, hi in _runs(sel):
        entry = float(result.s[lo])
        if not s_order[0] <= entry <= s_order[-1]:
            continue
        # when the human passed the entry (between its samples: no sample-spacing offset)
        t_entry = float(np.interp(entry, s_order, t_h))
        t_at = t_entry + (result.t[lo:hi] - result.t[lo])  # the human's same sample
        keep = t_at <= t_h[-1]
        t_at = t_at[keep]
        idx = np.arange(lo, hi)[keep]
        if d_index is None:
            hx, hy = np.interp(t_at, t_h, ref.x), np.interp(t_at, t_h, ref.y)
            dist.append(np.hypot(result.path_x[idx] - hx, result.path_y[idx] - hy))
        else:
            assert seen is not None
            human = np.interp(t_at, t_h[seen], d_index[seen])
            dist.append(np.abs(result.path_d[idx] - human))
        drift.append(np.abs(result.s[idx] - np.interp(t_at, t_h, s_h)))
    if not dist:
        return np.full(1, np.nan), np.full(1, np.nan)
    return np.concatenate(dist), np.concatenate(drift)


def _score_mask(road: Road, s: FloatArray) -> tuple[NDArray[np.bool_], str]:
    """Where the models are scored: the evaluation curves, or the road's curve stations."""
    if road.curves:
        return _curve_mask(road, s), "evaluation curves"
    sel = np.abs(road.curvature_at(s)) > CURVE_THRESHOLD
    if sel.sum() < 20:
        return np.ones(s.size, dtype=bool), "the whole route (it has no curves)"
    return sel, f"curve stations (|road curvature| > {CURVE_THRESHOLD:g} 1/m)"


def _case_window(road: Road, s: FloatArray) -> tuple[float, float]:
    """The stations of the case study: the S-curve (curves 2 and 3) of a map that has
    it, else the sharpest curve ± :data:`CASE_HALF_WINDOW`."""
    numbers = {c.number for c in road.curves}
    if all(n in numbers for n in S_CURVE):
        lo = min(road.curve(n).s_start for n in S_CURVE) - 150.0
        hi = max(road.curve(n).s_end for n in S_CURVE) + 150.0
        return lo, hi
    grid = np.arange(float(s.min()), float(s.max()), 5.0)
    sharpest = float(grid[np.argmax(np.abs(road.curvature_at(grid)))]) if grid.size else 0.0
    return sharpest - CASE_HALF_WINDOW, sharpest + CASE_HALF_WINDOW


def _score(
    net: str,
    road: Road,
    ref: Any,
    meta: dict[str, str],
    models: tuple[str, ...],
    timeout: float | None,
    src: str,
    offsets: str = "auto",
    held: Any = None,
    drive: dict[str, Any] | None = None,
    plugin: PluginPlanner | None = None,
) -> dict[str, Any]:
    """Calibrate on ``ref`` (and ``held``, the other way), run ``models`` on ``road`` and
    score them against ``ref`` (``"plugin"``: ``plugin``'s planner, calibrated on the
    same samples by its ``calibrate`` hook where it has one).

    ``drive`` (a recorded drive: its ``route`` and ``speed`` tables for the models): the
    human's offsets as calibration took them (the camera's when it has one), and the
    authors' same-sample comparison made at the same time since the start, whatever the
    drive's rate. Without it (synthetic drives, exact x, y, the loop's own clock): x, y.
    """
    recorded = drive is not None
    samples, fits, eldm = _calibrate(road, ref, src, offsets, held)
    human = _human(road, ref, samples, recorded)
    out = _driver_record(meta, src, samples, road, fits, held)
    for model in models:
        if model == "eldm" and eldm is None:
            continue
        own = None
        if model == "plugin":
            if plugin is None:
                continue
            own = (plugin.calibrated(samples), plugin.source)
        sc = model_scenario(net, model, fits.get(model), eldm, src, **(drive or {}), plugin=own)
        try:
            run = run_scenario(sc, metrics=False, road=road, timeout=timeout)
        except RunTimeoutError as exc:  # say whose run, on which drive
            raise RunTimeoutError(f"{ref.source}: model {model}: {exc}") from None
        result = run.result
        cor = corridor(result, road)
        d_ref = np.interp(result.s, human.s, human.d)
        sel, out["scored_on"] = _score_mask(road, result.s)
        score = _model_score(result, run.planner, ref, road, cor, sel, d_ref, human)
        out["cases"][model] = _case_series(result, road, d_ref, human)
        out["models"][model] = score
    return out


@dataclass(frozen=True)
class _Human:
    """The human's drive as the models are scored against it."""

    s: FloatArray  # the stations of the offsets ``d`` (sorted; lost-lane samples out)
    d: FloatArray
    d_index: FloatArray | None  # the offset per sample, where positions cannot align by index
    t: Any  # the drive's clock (a recorded drive), else None
    kappa: FloatArray  # the curvature it drove (yaw rate / speed) per sample
    s_kappa: FloatArray  # the samples' stations
    kappa_order: NDArray[np.int64]  # the samples by station


def _calibrate(
    road: Road, ref: Any, src: str, offsets: str, held: Any
) -> tuple[PlanningSamples, dict[str, LDMFit], ELDMFit | None]:
    """The planning samples of ``ref``, the LDM fits by model and the ELDM (None: no fit)."""
    samples = planning_samples(road, ref, DEFAULT_NODES, curvature_source=src, offsets=offsets)
    # the paper's fit (Eq. 10): no intercept, curve samples, on the drive it is scored on
    try:
        ldm = fit_ldm(samples.U, samples.D, curves_only=True)
    except CalibrationError as exc:  # say which drive
        raise CalibrationError(f"{ref.source}: {exc}") from None
    fits = {"ldm": ldm, "ldm_smooth": ldm}
    if held is not None:
        fits["ldm_heldout"] = fit_ldm(held.U, held.D, curves_only=True)  # the way back
    try:
        eldm = fit_eldm(samples.U, samples.D)
    except CalibrationError:
        eldm = None
    from sim.study.calibrate import check_gains

    check_gains(fits, eldm, ref, samples.offsets)
    return samples, fits, eldm


def _human(road: Road, ref: Any, samples: PlanningSamples, recorded: bool) -> _Human:
    """The human's offsets, clock and curvature on ``road``, as the scores compare them."""
    s_h, d_h = _human_reference(road, ref, samples.offsets if recorded else "position")
    d_index = None  # the human's offset per sample, where positions cannot align by index
    if recorded and samples.offsets == "camera":
        _, d_index, _ = camera_offsets(ref, road.to_frenet(ref.x, ref.y)[0])
    t_ref = ref.columns.get("t") if recorded else None
    k_h = ref.columns["yaw_rate"] / np.maximum(ref.columns["speed"], 0.1)
    s_k, _ = road.to_frenet(ref.x, ref.y)
    k_order = np.argsort(s_k, kind="stable")
    return _Human(s_h, d_h, d_index, t_ref, k_h, s_k, k_order)


def _driver_record(
    meta: dict[str, str], src: str, samples: PlanningSamples, road: Road,
    fits: dict[str, LDMFit], held: Any,
) -> dict[str, Any]:  # fmt: skip
    """The driver's result before its models run: who, the fitted P and its quality."""
    ldm = fits["ldm"]
    return {
        **meta,
        "curvature_source": src,
        "offsets": samples.offsets,
        "lane_width_m": road.lane_width,
        "P": ldm.P.tolist(),
        "P_std_error": ldm.quality.std_error.tolist(),
        "P_heldout": fits["ldm_heldout"].P.tolist() if held is not None else None,
        "r2": np.nan_to_num(ldm.quality.r2).tolist(),
        "condition": ldm.quality.condition,
        "fig10": {"kappa_on": samples.U[0].tolist(), "delta_near": samples.D[0].tolist()},
        "models": {},  # model -> ModelScore
        "cases": {},  # model -> the case study's series (Figs. 8, 9)
    }


def _model_score(
    result: Any, planner: Any, ref: Any, road: Road, cor: Any, sel: NDArray[np.bool_],
    d_ref: FloatArray, human: _Human,
) -> ModelScore:  # fmt: skip
    """One model's run scored against the human on the scored stations ``sel``."""
    planned = np.abs(result.path_d - d_ref)[sel]
    # the authors' alignment: the planned point and the human's at the same sample,
    # counted from each curve's entry
    by_index, drift = _same_sample(result, ref, road, sel, human.d_index, human.t)
    driven = np.abs(result.d - d_ref)[sel]
    m = summarize(result, cor, sel)  # safety and comfort: the run metrics' definitions
    return ModelScore(
        avg_distance_m=float(planned.mean()),
        avg_distance_index_m=float(by_index.mean()),
        avg_drift_m=float(drift.mean()),
        max_distance_m=float(planned.max()),
        avg_driven_distance_m=float(driven.mean()),
        max_driven_distance_m=float(driven.max()),
        side_correctness=side_correctness(result.path_d[sel], d_ref[sel]),
        border_violation_ratio=m["border_violation_ratio"],
        min_border_distance_m=m["min_border_distance_m"],
        lateral_only_violation_ratio=m["lateral_only_violation_ratio"],
        lateral_only_min_border_distance_m=m["lateral_only_min_border_distance_m"],
        planned_border_violation_ratio=m["planned_border_violation_ratio"],
        planned_min_border_distance_m=m["planned_min_border_distance_m"],
        max_lateral_accel_mps2=m["max_lateral_accel_mps2"],
        max_lateral_jerk_0p5s_mps3=m["max_lateral_jerk_0p5s_mps3"],
        comfort_violation_ratio=m["comfort_violation_ratio"],
        replans=int(getattr(planner, "replans", 0)),
        planner_fallbacks=int(getattr(planner, "fallbacks", 0)),
    )


def _case_series(result: Any, road: Road, d_ref: FloatArray, human: _Human) -> dict[str, Any]:
    """The case study's series of one model's run (Figs. 8, 9): offsets and curvatures."""
    c_lo, c_hi = _case_window(road, result.s)
    win = (result.s >= c_lo) & (result.s <= c_hi)
    s_k, k_order = human.s_kappa, human.kappa_order
    return {
        "s": result.s[win].tolist(),
        "planned": result.path_d[win].tolist(),
        "driven": result.d[win].tolist(),
        "reference": d_ref[win].tolist(),
        "kappa_driven": (result.yaw_rate / np.maximum(result.v, 0.1))[win].tolist(),
        "kappa_reference": np.interp(result.s[win], s_k[k_order], human.kappa[k_order]).tolist(),
        "kappa_road": road.curvature_at(result.s[win]).tolist(),
    }


REPEATS = 5  # timings of each planning step in Fig. 5


def node_tradeoff(net: str, max_nodes: int = 10, stations: int = 120) -> dict[str, list[float]]:
    """The paper's Fig. 5: mid-lane fit error and planning time for 1..10 node points.

    Nodes equidistant within the 150 m preview take zero offset (on the mid-lane); the
    error is the mean distance between the fitted clothoid chain and the mid-lane
    polynomial, the time one planning step (geometry, fits, sampling), both averaged over
    ``stations`` positions along the first half of the route.
    """
    road = Road.from_net(net)
    cam = LaneSensor(road, SensorParams(), np.random.default_rng(0))
    fitter = G1Fitter()
    positions = np.linspace(100.0, road.length / 2, stations)
    lanes = []
    for s0 in positions:
        x, y = road.to_xy(s0, 0.0)
        st = VehicleState(float(x), float(y), float(road.heading_at(s0)), 25.0, 0.0)
        cam.reset(float(s0))
        lanes.append(cam.fit(st, 0))
    err, tim = [], []
    for n in range(1, max_nodes + 1):
        dist = np.linspace(150.0 / n, 150.0, n) - 1e-6
        e, t_all = [], []
        for lane in lanes:
            best = math.inf
            for _ in range(REPEATS):  # the least of a few repeats: the machine's noise out
                t0 = time.perf_counter()
                geo = lane_geometry(lane, 0.0, 0.0, dist)
                x0, y0, th0 = 0.0, float(lane.mid[0]), math.atan(float(lane.mid[1]))
                segs = fitter.fit_chain(
                    x0, y0, th0, geo.x.tolist(), geo.y.tolist(), geo.heading.tolist()
                )
                if isinstance(segs, FitFailure):
                    raise RuntimeError(f"Fig. 5: {n} nodes on the mid-lane: {segs.reason}")
                smp = sample_chain(segs, 1.0)
                best = min(best, time.perf_counter() - t0)
            t_all.append(best)
            e.append(float(np.mean(np.abs(smp.y - poly_eval(lane.mid, smp.x)))))
        err.append(float(np.mean(e)))
        tim.append(float(np.median(t_all)))
    return {"nodes": list(range(1, max_nodes + 1)), "error_m": err, "time_s": tim}


# -- outputs ----------------------------------------------------------------------------


def _write_csv(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def _tables(results: list[dict[str, Any]], out: Path, paper: bool = True) -> dict[str, Any]:
    """Tables 1-3 as CSV (a row per driver and their mean, :func:`sim.study.scores.table`);
    ``paper``: beside the paper's own Table 1 and 2 (its driver of the same number)."""
    tables = {name: table(results, name, paper) for name in TABLES}
    for name, (header, rows) in tables.items():
        _write_csv(out / f"{name}.csv", header, rows)
    return tables


def _json(value: Any) -> str:
    """Strict JSON (a non-finite number is ``null``: not measured)."""
    return json.dumps(strict_json(value), indent=2, allow_nan=False) + "\n"


def write_tables(results: list[dict[str, Any]], out: Path, paper: bool = True) -> dict[str, Any]:
    """Tables 1-3 (CSV), ``summary.json`` and ``calibration.json`` of ``results``."""
    tables = _tables(results, out, paper)
    summary = {
        r["driver"]: {m: {k: getattr(x, k) for k in SUMMARY} for m, x in r["models"].items()}
        for r in results
    }
    (out / "summary.json").write_text(_json(summary))
    (out / "calibration.json").write_text(
        _json(
            [
                {
                    "driver": r["driver"],
                    "family": r["family"],
                    "curvature_source": r["curvature_source"],
                    "offsets": r["offsets"],
                    "scored_on": r.get("scored_on"),
                    "P_m_per_inv_m": r["P"],
                    "P_std_error": r["P_std_error"],
                    "P_heldout_m_per_inv_m": r["P_heldout"],
                    "r2": r["r2"],
                    "input_condition": r["condition"],
                }
                for r in results
            ]
        )
    )
    return tables


@dataclass(frozen=True)
class Evaluation:
    """The study's results: per driver, the Fig. 5 trade-off, the tables, the run time."""

    results: list[dict[str, Any]]
    tradeoff: dict[str, list[float]]
    tables: dict[str, Any]
    elapsed_s: float
    case: int  # the driver of the case study (median LDM average distance)
    recorded: bool = False  # one recorded drive on its road (evaluate_recorded)


def evaluate_population(
    drivers_dir: str | Path,
    out_dir: str | Path,
    workers: int | None = None,
    progress: Progress | None = None,
    timeout: float | None = None,
    curvature_source: str = "cubic",
    plugin: PluginPlanner | None = None,
) -> Evaluation:
    """Run the whole evaluation; writes the tables and JSON files, returns the results
    (``plugin``: a planner of one's own scored beside the paper's models).

    The figures and ``report.html`` are drawn from the result by
    :func:`sim.report.study.write_report`.
    """
    net, records = read_population(drivers_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    folder = str(Path(drivers_dir).resolve())
    t0 = time.perf_counter()
    n_workers = workers or min(len(records), os.cpu_count() or 1)
    paper = tuple(m for m in MODELS if m != "plugin")  # the plugin's only where one is given
    models = (*paper, "plugin") if plugin is not None else paper
    tasks = [(i, m) for i in range(len(records)) for m in models]  # a driver and a model
    parts: dict[tuple[int, str], dict[str, Any]] = {}

    def done(task: tuple[int, str], part: dict[str, Any]) -> None:
        parts[task] = part
        if progress is not None:
            progress(len(parts), len(tasks), f"{records[task[0]]['name']} {task[1]}")

    with open_pool(n_workers) as pool:  # this process for one worker, else local processes
        for i, m in tasks:
            args = (str(net), folder, records[i], (m,), timeout, curvature_source, plugin)
            pool.submit((i, m), evaluate_driver, *args)
        while pool.in_flight:
            for task, part in pool.done():
                done(task, part)
    results = []
    for i in range(len(records)):
        merged = dict(parts[(i, MODELS[0])])
        merged["models"] = {
            m: parts[(i, m)]["models"][m] for m in models if m in parts[(i, m)]["models"]
        }
        merged["cases"] = {
            m: parts[(i, m)]["cases"][m] for m in models if m in parts[(i, m)]["cases"]
        }
        results.append(merged)
    tradeoff = node_tradeoff(str(net))
    tables = write_tables(results, out)
    (out / "fig5_nodes_tradeoff.json").write_text(_json(tradeoff))
    cut_rank = np.argsort([r["models"]["ldm"].avg_distance_m for r in results])
    case = int(cut_rank[len(cut_rank) // 2])
    return Evaluation(results, tradeoff, tables, time.perf_counter() - t0, case)


def evaluate_recorded(
    drive_path: str | Path,
    out_dir: str | Path,
    net: str | Path | None = None,
    direction: str | None = None,
    timeout: float | None = None,
    curvature_source: str = "cubic",
    offsets: str = "auto",
    plugin: PluginPlanner | None = None,
) -> Evaluation:
    """:func:`evaluate_drive` with its tables and JSON files written into ``out_dir``."""
    out = Path(out_dir)
    t0 = time.perf_counter()
    result = evaluate_drive(
        drive_path,
        net,
        direction,
        timeout=timeout,
        models=(*DRIVE_MODELS, "plugin") if plugin is not None else DRIVE_MODELS,
        curvature_source=curvature_source,
        offsets=offsets,
        plugin=plugin,
    )
    out.mkdir(parents=True, exist_ok=True)
    tables = write_tables([result], out, paper=False)
    empty: dict[str, list[float]] = {"nodes": [], "error_m": [], "time_s": []}
    return Evaluation([result], empty, tables, time.perf_counter() - t0, 0, recorded=True)

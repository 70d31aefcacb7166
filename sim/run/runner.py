"""Scenario -> components -> closed-loop run -> metrics and files."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import Controller
from controllers.lqr import LQR, LQRParams
from controllers.pure_pursuit import PurePursuit, PurePursuitParams
from controllers.stanley import Stanley, StanleyParams
from planner.ldm import (
    ExtendedOffsets,
    LDMParams,
    LDMPlanner,
    LinearOffsets,
    OffsetModel,
    ReferenceOffsets,
    RetriggerParams,
    to_internal,
)
from planner.midlane import MidlaneParams, MidlanePlanner
from planner.types import Planner
from sim.config import drive_file as drive_io
from sim.config import params_file as params_io
from sim.config.drive_file import offset_lookup
from sim.config.scenario import Scenario
from sim.run.loop import LoopConfig, SimResult, run
from sim.run.metrics import evaluate
from sim.world.road import Road
from sim.world.sensor import LaneSensor, SensorParams
from sim.world.vehicle import MODELS, VehicleModel, VehicleParams


@dataclass(frozen=True)
class Setup:
    """Everything a run needs, built from a scenario."""

    road: Road
    planner: Planner
    controller: Controller
    model: VehicleModel
    vehicle: VehicleParams
    sensor: LaneSensor
    loop: LoopConfig


def vehicle_params(sc: Scenario) -> VehicleParams:
    """The scenario's vehicle parameters."""
    fields = sc.vehicle.model_dump(exclude={"model"})
    return VehicleParams(**fields)


def make_controller(sc: Scenario, vehicle: VehicleParams, model: VehicleModel) -> Controller:
    """The scenario's controller, tuned to its car."""
    c = sc.controller
    if c.kind == "pure_pursuit":
        return PurePursuit(PurePursuitParams(c.lookahead_gain, c.min_lookahead, vehicle.wheelbase))
    if c.kind == "stanley":
        return Stanley(StanleyParams(c.gain, c.softening, vehicle.wheelbase))
    params = LQRParams(
        max_lateral_error=c.max_lateral_error,
        max_heading_error=c.max_heading_error,
        max_steer=c.max_steer,
        model="dynamic" if model.name == "dynamic" else "kinematic",
        wheelbase=vehicle.wheelbase,
        lf=vehicle.lf,
        mass=vehicle.mass,
        yaw_inertia=vehicle.yaw_inertia,
        cornering_stiffness_front=vehicle.cornering_stiffness_front,
        cornering_stiffness_rear=vehicle.cornering_stiffness_rear,
        steer_time_constant=vehicle.steer_time_constant,
    )
    return LQR(params, sc.speed.value, sc.dt)


def make_planner(sc: Scenario, road: Road) -> Planner:
    """The scenario's planner."""
    p = sc.planner
    if p.kind == "midlane":
        return MidlanePlanner(MidlaneParams(period=p.period, spacing=p.spacing))
    nodes: list[float] = list(p.node_distances)
    unit: str = p.curvature_unit
    values: dict[str, Any] = p.model_dump()
    if p.params is not None:
        table = params_io.load(sc.resolve(p.params), p.kind)
        nodes = [float(v) for v in table["node_distances"]]
        unit = str(table.get("curvature_unit", "1/m"))
        values.update(table)
    retrigger = RetriggerParams(
        period=p.period,
        max_deviation=p.max_deviation,
        curvature_change=p.curvature_change,
        curvature_check_period=p.curvature_check_period,
        min_remaining=p.min_remaining,
    )
    params = LDMParams(tuple(nodes), p.offset_limit, p.oncoming_factor, p.spacing, retrigger)
    offsets: OffsetModel
    if p.zero_offsets:
        offsets = LinearOffsets(np.zeros((len(nodes), len(nodes))))
    elif p.mode == "estimation":
        assert p.reference is not None
        offsets = ReferenceOffsets(offset_lookup(road, drive_io.load(sc.resolve(p.reference))))
    elif p.kind == "ldm":
        offsets = LinearOffsets(to_internal(values["P"], unit))
    else:
        n = len(nodes)
        straight = values.get("straight") or [0.0] * n
        offsets = ExtendedOffsets(
            to_internal(values["P_left"], unit),
            to_internal(values["P_right"], unit),
            np.asarray(straight, dtype=float),
        )
    return LDMPlanner(params, offsets, sc.sensor.view_range)


def setup(sc: Scenario) -> Setup:
    """Build the road, sensor, planner, controller and vehicle of a scenario."""
    road = Road.from_net(sc.map_path(), sc.route.direction)
    model = MODELS[sc.vehicle.model]
    vehicle = vehicle_params(sc)
    rng = np.random.default_rng(sc.seed)
    sensor = LaneSensor(road, SensorParams(**sc.sensor.model_dump()), rng)
    loop = LoopConfig(
        dt=sc.dt,
        start=sc.route.start,
        stop=sc.route.stop,
        duration=sc.route.duration,
        speed=sc.speed.value,
        speed_profile=tuple((float(a), float(b)) for a, b in sc.speed.profile),
        speed_gain=sc.speed.gain,
        max_accel=sc.speed.max_accel,
    )
    return Setup(
        road,
        make_planner(sc, road),
        make_controller(sc, vehicle, model),
        model,
        vehicle,
        sensor,
        loop,
    )


def run_scenario(sc: Scenario) -> tuple[SimResult, dict[str, Any], Road]:
    """Run a scenario; returns its time series, its metrics and its road."""
    s = setup(sc)
    if not sc.traffic.enabled:
        result = run(s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor, s.loop)
        metrics = evaluate(result, s.road)
    else:
        from sim.world.traffic import SumoTraffic, TrafficParams, traffic_metrics

        meta = json.loads(
            sc.map_path().with_name(sc.map_path().name.replace(".net.xml", ".map.json")).read_text()
        )
        routes = meta["routes"]
        if sc.route.direction == "backward":
            routes = {"forward": routes["backward"], "backward": routes["forward"]}
        t = sc.traffic
        params = TrafficParams(
            t.vehicles_per_hour,
            t.initial_spacing,
            t.speed,
            t.sensing_range,
            t.oncoming_time_gap,
            t.seed,
        )
        duration = sc.route.duration or 2.0 * s.road.length / max(sc.speed.value, 1.0)
        with SumoTraffic(
            sc.map_path(),
            routes,
            {"forward": s.road.length, "backward": s.road.length},
            params,
            sc.dt,
            duration,
            sc.route.start,
            s.vehicle.length,
            s.vehicle.width,
        ) as tr:
            s.sensor.oncoming = lambda: tr.oncoming_near
            result = run(
                s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor, s.loop, traffic=tr
            )
            log = tr.log
        metrics = evaluate(result, s.road)
        metrics.update(
            traffic_metrics(
                log,
                result,
                s.road,
                s.vehicle,
                time_gap=t.oncoming_time_gap,
                every=params.step_every,
            )
        )
    metrics = {"scenario": sc.name, "seed": sc.seed, **metrics}
    return result, metrics, s.road


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_outputs(out: Path, sc: Scenario, result: SimResult, metrics: dict[str, Any]) -> None:
    """``metrics.json``, ``timeseries.parquet`` and the resolved ``scenario.json``."""
    out.mkdir(parents=True, exist_ok=True)
    frame = result.to_frame()
    tmp = out / f".timeseries.{os.getpid()}.tmp.parquet"
    frame.to_parquet(tmp, index=False)
    os.replace(tmp, out / "timeseries.parquet")
    scenario = sc.model_dump(mode="json")
    scenario["map"] = str(sc.map_path())
    _atomic_write(out / "scenario.json", json.dumps(scenario, indent=2) + "\n")
    _atomic_write(out / "metrics.json", json.dumps(metrics, indent=2) + "\n")


SUMMARY_KEYS = (
    ("border_violation_ratio", "border viol.", "{:.2%}"),
    ("centre_line_violation_ratio", "centre line", "{:.2%}"),
    ("road_edge_violation_ratio", "road edge", "{:.2%}"),
    ("lateral_only_violation_ratio", "lat. only", "{:.2%}"),
    ("min_border_distance_m", "min border [m]", "{:.3f}"),
    ("rms_tracking_error_m", "rms track [m]", "{:.4f}"),
    ("max_tracking_error_m", "max track [m]", "{:.4f}"),
    ("max_lateral_accel_mps2", "max a_y", "{:.2f}"),
)


def summary_table(metrics: dict[str, Any]) -> str:
    """A plain-text table: the whole route, then each evaluation curve."""
    head = f"{'':>10} " + " ".join(f"{label:>14}" for _, label, _ in SUMMARY_KEYS)
    rows = [head]

    def row(name: str, rec: dict[str, Any]) -> str:
        return f"{name:>10} " + " ".join(f"{fmt.format(rec[k]):>14}" for k, _, fmt in SUMMARY_KEYS)

    rows.append(row("route", metrics))
    rows += [row(f"curve {c['number']}", c) for c in metrics["curves"]]
    extra = ", ".join(
        f"{k} {metrics[k]}" for k in ("steps", "replans", "planner_fallbacks") if k in metrics
    )
    return "\n".join(rows) + f"\n{extra}"

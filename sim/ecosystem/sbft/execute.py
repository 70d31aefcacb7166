"""One competition test driven by ldmsim: the road from its points, the system under test
from a scenario, the competition's oracle and records beside ldmsim's own verdict.

**The system under test** is a scenario's planner, controller, vehicle, sensor, speed
and seed (plugins and FMUs included); its route is replaced by the test's road. Without
one it is :data:`DEFAULT_SUT`: the mid-lane baseline, pure pursuit, the dynamic bicycle
with Fiala tyres, the speed limit as the set-point and a curve speed of
``CURVE_LATERAL_ACCEL`` (BeamNG's AI driver slows for curves). ``--speed-limit`` sets
the set-point (``speed.value``) of either.

**The oracle** (the competition's): a test FAILs when the share of the car's bounding
box outside the right lane exceeds the OOB tolerance (the car drove out of its lane), or
when the car does not reach the road's end: ldmsim's run ended before it (the ending
says why: ``beyond_grip``, ``wrong_way``...) or its time ran out (``DURATION_FACTOR``
times the time the road takes at the set-point, plus ``DURATION_SLACK``). It is an ERROR
only where ldmsim could not run a valid test (a plugin's error, a timeout), and the
description says why.

**The records** are the competition's, one per 0.1 s (every ``RECORD_EVERY``-th loop
step at 20 Hz), in its field order (:data:`FIELDS`). Units and meanings here:
``timer`` [s]; ``pos`` the body's centre ``[x, y, 0]`` [m]; ``dir`` its unit heading
``[cos, sin, 0]``; ``vel`` ``[vx, vy, 0]`` [m/s]; ``steering`` the road-wheel angle
[deg] and ``steering_input`` it over the car's largest (-1..1); ``throttle`` /
``brake`` (and their ``_input``) the longitudinal acceleration over ``max_accel`` /
``max_decel`` (0..1); ``wheelspeed`` [m/s]; ``vel_kmh``; ``oob_percentage`` the share
of the body's box outside the right lane (0..1), ``max_oob_percentage`` its running
maximum, ``is_oob`` whether it exceeds the tolerance, ``oob_counter`` how many times
it began to; ``oob_distance`` [m] a quarter of the road's width minus the body centre's
distance from the right lane's centre line.

Where BeamNG differs (README): its physics are a soft-body car, its driver BeamNG's AI,
its car starts from rest; ldmsim's car starts at the set-point with its rear bumper at
the road's first point.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.ecosystem.sbft import road as sbft_road

FloatArray = NDArray[np.float64]

PASS, FAIL, ERROR, INVALID = "PASS", "FAIL", "ERROR", "INVALID"
FIELDS = (
    "timer", "pos", "dir", "vel", "steering", "steering_input", "brake", "brake_input",
    "throttle", "throttle_input", "wheelspeed", "vel_kmh", "is_oob", "oob_counter",
    "max_oob_percentage", "oob_distance", "oob_percentage",
)  # fmt: skip
RECORD_EVERY = 2  # loop steps (20 Hz) per record: 10 records/s
CURVE_LATERAL_ACCEL = 2.5  # [m/s^2] the default driver's curve speed
DURATION_FACTOR = 3.0
DURATION_SLACK = 20.0  # [s]
DEFAULT_SUT: dict[str, Any] = {
    "name": "sbft",
    "planner": {"kind": "midlane"},
    "controller": {"kind": "pure_pursuit"},
    "vehicle": {"model": "dynamic", "tyre": "fiala"},
    "speed": {"curve_lateral_accel": CURVE_LATERAL_ACCEL},
}


@dataclass
class Executed:
    """A test's outcome, its description, its records and ldmsim's own metrics."""

    outcome: str
    description: str
    records: list[list[Any]] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    simulated_s: float = 0.0
    real_s: float = 0.0


def sut_table(scenario: str | Path | None, speed_limit_kmh: float) -> tuple[dict[str, Any], str]:
    """The system under test as a scenario table (its route left out) and its source."""
    from sim.config import scenario as scenario_io
    from sim.config.tomlio import without_none

    if scenario is None:
        table = {k: (dict(v) if isinstance(v, dict) else v) for k, v in DEFAULT_SUT.items()}
        source = "<sbft default>"
    else:
        sc = scenario_io.load(scenario)
        table = without_none(
            sc.model_dump(mode="json", exclude={"route", "source", "expect", "traffic"})
        )
        source = str(Path(scenario).resolve())
        for part, key in (("planner", "params"), ("planner", "reference"), ("controller", "fmu")):
            value = table.get(part, {}).get(key)
            if isinstance(value, str):  # the files it names, wherever the test is written
                table[part][key] = str(sc.resolve(value).resolve())
    table.setdefault("speed", {})["value"] = speed_limit_kmh / 3.6
    return table, source


def execute(
    nodes: FloatArray, sut: dict[str, Any], source: str, oob_tolerance: float,
    timeout: float | None = None,
) -> Executed:  # fmt: skip
    """Drive a valid test's road (its interpolated ``nodes``) with the system under test."""
    from sim.config import scenario as scenario_io
    from sim.config.errors import PluginRunError, RunTimeoutError, UserError
    from sim.run.runner import run_scenario
    from sim.world.road import Road

    t0 = time.perf_counter()
    ego, other = sbft_road.lanes(nodes)
    road = Road.from_centre(ego[:, 0], ego[:, 1], sbft_road.LANE_WIDTH, (other[:, 0], other[:, 1]),
                            "<sbft test>")  # fmt: skip
    end = float(np.sum(np.hypot(*np.diff(ego[: len(nodes)], axis=0).T)))
    table = {**sut}
    vehicle = scenario_io.from_dict({**table, "route": {"map": "<sbft test>"}}, source).vehicle
    start = vehicle.rear_overhang
    speed = float(table["speed"]["value"])
    duration = DURATION_FACTOR * end / speed + DURATION_SLACK
    table["route"] = {"map": "<sbft test>", "start": start, "stop": end, "duration": duration}
    try:
        sc = scenario_io.from_dict(table, source)
        limits = (sc.speed.max_accel, sc.speed.max_decel)

        def then(run: Any) -> tuple[list[list[Any]], float, float]:
            records, worst = _records(run.result, nodes, road, oob_tolerance, limits)
            return records, worst, float(run.result.t[-1])

        if scenario_io.plugins_of(sc):  # someone else's code: in a process of its own
            from sim.run.isolate import run_isolated

            done = run_isolated(sc, road=road, timeout=timeout, then=then)
            metrics, (records, worst, seconds) = dict(done.metrics), done.extra
        else:
            run = run_scenario(sc, road=road, timeout=timeout)
            metrics, (records, worst, seconds) = dict(run.metrics), then(run)
    except (PluginRunError, RunTimeoutError, UserError) as exc:
        return Executed(ERROR, f"ldmsim could not run the test: {exc}",
                        real_s=time.perf_counter() - t0)  # fmt: skip
    ending = str(metrics.get("end_reason", ""))
    outcome, description = PASS, "Successful test"
    if worst > oob_tolerance:
        outcome = FAIL
        description = (
            f"Car drove out of the lane: {100 * worst:.1f} % of its box outside the lane "
            f"(tolerance {100 * oob_tolerance:g} %)"
        )
    elif ending == "duration":
        outcome, description = FAIL, "Car did not reach the end of the road in time"
    elif ending != "completed":
        from sim.run.metrics import end_line

        outcome, description = FAIL, f"Car did not reach the end of the road: {end_line(metrics)}"
    return Executed(outcome, description, records, metrics, seconds, time.perf_counter() - t0)


def _records(
    result: Any, nodes: FloatArray, road: Any, tolerance: float, limits: tuple[float, float]
) -> tuple[list[list[Any]], float]:
    """The competition's records of a run (module docstring) and its worst OOB share."""
    import shapely

    veh = result.vehicle
    k = np.arange(0, result.t.size, RECORD_EVERY)
    c, s = np.cos(result.yaw[k]), np.sin(result.yaw[k])
    ahead = 0.5 * veh.length - veh.rear_overhang  # rear axle -> the box's centre
    cx, cy = result.x[k] + ahead * c, result.y[k] + ahead * s
    hl, hw = 0.5 * veh.length, 0.5 * veh.width
    corners = np.stack(
        [np.stack([cx + a * hl * c - b * hw * s, cy + a * hl * s + b * hw * c], -1)
         for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))], 1,
    )  # fmt: skip
    boxes = shapely.polygons(corners)
    lane = sbft_road.right_lane(nodes)
    shapely.prepare(lane)
    # a box wholly inside the lane has none of its area outside: the difference (with
    # the whole lane's polygon, the test's cost) only for the others, the same numbers
    inside = shapely.contains_properly(lane, boxes)
    area = np.zeros(boxes.size)
    area[~inside] = shapely.area(shapely.difference(boxes[~inside], lane))
    outside = area / (veh.length * veh.width)
    outside = np.clip(np.where(np.isfinite(outside), outside, 1.0), 0.0, 1.0)
    _, d = road.to_frenet(cx, cy)
    oob_distance = 0.25 * sbft_road.ROAD_WIDTH - np.abs(d)
    v = result.v[k]
    a = np.gradient(result.v, result.dt)[k] if result.v.size > 1 else np.zeros(k.size)
    steer = result.steer[k]
    is_oob = outside > tolerance
    began = np.concatenate(([is_oob[0]], is_oob[1:] & ~is_oob[:-1])) if k.size else is_oob
    counter = np.cumsum(began)
    running = np.maximum.accumulate(outside) if k.size else outside
    throttle = np.clip(a / limits[0], 0.0, 1.0)
    brake = np.clip(-a / limits[1], 0.0, 1.0)
    records = [
        [
            round(float(result.t[j]), 3), [float(cx[i]), float(cy[i]), 0.0],
            [float(c[i]), float(s[i]), 0.0], [float(v[i] * c[i]), float(v[i] * s[i]), 0.0],
            math.degrees(float(steer[i])), float(steer[i]) / veh.max_steer,
            float(brake[i]), float(brake[i]), float(throttle[i]), float(throttle[i]),
            float(v[i]), float(v[i] * 3.6), bool(is_oob[i]), int(counter[i]),
            float(running[i]), float(oob_distance[i]), float(outside[i]),
        ]
        for i, j in enumerate(k)
    ]  # fmt: skip
    return records, float(running[-1]) if k.size else 0.0

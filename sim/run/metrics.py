"""Safety and quality metrics of a run: pure functions of a ``SimResult`` and the ``Road``.

Corridor (body). The car's footprint (length x width, rear overhang behind the rear
axle) is placed at every step; its four corners are taken into the road's Frenet frame.
A step violates the corridor when a corner is beyond the left border (the centre line,
into the oncoming lane) or beyond the right border (the road edge). The border
distance of a step is the smallest distance of a corner inside the lane (negative when
outside); ``min_border_distance_m`` is the smallest over the steps.

Corridor (lateral only, the authors' variant for the paper's Table 1). The *planned
path's* offset from the lane centre against ``lane_width / 2 - half_width`` with the
authors' half-width of 0.85 m: no body, no heading.

Corridor (planned, the paper's definition). The same body placed on the *planned* path
abreast the car (at the path point nearest the rear axle, with the path's heading):
``planned_border_violation_ratio``, ``planned_min_border_distance_m``. It says whether the
plan is safe, apart from how well it is tracked.

Quality. Tracking error is the car's (rear-axle) lateral offset from the planned path;
lateral acceleration is the body's, normal to its velocity (``v * yaw_rate`` for the
kinematic bicycle, where it is exact; ``V (beta' + r)`` at the dynamic model's centre of
gravity: :meth:`sim.run.result.SimResult.a_lat`), its jerk and the steering rate are
finite differences over the step.

Comfort. ``max_lateral_jerk_0p5s_mps3`` is the largest 0.5 s moving average of the lateral
jerk, ``(a_y(t) - a_y(t - 0.5 s)) / 0.5 s`` (the moving average of the step differences);
``comfort_violation_ratio`` the share of steps with ``|a_y| > 3 m/s^2`` or that averaged
jerk beyond 5 m/s^3, the limits of UN Regulation 79 for lane keeping;
``planned_max_lateral_accel_mps2`` the largest ``v^2 kappa`` of the planned path where
the car is (what the plan asks of the car, tracked perfectly).

Grip. ``max_friction_use`` is the largest ``|a| / (mu g)``, that lateral acceleration and
the longitudinal rate of the speed against the road's friction ``vehicle.friction``;
``beyond_grip_ratio`` the share of steps that asked more of the road than it gives (the
model's own measure, :func:`sim.world.vehicle.grip_demand`: for the dynamic model an
axle's tyre sliding). A car beyond grip for ``GRIP_LOSS_TIME`` ends its run
(``beyond_grip``, :mod:`sim.run.step`).

Lanes. ``lane_transitions`` counts the lane changes the car drove through where its lane
ended (``lane_changes``: where, on which edge, from which lane to which;
:mod:`sim.world.netroute`).

Traffic (:func:`traffic_metrics`): gaps to oncoming vehicles while passing, centre-line
crossings with an oncoming vehicle near, collisions (SUMO's and a footprint overlap), the
gap and time to collision to the vehicle ahead and ``near_misses`` (SUMO steps with a time
to collision below 1.5 s or a gap below 2 m), from the traffic bridge's log.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.config.world import VehicleParams
from sim.run.result import SimResult
from sim.world.road import Road
from sim.world.traffic import TrafficLog
from sim.world.vehicle import GRAVITY

FloatArray = NDArray[np.float64]
AUTHORS_HALF_WIDTH = 0.85  # [m] the authors' evaluation code
PASSING_WINDOW = 12.0  # [m] half-length of the window in which two cars are passing
COMFORT_LATERAL_ACCEL = 3.0  # [m/s^2] UN R79 lane keeping
COMFORT_LATERAL_JERK = 5.0  # [m/s^3] UN R79, over a 0.5 s moving average
JERK_WINDOW = 0.5  # [s]
NEAR_MISS_TTC = 1.5  # [s] time to collision with the vehicle ahead
NEAR_MISS_GAP = 2.0  # [m] bumper to bumper


@dataclass(frozen=True)
class Corridor:
    """Per-step corridor quantities of a run."""

    left_margin: FloatArray  # [m] centre line minus the leftmost corner (negative: over it)
    right_margin: FloatArray  # [m] rightmost corner minus the road edge
    lateral_only_margin: FloatArray  # [m] authors' variant on the planned path
    planned_margin: FloatArray  # [m] the body on the planned path: nearer border

    @property
    def border_distance(self) -> FloatArray:
        """Distance of the body to the nearer border, per step [m]."""
        return np.minimum(self.left_margin, self.right_margin)


def footprint_corners(
    x: FloatArray, y: FloatArray, yaw: FloatArray, p: VehicleParams
) -> tuple[FloatArray, FloatArray]:
    """World coordinates of the four body corners of rear-axle poses, shape ``(n, 4)``.

    Order: front-left, front-right, rear-right, rear-left.
    """
    cx, cy = _corners(x, y, yaw, p)
    return cx.T, cy.T


def _corners(
    x: FloatArray, y: FloatArray, yaw: FloatArray, p: VehicleParams
) -> tuple[FloatArray, FloatArray]:
    """:func:`footprint_corners` corner by corner, shape ``(4, n)``: each corner's track
    one contiguous row (the same numbers)."""
    front = p.length - p.rear_overhang
    back = -p.rear_overhang
    half = 0.5 * p.width
    lon = np.array([[front], [front], [back], [back]])
    lat = np.array([[half], [-half], [-half], [half]])
    c, s = np.cos(yaw), np.sin(yaw)
    return x + c * lon - s * lat, y + s * lon + c * lat


def _margins(
    x: FloatArray, y: FloatArray, yaw: FloatArray, p: VehicleParams, road: Road
) -> tuple[FloatArray, FloatArray]:
    """Left and right margins [m] of the body at rear-axle poses (negative: over)."""
    cx, cy = _corners(x, y, yaw, p)
    s, d = road.to_frenet_track(cx.ravel(), cy.ravel())  # each corner's track in turn
    d = d.reshape(cx.shape)
    half = road.half_width_at(s).reshape(cx.shape)  # the lane's own width at each corner
    return (half - d).min(axis=0), (d + half).min(axis=0)


def corridor(result: SimResult, road: Road, half_width: float = AUTHORS_HALF_WIDTH) -> Corridor:
    """Corner-based (driven and planned) and lateral-only corridor margins at every step."""
    left, right = _margins(result.x, result.y, result.yaw, result.vehicle, road)
    p_left, p_right = _margins(
        result.path_x, result.path_y, result.path_heading, result.vehicle, road
    )
    half_lane = road.half_width_at(result.s)
    return Corridor(
        left_margin=left,
        right_margin=right,
        lateral_only_margin=(half_lane - half_width) - np.abs(result.path_d),
        planned_margin=np.minimum(p_left, p_right),
    )


def averaged_jerk(a_lat: FloatArray, dt: float, window: float = JERK_WINDOW) -> FloatArray:
    """The moving average of lateral jerk over ``window`` [m/s^3]; NaN in the first window.

    >>> averaged_jerk(np.arange(12) * 0.1, 0.05)[10:]  # 2 m/s^3 throughout
    array([2., 2.])
    """
    n = max(1, round(window / dt))
    out = np.full(a_lat.size, np.nan)
    if a_lat.size > n:
        out[n:] = (a_lat[n:] - a_lat[:-n]) / (n * dt)
    return out


def run_series(result: SimResult, cor: Corridor) -> dict[str, NDArray[Any]]:
    """The whole run's per-step series :func:`summarize` selects from (made once for a
    run's summaries: the whole run's and each curve's)."""
    dt = result.dt
    a_lat = result.a_lat()
    many = a_lat.size > 1
    jerk_avg = np.abs(averaged_jerk(a_lat, dt))
    accel = np.gradient(result.v, dt) if many else np.zeros_like(a_lat)
    return {
        "a_lat": a_lat,
        "jerk": np.gradient(a_lat, dt) if many else np.zeros_like(a_lat),
        "steer_rate": np.gradient(result.steer, dt) if many else np.zeros_like(a_lat),
        "jerk_avg": jerk_avg,
        "finite_jerk_avg": np.isfinite(jerk_avg),
        "uncomfortable": (np.abs(a_lat) > COMFORT_LATERAL_ACCEL)
        | (np.nan_to_num(jerk_avg) > COMFORT_LATERAL_JERK),
        "planned_accel": result.v * result.v * np.abs(result.path_curvature),
        "friction": np.hypot(a_lat, accel) / (GRAVITY * result.vehicle.friction),
        "grip": result.grip_demand(),
        "border": cor.border_distance,
    }


def summarize(
    result: SimResult, cor: Corridor, sel: NDArray[np.bool_],
    series: dict[str, NDArray[Any]] | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Every safety, quality and comfort figure of a run over the steps ``sel`` (the whole
    run, an evaluation curve, the study's scored stations): the one definition of each.
    ``series``: the run's :func:`run_series`, where it is made already."""
    n = int(sel.sum())
    if n == 0:
        raise ValueError("no steps in the selected range")
    f = run_series(result, cor) if series is None else series
    a_lat, jerk, steer_rate, jerk_avg = f["a_lat"], f["jerk"], f["steer_rate"], f["jerk_avg"]
    uncomfortable, planned_accel, friction = f["uncomfortable"], f["planned_accel"], f["friction"]
    e = result.tracking_error[sel]
    valid = sel & f["finite_jerk_avg"]
    border = f["border"]
    return {
        "steps": n,
        "border_violation_ratio": float(np.mean(border[sel] < 0.0)),
        "centre_line_violation_ratio": float(np.mean(cor.left_margin[sel] < 0.0)),
        "road_edge_violation_ratio": float(np.mean(cor.right_margin[sel] < 0.0)),
        "lateral_only_violation_ratio": float(np.mean(cor.lateral_only_margin[sel] < 0.0)),
        "min_border_distance_m": float(border[sel].min()),
        "min_centre_line_distance_m": float(cor.left_margin[sel].min()),
        "min_road_edge_distance_m": float(cor.right_margin[sel].min()),
        "lateral_only_min_border_distance_m": float(cor.lateral_only_margin[sel].min()),
        "rms_tracking_error_m": float(np.sqrt(np.mean(e * e))),
        "max_tracking_error_m": float(np.abs(e).max()),
        "max_lateral_accel_mps2": float(np.abs(a_lat[sel]).max()),
        "max_lateral_jerk_mps3": float(np.abs(jerk[sel]).max()),
        "max_lateral_jerk_0p5s_mps3": float(jerk_avg[valid].max()) if valid.any() else 0.0,
        "comfort_violation_ratio": float(np.mean(uncomfortable[sel])),
        "planned_max_lateral_accel_mps2": float(planned_accel[sel].max()),
        "planned_border_violation_ratio": float(np.mean(cor.planned_margin[sel] < 0.0)),
        "planned_min_border_distance_m": float(cor.planned_margin[sel].min()),
        "max_steer_rate_radps": float(np.abs(steer_rate[sel]).max()),
        "max_abs_offset_m": float(np.abs(result.d[sel]).max()),
        "max_abs_planned_offset_m": float(np.abs(result.path_d[sel]).max()),
        "max_friction_use": float(friction[sel].max()),
        "beyond_grip_ratio": float(np.mean(f["grip"][sel] > 1.0)),
    }


#: how a run ended (``end_reason``), from the loop's ``SimResult.end``
END_REASON = {
    "stop": "completed",  # reached the route's stop station
    "duration": "completed",  # drove the route's duration
    "left_road": "left_road",  # the body wholly over the road's edge
    "left_lane": "left_lane",  # the body wholly in another lane (oncoming or alongside)
    "wrong_way": "wrong_way",  # drove back along its route (turned round, looped)
    "beyond_grip": "beyond_grip",  # asked more of the tyres than the road gives: it slides
    "max_steps": "out_of_steps",  # the step budget ran out before the stop (too slow)
    "running": "running",  # an agent's episode, cut where it stands
}
END_TEXT = {
    "completed": "completed",
    "left_road": "left the road",
    "left_lane": "left its lane",
    "wrong_way": "drove back along its route",
    "beyond_grip": "beyond grip",
    "out_of_steps": "ran out of steps before the stop (twice the time it should take)",
    "running": "still running",
    "timeout": "abandoned: timeout",
    "planner_error": "a plugin broke",
}


def how_it_ended(result: SimResult, cor: Corridor, road: Road) -> dict[str, Any]:
    """``end_reason`` (completed: the stop or the duration reached on the road; left_road,
    left_lane, wrong_way, beyond_grip, out_of_steps, running), where and when
    (``end_station_m``, ``end_time_s``), the evaluation curve it was in (``end_curve``)
    and the body's distance to the nearer border there (``end_border_distance_m``,
    negative: beyond it)."""
    s_end = float(result.s[-1])
    curve = next((c.number for c in road.curves if c.s_start <= s_end <= c.s_end), None)
    return {
        "end_reason": END_REASON.get(result.end, result.end),
        "end_station_m": s_end,
        "end_time_s": float(result.t[-1]),
        "end_curve": curve,
        "end_border_distance_m": float(cor.border_distance[-1]),
        "end_friction_use": (
            float(result.grip_demand()[-1]) if result.end == "beyond_grip" else None
        ),
    }


def end_line(metrics: dict[str, Any]) -> str:
    """One line of how a run ended: ``completed at s = 2340 m (t = 85.3 s)``, or ``stopped
    at s = 540 m (t = 22.1 s) in curve 3: left the road, body 1.2 m beyond the border``."""
    reason = str(metrics.get("end_reason", "?"))
    where = f"s = {metrics['end_station_m']:.0f} m (t = {metrics['end_time_s']:.1f} s)"
    if metrics.get("end_curve") is not None:
        where += f" in curve {metrics['end_curve']}"
    if reason == "completed":
        return f"completed at {where}"
    text = f"stopped at {where}: {END_TEXT.get(reason, reason)}"
    border = metrics.get("end_border_distance_m")
    if reason in ("left_road", "left_lane") and border is not None and border < 0.0:
        text += f", body {-border:.1f} m beyond the border"
    if reason == "beyond_grip" and metrics.get("end_friction_use") is not None:
        text += f" ({metrics['end_friction_use']:.1f} x the road's grip)"
    return text


def evaluate(
    result: SimResult,
    road: Road,
    requirements: dict[str, Any] | None = None,
    signals: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """All metrics: for the whole run and for each evaluation curve it drives through, and
    how it ended (:func:`how_it_ended`); with parsed ``requirements`` (name -> formula),
    each one's robustness under ``requirements`` (:mod:`sim.run.requirements`), the
    signals they named put into ``signals``."""
    cor = corridor(result, road)
    everything = np.ones(result.t.size, dtype=bool)
    series = run_series(result, cor)
    out = summarize(result, cor, everything, series)
    out.update(how_it_ended(result, cor, road))
    out.update({f"{k}": int(v) for k, v in result.counters.items() if k != "steps"})
    out.setdefault("planner_fallbacks", 0)
    curves = []
    worst: tuple[float, int] | None = None
    for c in road.curves:
        sel = (result.s >= c.s_start) & (result.s <= c.s_end)
        if not sel.any():
            continue
        summary = summarize(result, cor, sel, series)
        curves.append(
            {"number": c.number, "name": c.name, "s_start": c.s_start, "s_end": c.s_end, **summary}
        )
        if worst is None or summary["min_border_distance_m"] < worst[0]:
            worst = (summary["min_border_distance_m"], c.number)
    out["curves"] = curves
    out["worst_curve"] = worst[1] if worst else None
    driven = [  # the lane changes the car drove through (its lane ended: a merge, a drop)
        c for c in road.lane_changes if result.s[0] <= c.s_start and c.s_end <= result.s[-1]
    ]
    out["lane_transitions"] = len(driven)
    out["lane_changes"] = [dict(c.__dict__) for c in driven]
    if requirements:
        from sim.run.requirements import evaluate as robustness

        out["requirements"], named = robustness(requirements, result, road, cor)
        if signals is not None:
            signals.update(named)
    return finite_or_absent(out)


def _unmeasurable(table: dict[str, Any], prefix: str, why: dict[str, str]) -> None:
    """Drops ``table``'s numbers that are None (they do not apply) or not finite (they
    could not be computed: named in ``why``)."""
    for key, value in list(table.items()):
        if value is None:
            del table[key]
        elif isinstance(value, float) and not math.isfinite(value):
            del table[key]
            why[prefix + key] = f"{value} over the steps it covers: not a number to report"


def finite_or_absent(out: dict[str, Any]) -> dict[str, Any]:
    """A run's metrics with every number finite or absent, never null: what does not apply
    is left out, what could not be computed is left out and said in ``unmeasured``."""
    why: dict[str, str] = {}
    _unmeasurable(out, "", why)
    for c in out.get("curves", []):
        _unmeasurable(c, f"curves.{c['number']}.", why)
    if why:
        out["unmeasured"] = why
    return out


def traffic_metrics(
    log: TrafficLog,
    result: SimResult,
    road: Road,
    vehicle: VehicleParams,
    other_length: float = 4.6,
    other_width: float = 1.8,
    time_gap: float = 4.0,
    every: int = 4,
) -> dict[str, Any]:
    """Gap, crossing and collision metrics of a run with traffic (vectorised after it)."""
    n = result.t.size
    out: dict[str, Any] = {
        "traffic_vehicles_seen": len(set(log.vid)),
        "traffic_vehicles_in_simulation_mean": float(np.mean(log.vehicles_in_sim))
        if log.vehicles_in_sim
        else 0.0,
    }
    lat_sumo = np.array(log.ego_lateral_sumo)
    sumo_steps = np.arange(lat_sumo.size) * every
    ok = sumo_steps < n
    near = [
        (gap, gap / (v_ego - v_lead) if v_ego > v_lead else math.inf)
        for k, gap, v_lead, v_ego in log.leader
        if k < n
    ]
    out["min_gap_ahead_m"] = min((g for g, _ in near), default=None)
    out["min_time_to_collision_s"] = min((c for _, c in near if math.isfinite(c)), default=None)
    out["near_misses"] = sum(1 for g, c in near if c < NEAR_MISS_TTC or g < NEAR_MISS_GAP)
    out["sumo_lateral_mismatch_max_m"] = (
        float(np.abs(lat_sumo[ok] - result.d[sumo_steps[ok]]).max()) if ok.any() else 0.0
    )
    steps = np.array(log.step, dtype=int)
    keep = steps < n
    steps = steps[keep]
    onc = np.array(log.oncoming, dtype=bool)[keep]
    ox, oy = np.array(log.x)[keep], np.array(log.y)[keep]
    ov = np.array(log.speed)[keep]
    cor = corridor(result, road)
    crossing = cor.left_margin < 0.0
    out.update(
        {
            "min_lateral_gap_oncoming_m": math.inf,
            "min_longitudinal_gap_oncoming_m": math.inf,
            "centre_line_crossings_with_oncoming": 0,
            "collisions_sumo": len(log.collisions),
            "collisions_footprint": 0,
        }
    )
    if steps.size:
        s_o, d_o = road.to_frenet(ox, oy)
        s_e, d_e = result.s[steps], result.d[steps]
        ds = s_o - s_e  # ahead of the ego's rear axle
        front = vehicle.length - vehicle.rear_overhang
        # longitudinal overlap of the two bodies (the other car centred on its position)
        overlap = (ds + other_length / 2 > -vehicle.rear_overhang) & (ds - other_length / 2 < front)
        # passing: within a window wide enough that a 5-10 Hz record always holds a sample
        # of it (closing at 50 m/s the cars move 10 m between samples at 5 Hz)
        passing = np.abs(ds - 0.5 * (front - vehicle.rear_overhang)) < PASSING_WINDOW
        ego_left = result.d[steps] + 0.5 * vehicle.width  # approximately, heading small
        lat_gap = (d_o - other_width / 2) - ego_left
        if np.any(onc & passing):
            out["min_lateral_gap_oncoming_m"] = float(lat_gap[onc & passing].min())
            out["mean_lateral_gap_oncoming_m"] = float(lat_gap[onc & passing].mean())
            out["oncoming_passings"] = int(np.unique(np.array(log.vid)[keep][onc & passing]).size)
        cross = crossing[steps] & onc & (ds > 0)
        if np.any(cross):
            out["min_longitudinal_gap_oncoming_m"] = float(
                (ds[cross] - other_length / 2 - front).min()
            )
        closing = result.v[steps] + ov
        soon = onc & (ds > 0) & (ds < time_gap * np.maximum(closing, 1.0))
        out["centre_line_crossings_with_oncoming"] = int(
            np.unique(steps[soon & crossing[steps]]).size
        )
        # footprint overlap: same Frenet box test, any direction
        same_place = overlap & (np.abs(d_o - d_e) < 0.5 * (vehicle.width + other_width))
        out["collisions_footprint"] = int(np.unique(steps[same_place]).size)
    return out

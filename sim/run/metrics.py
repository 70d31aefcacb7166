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

Quality. Tracking error is the car's (rear-axle) lateral offset from the planned path;
lateral acceleration is ``v * yaw_rate``, its jerk and the steering rate are finite
differences over the step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.run.loop import SimResult
from sim.world.road import Road

FloatArray = NDArray[np.float64]
AUTHORS_HALF_WIDTH = 0.85  # [m] the authors' evaluation code


@dataclass(frozen=True)
class Corridor:
    """Per-step corridor quantities of a run."""

    left_margin: FloatArray  # [m] centre line minus the leftmost corner (negative: over it)
    right_margin: FloatArray  # [m] rightmost corner minus the road edge
    lateral_only_margin: FloatArray  # [m] authors' variant on the planned path

    @property
    def border_distance(self) -> FloatArray:
        """Distance of the body to the nearer border, per step [m]."""
        return np.minimum(self.left_margin, self.right_margin)


def footprint_corners(result: SimResult) -> tuple[FloatArray, FloatArray]:
    """World coordinates of the four body corners, shape ``(n, 4)``.

    Order: front-left, front-right, rear-right, rear-left.
    """
    p = result.vehicle
    front = p.length - p.rear_overhang
    back = -p.rear_overhang
    half = 0.5 * p.width
    lon = np.array([front, front, back, back])
    lat = np.array([half, -half, -half, half])
    c, s = np.cos(result.yaw)[:, None], np.sin(result.yaw)[:, None]
    return result.x[:, None] + c * lon - s * lat, result.y[:, None] + s * lon + c * lat


def corridor(result: SimResult, road: Road, half_width: float = AUTHORS_HALF_WIDTH) -> Corridor:
    """Corner-based and lateral-only corridor margins at every step."""
    cx, cy = footprint_corners(result)
    _, d = road.to_frenet(cx.ravel(), cy.ravel())
    d = d.reshape(cx.shape)
    half_lane = 0.5 * road.lane_width
    return Corridor(
        left_margin=half_lane - d.max(axis=1),
        right_margin=d.min(axis=1) + half_lane,
        lateral_only_margin=(half_lane - half_width) - np.abs(result.path_d),
    )


def _summary(result: SimResult, cor: Corridor, sel: NDArray[np.bool_]) -> dict[str, Any]:
    n = int(sel.sum())
    if n == 0:
        raise ValueError("no steps in the selected range")
    dt = result.dt
    a_lat = result.v * result.yaw_rate
    jerk = np.gradient(a_lat, dt) if a_lat.size > 1 else np.zeros_like(a_lat)
    steer_rate = np.gradient(result.steer, dt) if a_lat.size > 1 else np.zeros_like(a_lat)
    e = result.tracking_error[sel]
    return {
        "steps": n,
        "border_violation_ratio": float(np.mean(cor.border_distance[sel] < 0.0)),
        "centre_line_violation_ratio": float(np.mean(cor.left_margin[sel] < 0.0)),
        "road_edge_violation_ratio": float(np.mean(cor.right_margin[sel] < 0.0)),
        "lateral_only_violation_ratio": float(np.mean(cor.lateral_only_margin[sel] < 0.0)),
        "min_border_distance_m": float(cor.border_distance[sel].min()),
        "min_centre_line_distance_m": float(cor.left_margin[sel].min()),
        "min_road_edge_distance_m": float(cor.right_margin[sel].min()),
        "lateral_only_min_border_distance_m": float(cor.lateral_only_margin[sel].min()),
        "rms_tracking_error_m": float(np.sqrt(np.mean(e * e))),
        "max_tracking_error_m": float(np.abs(e).max()),
        "max_lateral_accel_mps2": float(np.abs(a_lat[sel]).max()),
        "max_lateral_jerk_mps3": float(np.abs(jerk[sel]).max()),
        "max_steer_rate_radps": float(np.abs(steer_rate[sel]).max()),
        "max_abs_offset_m": float(np.abs(result.d[sel]).max()),
        "max_abs_planned_offset_m": float(np.abs(result.path_d[sel]).max()),
    }


def evaluate(result: SimResult, road: Road) -> dict[str, Any]:
    """All metrics: for the whole run and for each evaluation curve it drives through."""
    cor = corridor(result, road)
    everything = np.ones(result.t.size, dtype=bool)
    out = _summary(result, cor, everything)
    out.update({f"{k}": int(v) for k, v in result.counters.items() if k != "steps"})
    out.setdefault("planner_fallbacks", 0)
    curves = []
    worst: tuple[float, int] | None = None
    for c in road.curves:
        sel = (result.s >= c.s_start) & (result.s <= c.s_end)
        if not sel.any():
            continue
        summary = _summary(result, cor, sel)
        curves.append(
            {"number": c.number, "name": c.name, "s_start": c.s_start, "s_end": c.s_end, **summary}
        )
        if worst is None or summary["min_border_distance_m"] < worst[0]:
            worst = (summary["min_border_distance_m"], c.number)
    out["curves"] = curves
    out["worst_curve"] = worst[1] if worst else None
    return out

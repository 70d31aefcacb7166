"""Corridor metrics on runs whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from sim.config.world import VehicleParams
from sim.run.metrics import averaged_jerk, corridor, evaluate, footprint_corners
from sim.run.result import SimResult
from sim.world.road import Road
from tests.conftest import S_CURVE_NET

P = VehicleParams()


def _record(**arrays: np.ndarray) -> SimResult:
    """A record from a few arrays; the rest zero, the path where the car is."""
    n = arrays["x"].size
    z = np.zeros(n)
    fields = {"t": np.arange(n) * 0.05, "v": z, "steer": z, "yaw_rate": z, "s": z, "d": z}
    fields.update(path_d=z, tracking_error=z, path_curvature=z, yaw=z)
    fields.update(arrays)
    fields.setdefault("path_x", fields["x"])
    fields.setdefault("path_y", fields["y"])
    fields.setdefault("path_heading", fields["yaw"])
    return SimResult(replanned=np.zeros(n, bool), dt=0.05, vehicle=P, **fields)


def _parked_along(
    road: Road, offset: float, path_offset: float | None = None, v: float = 20.0
) -> SimResult:
    """A car whose rear axle runs at a constant offset, heading along the lane; its planned
    path at ``path_offset`` (default: where the car is)."""
    s = np.arange(10.0, road.length - 10.0, 1.0)
    x, y = road.to_xy(s, offset)
    po = offset if path_offset is None else path_offset
    px, py = road.to_xy(s, po)
    n = s.size
    return _record(
        x=x,
        y=y,
        yaw=road.heading_at(s),
        v=np.full(n, v),
        s=s,
        d=np.full(n, offset),
        path_d=np.full(n, po),
        path_x=px,
        path_y=py,
    )


def test_footprint_corners_of_a_car_at_the_origin() -> None:
    cx, cy = footprint_corners(np.zeros(1), np.zeros(1), np.zeros(1), P)
    front = P.length - P.rear_overhang
    np.testing.assert_allclose(cx[0], [front, front, -P.rear_overhang, -P.rear_overhang])
    np.testing.assert_allclose(cy[0], [0.907, -0.907, -0.907, 0.907])


def test_border_distances_of_a_car_half_a_metre_left() -> None:
    road = Road.from_net(S_CURVE_NET)
    cor = corridor(_parked_along(road, 0.5), road)
    # 1.85 - (0.5 + 0.907) on the straights (most of the map); in the curves the corners of
    # a straight body move across the curving lane by at most (3.67 m)^2 / (2 * 440 m)
    assert np.median(cor.left_margin) == pytest.approx(0.443, abs=1e-6)
    assert np.abs(cor.left_margin - 0.443).max() < 3.7**2 / (2 * 440.0)
    assert np.median(cor.right_margin) == pytest.approx(1.85 + 0.5 - 0.907, abs=1e-6)


def test_violations_split_into_centre_line_and_road_edge() -> None:
    road = Road.from_net(S_CURVE_NET)
    left = evaluate(_parked_along(road, 1.0), road)
    assert left["border_violation_ratio"] == 1.0
    assert left["centre_line_violation_ratio"] == 1.0
    assert left["road_edge_violation_ratio"] == 0.0
    assert left["min_centre_line_distance_m"] < -0.05
    right = evaluate(_parked_along(road, -1.0), road)
    assert right["road_edge_violation_ratio"] == 1.0
    assert right["centre_line_violation_ratio"] == 0.0
    inside = evaluate(_parked_along(road, 0.3), road)
    assert inside["border_violation_ratio"] == 0.0


def test_lateral_only_variant_is_the_authors_threshold_on_the_planned_path() -> None:
    road = Road.from_net(S_CURVE_NET)
    # 1.85 - 0.85 = 1.0 m: 0.99 inside, 1.01 outside
    assert evaluate(_parked_along(road, 0.0, 0.99), road)["lateral_only_violation_ratio"] == 0
    assert evaluate(_parked_along(road, 0.0, -1.01), road)["lateral_only_violation_ratio"] == 1
    m = evaluate(_parked_along(road, 0.0, 0.7), road)
    assert m["lateral_only_min_border_distance_m"] == pytest.approx(0.3)


def test_planned_body_corridor_is_the_body_on_the_planned_path() -> None:
    road = Road.from_net(S_CURVE_NET)
    # the car in the middle, its plan 1 m left: the plan's body is over the centre line
    m = evaluate(_parked_along(road, 0.0, 1.0), road)
    assert m["border_violation_ratio"] == 0.0
    assert m["planned_border_violation_ratio"] == 1.0
    assert m["planned_min_border_distance_m"] == pytest.approx(1.85 - 1.0 - 0.907, abs=0.02)
    same = evaluate(_parked_along(road, 0.5), road)
    assert same["planned_min_border_distance_m"] == pytest.approx(
        same["min_border_distance_m"], abs=1e-9
    )


def test_averaged_jerk_is_the_mean_of_the_step_jerks_over_half_a_second() -> None:
    rng = np.random.default_rng(1)
    a = np.cumsum(rng.normal(0.0, 0.1, 400))
    step_jerk = np.diff(a) / 0.05
    avg = averaged_jerk(a, 0.05)
    assert np.isnan(avg[:10]).all()
    np.testing.assert_allclose(avg[10:], [step_jerk[k - 10 : k].mean() for k in range(10, 400)])


def test_comfort_on_a_circle_and_a_jolt() -> None:
    """25 m/s on R = 200 m: 3.125 m/s^2, over the R79 limit; planned = driven."""
    n = 200
    v, k = 25.0, 1.0 / 200.0
    x = np.arange(n) * 1.25
    r = _record(x=x, y=np.zeros(n), v=np.full(n, v), yaw_rate=np.full(n, v * k),
                path_curvature=np.full(n, k))  # fmt: skip
    road = Road.from_net(S_CURVE_NET)
    m = evaluate(r, road)
    assert m["max_lateral_accel_mps2"] == pytest.approx(3.125)
    assert m["planned_max_lateral_accel_mps2"] == pytest.approx(3.125)
    assert m["comfort_violation_ratio"] == 1.0
    assert m["max_lateral_jerk_0p5s_mps3"] == pytest.approx(0.0)
    # a step of 2 m/s^2 in a_y: 4 m/s^3 averaged over 0.5 s (inside R79), never above 3 m/s^2
    yaw_rate = np.where(np.arange(n) >= 100, 2.0 / v, 0.0)
    m = evaluate(_record(x=x, y=np.zeros(n), v=np.full(n, v), yaw_rate=yaw_rate), road)
    assert m["max_lateral_jerk_0p5s_mps3"] == pytest.approx(4.0)
    assert m["comfort_violation_ratio"] == 0.0
    # a step of 3 m/s^2: 6 m/s^3 for the 10 steps after it
    m = evaluate(_record(x=x, y=np.zeros(n), v=np.full(n, v), yaw_rate=1.5 * yaw_rate), road)
    assert m["comfort_violation_ratio"] == pytest.approx(10 / n)

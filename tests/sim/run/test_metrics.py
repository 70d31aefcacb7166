"""Corridor metrics on runs whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from sim.config.world import VehicleParams
from sim.run.metrics import corridor, evaluate, footprint_corners
from sim.run.result import SimResult
from sim.world.road import Road
from tests.conftest import S_CURVE_NET

P = VehicleParams()


def _parked_along(road: Road, offset: float, path_offset: float = 0.0) -> SimResult:
    """A car whose rear axle runs at a constant offset, heading along the lane."""
    s = np.arange(10.0, road.length - 10.0, 1.0)
    x, y = road.to_xy(s, offset)
    n = s.size
    z = np.zeros(n)
    return SimResult(
        t=np.arange(n) * 0.05,
        x=x,
        y=y,
        yaw=road.heading_at(s),
        v=np.full(n, 20.0),
        steer=z,
        yaw_rate=z,
        s=s,
        d=np.full(n, offset),
        path_d=np.full(n, path_offset),
        tracking_error=z,
        replanned=np.zeros(n, bool),
        dt=0.05,
        vehicle=P,
    )


def test_footprint_corners_of_a_car_at_the_origin() -> None:
    r = SimResult(
        t=np.zeros(1),
        x=np.zeros(1),
        y=np.zeros(1),
        yaw=np.zeros(1),
        v=np.zeros(1),
        steer=np.zeros(1),
        yaw_rate=np.zeros(1),
        s=np.zeros(1),
        d=np.zeros(1),
        path_d=np.zeros(1),
        tracking_error=np.zeros(1),
        replanned=np.zeros(1, bool),
        dt=0.05,
        vehicle=P,
    )
    cx, cy = footprint_corners(r)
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

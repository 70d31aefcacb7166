"""The mid-lane baseline (planner/midlane.py): it follows the camera's mid-lane cubic,
replans every period, holds its path between and skips stale measurements; the g2 path
moves onto each new mid-lane without a curvature step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.midlane import MidlanePlanner, midlane_path
from planner.params import MidlaneParams
from planner.types import LaneModel, VehicleState


def _lane(c0: float, c2: float, k: int = 0, held: bool = False) -> LaneModel:
    mid = np.array([c0, 0.0, c2, 0.0])
    half = np.array([1.75, 0.0, 0.0, 0.0])
    return LaneModel(mid, mid + half, mid - half, 80.0, np.zeros(3), k, held)


def test_the_path_is_the_mid_lane_cubic_in_the_world() -> None:
    # a car at (10, 5) heading north: a point x ahead and y left lies at (10 - y, 5 + x)
    state = VehicleState(10.0, 5.0, math.pi / 2.0, 25.0, 0.0)
    path = midlane_path(_lane(0.3, 1e-3), state, 1.0)
    xv = np.arange(path.s.size) * 1.0
    yv = 0.3 + 1e-3 * xv * xv
    np.testing.assert_allclose(path.x, 10.0 - yv, atol=1e-12)
    np.testing.assert_allclose(path.y, 5.0 + xv, atol=1e-12)
    # curvature of y = c0 + c2 x^2 at x = 0 is 2 c2; the path reaches the view range
    assert path.curvature[0] == pytest.approx(2e-3, rel=1e-12)
    assert path.s[-1] >= 80.0 - 1.0


def test_replans_every_period_holds_between_and_skips_stale_measurements() -> None:
    planner = MidlanePlanner(MidlaneParams(period=10, path="cubic"))
    state = VehicleState(0.0, 0.0, 0.0, 25.0, 0.0)
    calls: list[int] = []
    lanes = {0: _lane(0.0, 0.0), 10: _lane(0.1, 0.0, 10, held=True), 11: _lane(0.2, 0.0, 11)}

    def measure_at(k: int):  # type: ignore[no-untyped-def]
        def measure() -> LaneModel:
            calls.append(k)
            return lanes[k]

        return measure

    first = planner.plan(0, state, measure_at(0))
    assert first.replanned and planner.held_until(1) == 10
    for k in range(1, 10):  # held: no measurement asked
        step = planner.plan(k, state, measure_at(k))
        assert step.path is first.path and not step.replanned
    stale = planner.plan(10, state, measure_at(10))  # a dropout: keep the path, ask again
    assert stale.path is first.path and planner.stale_skips == 1
    assert planner.held_until(11) == 11
    fresh = planner.plan(11, state, measure_at(11))
    assert fresh.replanned and fresh.path.y[0] == pytest.approx(0.2)
    assert calls == [0, 10, 11] and planner.replans == 2
    planner.replan_now()
    assert planner.held_until(12) == 12
    planner.reset()
    assert planner.replans == 0 and planner.held_until(5) == 5


def test_the_g2_path_has_no_curvature_step_at_a_replan_and_ends_on_the_cubic() -> None:
    """On the previous mid-lane (a straight) the car gets a lane that bends (kappa =
    2 c2 = 4e-3): the cubic path's curvature jumps to it at once; the g2 path starts at
    the curvature the car follows (0) and reaches the cubic's after the transition."""
    state = VehicleState(0.0, 0.0, 0.0, 25.0, 0.0)
    straight, bent = _lane(0.0, 0.0), _lane(0.0, 2e-3, 30)
    g2 = MidlanePlanner(MidlaneParams(period=30), view_range=80.0)
    cubic = MidlanePlanner(MidlaneParams(period=30, path="cubic"), view_range=80.0)
    for planner in (g2, cubic):
        planner.plan(0, state, lambda: straight)
    new_g2 = g2.plan(30, state, lambda: bent).path
    new_cubic = cubic.plan(30, state, lambda: bent).path
    assert new_cubic.curvature[0] == pytest.approx(4e-3, rel=1e-9)
    assert abs(new_g2.curvature[0]) < 1e-9
    # [1/m] per 1 m sample: a quarter of the cubic's step at once (a lane that bends this
    # suddenly is this test's; on a road the next cubic differs little from the last)
    assert np.abs(np.diff(new_g2.curvature)).max() < 1e-3
    # past the transition (one period, 30 m at 25 m/s) the path is the cubic itself
    beyond = new_g2.x > 45.0
    np.testing.assert_allclose(new_g2.y[beyond], 2e-3 * new_g2.x[beyond] ** 2, atol=0.02)

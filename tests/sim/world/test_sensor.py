"""The lane camera: cubic fits, conventions, noise, latency and dropouts."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from planner.types import VehicleState, poly_eval
from sim.config.world import SensorParams
from sim.world.road import Road
from sim.world.sensor import LaneSensor, fit_cubics
from tests.conftest import S_CURVE_NET


def test_fit_on_an_exact_cubic_returns_its_coefficients() -> None:
    c = np.array([[0.3, -0.02, 1.5e-3, -4e-6], [-1.55, 0.01, -2e-4, 3e-7]])
    x = np.tile(np.linspace(0.0, 150.0, 76), (2, 1)) + np.array([[0.0], [0.4]])
    y = np.stack([poly_eval(ci, xi) for ci, xi in zip(c, x, strict=True)])
    w = 1.0 / (1.0 + x / 50.0) ** 2
    coef, rms, _ = fit_cubics(x, y, w, 150.0)
    np.testing.assert_allclose(coef, c, rtol=0, atol=1e-9)
    assert rms.max() < 1e-9


def _state_on(road: Road, s: float, d: float = 0.0, yaw_error: float = 0.0) -> VehicleState:
    x, y = road.to_xy(s, d)
    return VehicleState(float(x), float(y), float(road.heading_at(s)) + yaw_error, 25.0, 0.0)


def test_on_a_circle_the_curvature_is_2_c2(make_map: Callable[..., Path]) -> None:
    radius = 400.0
    net = make_map([("line", 50.0, 0, 0), ("arc", 800.0, 1 / radius, 1 / radius)])
    road = Road.from_net(net)
    sensor = LaneSensor(road, SensorParams(), np.random.default_rng(0))
    state = _state_on(road, 200.0, d=0.25)
    lane = sensor.measure(0, lambda j: state)
    lane_radius = radius + road.lane_width / 2.0  # forward lane, right of the reference
    # A circle is not a cubic in x: its y(x) has x^4 and higher terms, and the
    # least-squares cubic over 150 m of an R = 400 m circle has 2 c2 4 % below 1/R
    # (the Taylor cubic would have it exact). It stays within a centimetre of the circle.
    assert 2.0 * lane.mid[2] == pytest.approx(1.0 / lane_radius, rel=0.05)
    assert lane.residual.max() < 0.01
    assert lane.mid[0] == pytest.approx(-0.25, abs=0.02)  # the car sits 0.25 m left
    assert lane.width == pytest.approx(road.lane_width, abs=0.01)


def test_yawed_car_sees_the_lane_turned_the_other_way() -> None:
    road = Road.from_net(S_CURVE_NET)
    sensor = LaneSensor(road, SensorParams(), np.random.default_rng(0))
    lane = sensor.measure(0, lambda j: _state_on(road, 300.0, yaw_error=0.02))
    assert lane.mid[1] == pytest.approx(np.tan(-0.02), abs=1e-4)


def test_noise_is_seeded_and_grows_with_range() -> None:
    road = Road.from_net(S_CURVE_NET)
    params = SensorParams(noise_std=0.05, noise_growth=0.002)
    state = _state_on(road, 300.0)

    def lane(seed: int):  # type: ignore[no-untyped-def]
        return LaneSensor(road, params, np.random.default_rng(seed)).measure(0, lambda j: state)

    a, b, c = lane(1), lane(1), lane(2)
    np.testing.assert_array_equal(a.mid, b.mid)
    assert not np.array_equal(a.mid, c.mid)
    clean = LaneSensor(road, SensorParams(), np.random.default_rng(0)).measure(0, lambda j: state)
    assert a.residual.min() > 5.0 * clean.residual.max()


def test_latency_reports_the_old_pose_and_dropout_holds_the_last() -> None:
    road = Road.from_net(S_CURVE_NET)
    poses = [_state_on(road, 100.0 + 1.25 * j) for j in range(10)]
    late = LaneSensor(road, SensorParams(latency_steps=3), np.random.default_rng(0))
    now = LaneSensor(road, SensorParams(), np.random.default_rng(0))
    np.testing.assert_allclose(
        late.measure(8, poses.__getitem__).mid, now.measure(5, poses.__getitem__).mid
    )
    drop = LaneSensor(road, SensorParams(dropout_probability=0.5), np.random.default_rng(3))
    first = drop.measure(0, poses.__getitem__)
    models = [drop.measure(k, poses.__getitem__) for k in range(1, 10)]
    held = [m for m in models if m.held]
    assert held and drop.dropouts == len(held)
    assert not first.held


@given(st.integers(0, 2**32 - 1))
def test_solve4_solves_what_lapack_solves(seed: int) -> None:
    """The camera's 4 x 4 normal equations in plain loops: LAPACK's answer to 1e-10
    (relative to the condition number of the system), on well and badly scaled systems."""
    from sim.world.sensor import solve4

    rng = np.random.default_rng(seed)
    V = rng.normal(size=(12, 4)) * rng.uniform(0.01, 10.0, 4)
    A, b = V.T @ V, rng.normal(size=(4, 1))
    want = np.linalg.solve(A, b)
    got = solve4(A, b).reshape(4, 1)
    scale = np.linalg.cond(A) * np.abs(want).max()
    assert np.abs(got - want).max() <= 1e-13 * scale
    assert np.abs(A @ got - b).max() <= 1e-10 * (np.abs(A).max() * np.abs(got).max() + 1.0)


@given(st.integers(0, 2**32 - 1), st.integers(8, 120), st.booleans())
def test_the_fit_is_weighted_least_squares(seed: int, n: int, shared: bool) -> None:
    """The camera's fit (its normal equations summed in one pass) gives what numpy's
    least squares gives for the weighted cubics, within the normal equations' condition
    number, and its RMS and worst residuals are the residuals of its own coefficients."""
    rng = np.random.default_rng(seed)
    reach = rng.uniform(20.0, 150.0)
    x = np.linspace(0.0, reach, n) + rng.uniform(-0.2, 0.2, (3, n)) * reach / n
    y = rng.normal(0.0, 2.0, (3, n)) + 1e-4 * x**2
    w = rng.uniform(0.05, 1.0, (1 if shared else 3, n))
    coef, rms, worst = fit_cubics(x, y, w, 150.0)
    largest = 0.0
    for r in range(3):
        wr = w[0 if shared else r]
        V = np.vander(x[r], 4, increasing=True)
        sw = np.sqrt(wr)[:, None]
        want = np.linalg.lstsq(V * sw, y[r] * sw[:, 0], rcond=None)[0]
        Vs = np.vander(x[r] / 150.0, 4, increasing=True)  # the fit's scaled unknowns
        cond = np.linalg.cond(Vs.T @ (Vs * wr[:, None]))
        fitted = V @ coef[r]
        tol = 1e-14 * cond * (1.0 + np.abs(y).max())
        np.testing.assert_allclose(fitted, V @ want, rtol=0, atol=tol)
        res = fitted - y[r]
        assert rms[r] == pytest.approx(np.sqrt(np.mean(res**2)), rel=1e-9, abs=1e-12)
        largest = max(largest, float(np.abs(res).max()))
    assert worst == pytest.approx(largest, rel=1e-9, abs=1e-12)


def test_a_measurement_made_at_once_is_the_lane_model_its_class_makes() -> None:
    from dataclasses import fields

    from planner.types import LaneModel

    c, rms = np.arange(4.0), np.ones(3)
    fast = LaneModel.measured(c, c + 1.0, c - 1.0, 120.0, rms, 7, None, None)
    slow = LaneModel(c, c + 1.0, c - 1.0, 120.0, rms, 7)
    for f in fields(LaneModel):
        np.testing.assert_array_equal(getattr(fast, f.name), getattr(slow, f.name))
    assert vars(fast).keys() == vars(slow).keys()

"""Known answers for each control law of controllers/laws.py, through the classes (the
per-step Python path), the compiled dispatcher and the plain-Python functions: a
circle, a straight line with an offset, a heading error, each with its tolerance.

The laws are written once and both loop paths call them, so the fast-against-Python
test (tests/sim/run/test_fast.py) cannot catch a changed law: these tests do (a 1 %
change of any gain moves every answer here by far more than its tolerance).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import laws
from controllers.lqr import LQR, LQRParams
from controllers.params import PurePursuitParams, StanleyParams
from controllers.pure_pursuit import PurePursuit
from controllers.stanley import Stanley
from planner.types import PlannedPath, VehicleState
from sim.config.world import VehicleParams

P = VehicleParams()
L = P.wheelbase


def _straight() -> PlannedPath:
    x = np.arange(-50.0, 500.0, 0.5)
    z = np.zeros_like(x)
    return PlannedPath.from_points(x, z, z, z)


def _circle(radius: float) -> PlannedPath:
    """A left circle through the origin heading +x, centred at (0, R), every 5 cm."""
    th = np.arange(-0.2, 1.5, 0.05 / radius)
    return PlannedPath.from_points(
        radius * np.sin(th), radius * (1.0 - np.cos(th)), th, np.full_like(th, 1.0 / radius)
    )


def _both(controller: object, state: VehicleState, path: PlannedPath) -> float:
    """The class's command (compiled), and the plain-Python law's: they must agree."""
    command = controller.steer(state, path, True)  # type: ignore[attr-defined]
    spec = controller.kernel()  # type: ignore[attr-defined]
    fresh = PlannedPath(path.s, path.x, path.y, path.heading, path.curvature)
    plain, _ = laws.steer_law(
        spec.kind, spec.array, state.x, state.y, state.yaw, state.v, state.vy,
        state.yaw_rate, state.steer, fresh.x, fresh.y, fresh.heading, fresh.curvature,
        fresh.spacing, 0, fresh.memo, fresh.memo_segment,
    )  # fmt: skip
    assert plain == pytest.approx(command, abs=1e-15)
    return float(command)


@pytest.mark.parametrize("v", [5.0, 25.0])
@pytest.mark.parametrize("offset", [-0.8, 0.3])
def test_pure_pursuit_on_a_straight_with_an_offset(v: float, offset: float) -> None:
    # target point (sqrt(ld^2 - e^2), -e) from the car: alpha = asin(-e / ld),
    # steer = atan(2 L sin(alpha) / ld) = atan(-2 L e / ld^2)
    p = PurePursuitParams()
    ld = max(p.min_lookahead, p.lookahead_gain * v)
    state = VehicleState(10.0, offset, 0.0, v, 0.0)
    expected = math.atan(-2.0 * L * offset / ld**2)
    assert _both(PurePursuit(p, wheelbase=L), state, _straight()) == pytest.approx(
        expected, rel=1e-12
    )


@pytest.mark.parametrize("radius", [60.0, 250.0])
def test_pure_pursuit_on_a_circle_steers_atan_l_over_r(radius: float) -> None:
    # on the circle, heading along it: the chord of length ld is seen at alpha =
    # asin(ld / 2R), so steer = atan(L / R) for any look-ahead (the polyline's chord
    # error: below 1e-6 rad at 5 cm sampling)
    state = VehicleState(0.0, 0.0, 0.0, 25.0, 0.0)
    got = _both(PurePursuit(wheelbase=L), state, _circle(radius))
    assert got == pytest.approx(math.atan(L / radius), abs=1e-6)


@pytest.mark.parametrize("offset", [-0.5, 0.2])
def test_stanley_on_a_straight_with_an_offset(offset: float) -> None:
    # heading 0, front axle at lateral `offset`: steer = atan2(-gain e, softening + v)
    p = StanleyParams()
    state = VehicleState(10.0, offset, 0.0, 20.0, 0.0)
    expected = math.atan2(-p.gain * offset, p.softening + 20.0)
    assert _both(Stanley(p, wheelbase=L), state, _straight()) == pytest.approx(expected, rel=1e-12)


def test_stanley_heading_error() -> None:
    # rear axle on the line, heading psi: the front axle is L sin(psi) to the left
    p, psi = StanleyParams(), 0.05
    state = VehicleState(10.0, 0.0, psi, 20.0, 0.0)
    expected = -psi + math.atan2(-p.gain * L * math.sin(psi), p.softening + 20.0)
    assert _both(Stanley(p, wheelbase=L), state, _straight()) == pytest.approx(expected, rel=1e-12)


def test_lqr_kinematic_is_feed_forward_minus_state_feedback() -> None:
    lqr = LQR(LQRParams(), P, "kinematic", 25.0, 0.05)
    _, _, g_ff, k_e, k_psi, k_steer = lqr.kernel().params
    straight = _straight()
    state = VehicleState(10.0, -0.4, 0.03, 25.0, 0.01)
    expected = -(k_e * -0.4 + k_psi * 0.03 + k_steer * 0.01)
    assert _both(lqr, state, straight) == pytest.approx(expected, rel=1e-12)
    # on a circle with no error, the steer held at the steady state L kappa: the
    # feed-forward makes the command equal that steer (g_ff = L (1 + k_steer))
    radius = 150.0
    assert g_ff == pytest.approx(L * (1.0 + k_steer), rel=1e-6)
    on = VehicleState(0.0, 0.0, 0.0, 25.0, L / radius)
    assert _both(lqr, on, _circle(radius)) == pytest.approx(L / radius, rel=1e-5)


def test_lqr_dynamic_uses_the_centre_of_gravity_errors() -> None:
    lqr = LQR(LQRParams(), P, "dynamic", 25.0, 0.05)
    dynamic, lr, _, *k = lqr.kernel().params
    assert dynamic == 1.0 and lr == pytest.approx(P.lr)
    # rear axle 0.3 m right of the line, heading 0.02, lateral speed and yaw rate
    vy, r, steer, psi = 0.1, 0.02, 0.005, 0.02
    state = VehicleState(10.0, -0.3, psi, 25.0, steer, vy, r)
    e1 = -0.3 + lr * math.sin(psi)  # the centre of gravity's offset
    e1_dot = vy + lr * r + 25.0 * psi
    expected = -(k[0] * e1 + k[1] * e1_dot + k[2] * psi + k[3] * r + k[4] * steer)
    assert _both(lqr, state, _straight()) == pytest.approx(expected, rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    v=st.floats(0.0, 40.0),
    v_set=st.floats(0.0, 40.0),
    gain=st.floats(0.01, 5.0),
    a_max=st.floats(0.1, 10.0),
)
def test_speed_law_is_proportional_and_saturates(
    v: float, v_set: float, gain: float, a_max: float
) -> None:
    a = laws.speed_law(v, v_set, 0.0, gain, a_max)
    assert abs(a) <= a_max
    if abs(gain * (v_set - v)) <= a_max:
        assert a == pytest.approx(gain * (v_set - v), rel=1e-15, abs=1e-15)
    else:
        assert a == math.copysign(a_max, v_set - v)
    assert laws.speed_law(20.0, 25.0, 0.0, 0.5, 2.0) == 2.0  # 2.5 m/s^2 asked, 2 allowed
    assert laws.speed_law(24.0, 25.0, 0.0, 0.5, 2.0) == 0.5
    # the feed-forward adds the set-point's own rate: on a braking ramp at the set-point
    assert laws.speed_law(25.0, 25.0, -1.5, 0.5, 2.0) == -1.5
    assert laws.speed_law(24.0, 25.0, -1.5, 0.5, 2.0) == -1.0
    assert laws.speed_law(30.0, 25.0, -1.5, 0.5, 2.0) == -2.0  # within +-max_accel


def test_wrap_is_the_one_angle_rule() -> None:
    from planner.kernels import wrap

    assert wrap(math.pi) == pytest.approx(-math.pi)
    assert wrap(-math.pi) == pytest.approx(-math.pi)
    assert wrap(7.0) == pytest.approx(7.0 - 2.0 * math.pi, abs=1e-15)
    assert wrap(0.25) == 0.25

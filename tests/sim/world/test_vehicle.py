"""Vehicle models: steady circles, the understeer gradient, limits, the stepper, and the
tyres' saturation and friction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.config.world import VehicleParams
from sim.world.vehicle import (
    DYNAMIC,
    DYNAMIC_KIND,
    GRAVITY,
    KINEMATIC,
    KINEMATIC_KIND,
    axle_capacity,
    dynamic_rates,
    grip_demand,
    kinematic_derivative,
    model_params,
    rk4_step,
    tyre_force,
)

P = VehicleParams()
LINEAR = VehicleParams(tyre="linear")  # the linear tyres' known answers


def _drive(model, state, steer, seconds, dt=0.05, accel=0.0, p=P):  # type: ignore[no-untyped-def]
    step = model.stepper(p)
    out = [state]
    for _ in range(round(seconds / dt)):
        state = step(state, (steer, accel), dt)
        out.append(state)
    return np.array(out)


def test_straight_2s_at_20mps_moves_40m() -> None:
    traj = _drive(KINEMATIC, (0.0, 0.0, 0.3, 20.0, 0.0), 0.0, 2.0)
    assert math.hypot(traj[-1, 0], traj[-1, 1]) == pytest.approx(40.0, abs=1e-9)


def test_kinematic_steady_state_circle_has_radius_l_over_tan_delta() -> None:
    delta = 0.05
    radius = P.wheelbase / math.tan(delta)
    traj = _drive(KINEMATIC, (0.0, 0.0, 0.0, 15.0, delta), delta, 30.0)
    # started on the circle centred at (0, R): every rear-axle position stays on it
    r = np.hypot(traj[:, 0], traj[:, 1] - radius)
    assert np.abs(r - radius).max() < 1e-6 * radius


def test_fused_kinematic_step_is_rk4_of_the_derivative() -> None:
    fused = KINEMATIC.stepper(P)
    x = (1.0, -2.0, 0.7, 24.0, 0.02)
    for u in ((0.1, 0.5), (-0.3, -1.0), (0.021, 0.0)):
        a = fused(x, u, 0.05)
        b = rk4_step(kinematic_derivative, 0.0, x, u, P, 0.05)
        assert a == pytest.approx(b, abs=1e-13)


def test_steering_angle_and_rate_limits() -> None:
    traj = _drive(KINEMATIC, (0.0, 0.0, 0.0, 10.0, 0.0), 2.0, 3.0)
    rate = np.diff(traj[:, -1]) / 0.05
    assert rate.max() <= P.max_steer_rate + 1e-9
    assert traj[:, -1].max() <= P.max_steer + 1e-9
    assert traj[-1, -1] == pytest.approx(P.max_steer, abs=1e-6)


@pytest.mark.parametrize("speed", [15.0, 25.0, 35.0])
def test_dynamic_model_understeer_gradient(speed: float) -> None:
    delta = 0.01
    traj = _drive(DYNAMIC, (0.0, 0.0, 0.0, speed, 0.0, 0.0, delta), delta, 20.0, p=LINEAR)
    r = traj[-1, 5]
    assert abs(traj[-1, 5] - traj[-40, 5]) < 1e-9  # steady
    radius = speed / r
    a_y = speed * r
    measured = (delta - P.wheelbase / radius) / a_y
    assert measured == pytest.approx(P.understeer_gradient, rel=1e-3)
    # 1.8 deg/g: a front-heavy family car
    assert math.degrees(P.understeer_gradient) * 9.81 == pytest.approx(1.83, abs=0.05)


def test_dynamic_model_tends_to_the_kinematic_one_at_low_speed() -> None:
    # steady yaw rate ratio dynamic/kinematic = L / (L + K v^2): 0.971 at 5 m/s
    delta = 0.02
    kin = _drive(KINEMATIC, (0.0, 0.0, 0.0, 5.0, delta), delta, 20.0)
    dyn = _drive(DYNAMIC, (0.0, 0.0, 0.0, 5.0, 0.0, 0.0, delta), delta, 20.0, p=LINEAR)
    yaw_rate_kin = (kin[-1, 2] - kin[-2, 2]) / 0.05
    ratio = P.wheelbase / (P.wheelbase + P.understeer_gradient * 5.0**2)
    assert dyn[-1, 5] / yaw_rate_kin == pytest.approx(ratio, rel=1e-3)
    assert ratio > 0.96


@pytest.mark.parametrize("model", [KINEMATIC, DYNAMIC], ids=lambda m: m.name)
def test_step_steer_follows_the_first_order_lag(model) -> None:  # type: ignore[no-untyped-def]
    # a small step (below the rate limit): steer(t) = delta (1 - exp(-t / tau)). RK4 on
    # the linear lag multiplies the error by R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 a step
    # (z = -dt / tau): steer_n = delta (1 - R^n) exactly, within 1.5 % of the continuous
    delta, tau, dt = 0.01, P.steer_time_constant, 0.05
    state = model.initial_state(0.0, 0.0, 0.0, 20.0, 0.0)
    traj = _drive(model, state, delta, 1.0, dt=dt)
    n = np.arange(traj.shape[0])
    z = -dt / tau
    growth = 1.0 + z + z * z / 2.0 + z**3 / 6.0 + z**4 / 24.0
    assert delta / tau < P.max_steer_rate  # the lag, not the rate limit
    np.testing.assert_allclose(traj[:, -1], delta * (1.0 - growth**n), rtol=1e-12, atol=1e-15)
    continuous = delta * (1.0 - np.exp(-n * dt / tau))
    np.testing.assert_allclose(traj[:, -1], continuous, atol=0.015 * delta)


def test_compiled_steps_are_rk4_of_the_derivatives() -> None:
    """The fused steps the loop runs against the generic RK4 of each model's derivative."""
    from sim.world.vehicle import dynamic_derivative

    for model, deriv, x in (
        (KINEMATIC, kinematic_derivative, (1.0, -2.0, 0.7, 24.0, 0.02)),
        (DYNAMIC, dynamic_derivative, (1.0, -2.0, 0.7, 24.0, 0.1, 0.05, 0.02)),
    ):
        step = model.stepper(P)
        for u in ((0.1, 0.5), (-0.3, -1.0), (0.021, 0.0)):
            assert step(x, u, 0.05) == pytest.approx(rk4_step(deriv, 0.0, x, u, P, 0.05), abs=1e-12)


def test_a_model_of_your_own_has_no_compiled_step() -> None:
    from sim.world.vehicle import VehicleModel

    mine = VehicleModel("mine", kinematic_derivative, KINEMATIC.fields)
    assert mine.kernel(P) is None and KINEMATIC.kernel(P) is not None
    x = (0.0, 0.0, 0.0, 20.0, 0.0)
    assert mine.stepper(P)(x, (0.0, 0.0), 0.1)[0] == pytest.approx(2.0, abs=1e-12)


# --- tyres and friction -----------------------------------------------------------


def test_fiala_known_answers() -> None:
    c, cap = 1.2e5, 9000.0
    alpha_sl = 3.0 * cap / c  # the slip angle where the whole contact patch slides
    assert tyre_force(0.5 * alpha_sl, c, cap, True) == pytest.approx(cap * (1 - 0.5**3), rel=1e-12)
    assert tyre_force(alpha_sl, c, cap, True) == pytest.approx(cap, rel=1e-12)
    assert tyre_force(3.0 * alpha_sl, c, cap, True) == cap
    assert tyre_force(-0.3, c, cap, True) == -cap
    # the linear tyre at small slip: F = C alpha (1 - theta + theta^2 / 3)
    a = 1e-4
    theta = c * a / (3 * cap)
    expected = c * a * (1 - theta + theta**2 / 3)
    assert tyre_force(a, c, cap, True) == pytest.approx(expected, rel=1e-12)
    assert tyre_force(a, c, cap, False) == c * a


@given(st.floats(-0.5, 0.5), st.floats(1e4, 5e5), st.floats(100.0, 2e4), st.floats(1e-6, 0.1))
def test_fiala_is_odd_monotone_bounded_and_under_the_linear_tyre(
    alpha: float, c: float, cap: float, step: float
) -> None:
    f = tyre_force(alpha, c, cap, True)
    assert tyre_force(-alpha, c, cap, True) == -f
    assert abs(f) <= cap * (1 + 1e-12)
    # (+1e-300 N: at a subnormal slip angle the rounding is absolute, not relative)
    assert abs(f) <= c * abs(alpha) * (1 + 1e-12) + 1e-300
    assert tyre_force(alpha + step, c, cap, True) >= f - 1e-9 * cap


def test_friction_circle_leaves_less_for_cornering_when_braking() -> None:
    veh = model_params(P)
    fz_front = P.mass * GRAVITY * P.lr / P.wheelbase
    front, rear = axle_capacity(0.0, veh)
    assert front == pytest.approx(fz_front, rel=1e-12)  # mu = 1
    assert front + rear == pytest.approx(P.mass * GRAVITY, rel=1e-12)
    braking, _ = axle_capacity(-0.6 * GRAVITY, veh)
    assert braking == pytest.approx(0.8 * fz_front, rel=1e-12)  # sqrt(1 - 0.6^2)
    assert axle_capacity(-1.2 * GRAVITY, veh) == (0.0, 0.0)
    wet = model_params(VehicleParams(friction=0.5))
    assert axle_capacity(0.0, wet)[0] == pytest.approx(0.5 * fz_front, rel=1e-12)


@pytest.mark.parametrize("mu", [1.0, 0.5, 0.3])
def test_the_fiala_car_corners_at_most_at_mu_g(mu: float) -> None:
    """A slow steering ramp at 20 m/s: the linear tyres' car pulls ``v^2 delta / (L + K
    v^2)`` without end; the Fiala car's lateral acceleration (the tyre forces over the
    mass, ``vy' + vx r``) levels at mu g and never exceeds it."""
    p = VehicleParams(friction=mu)
    lin = VehicleParams(friction=mu, tyre="linear")
    veh, veh_lin = model_params(p), model_params(lin)
    step, step_lin = DYNAMIC.stepper(p), DYNAMIC.stepper(lin)
    x = x_lin = (0.0, 0.0, 0.0, 20.0, 0.0, 0.0, 0.0)
    peak = peak_lin = 0.0
    for k in range(1200):  # 60 s, the command ramping to 0.3 rad
        command = min(0.3, 0.005 * k * 0.05)
        a_y = dynamic_rates(x, command, 0.0, veh)[4] + x[3] * x[5]
        a_lin = dynamic_rates(x_lin, command, 0.0, veh_lin)[4] + x_lin[3] * x_lin[5]
        peak, peak_lin = max(peak, abs(a_y)), max(peak_lin, abs(a_lin))
        x, x_lin = step(x, (command, 0.0), 0.05), step_lin(x_lin, (command, 0.0), 0.05)
    assert peak <= mu * GRAVITY * (1 + 1e-9)
    assert peak >= mu * GRAVITY * 0.95
    assert peak_lin > 3.0 * mu * GRAVITY  # the linear tyre never lets go


def test_grip_demand_known_answers() -> None:
    veh = model_params(P)
    v = 20.0
    steer = math.atan(GRAVITY * P.wheelbase / v**2)  # v^2 tan(steer) / L = g
    at_g = grip_demand(KINEMATIC_KIND, (0, 0, 0, v, steer), 0.0, veh)
    assert at_g == pytest.approx(1.0, rel=1e-12)
    demand = grip_demand(KINEMATIC_KIND, (0, 0, 0, v, steer), 0.75 * GRAVITY, veh)
    assert demand == pytest.approx(1.25, rel=1e-12)  # hypot(1, 0.75)
    wet = model_params(VehicleParams(friction=0.5))
    assert grip_demand(KINEMATIC_KIND, (0, 0, 0, v, steer), 0.0, wet) == pytest.approx(2.0)
    # the dynamic model: the front axle at Fiala's full-slide angle 3 mu Fz / C
    fz_front = P.mass * GRAVITY * P.lr / P.wheelbase
    alpha_sl = 3.0 * fz_front / P.cornering_stiffness_front
    x = (0, 0, 0, v, 0.0, 0.0, alpha_sl)  # no body slip, no yaw: alpha_f = steer
    assert grip_demand(DYNAMIC_KIND, x, 0.0, veh) == pytest.approx(1.0, rel=1e-12)
    assert grip_demand(DYNAMIC_KIND, x, 0.0, model_params(LINEAR)) == pytest.approx(3.0, rel=1e-12)


def test_friction_outside_its_range_is_refused() -> None:
    from pydantic import ValidationError

    for bad in (0.0, -0.1, 2.5):
        with pytest.raises(ValidationError, match="friction"):
            VehicleParams(friction=bad)


def _cg_track_accel(states: np.ndarray, dt: float, p: VehicleParams = P) -> np.ndarray:
    """The centre of gravity's acceleration normal to its velocity from its track alone:
    the CG is ``lr`` ahead of the rear axle; its velocity and acceleration by central
    differences of the positions."""
    x = states[:, 0] + p.lr * np.cos(states[:, 2])
    y = states[:, 1] + p.lr * np.sin(states[:, 2])
    vx, vy = np.gradient(x, dt), np.gradient(y, dt)
    ax, ay = np.gradient(vx, dt), np.gradient(vy, dt)
    return (vx * ay - vy * ax) / np.hypot(vx, vy)


def test_the_body_lateral_acceleration_on_a_steady_circle_is_v_squared_over_r() -> None:
    dt = 0.01
    states = _drive(DYNAMIC, (0.0, 0.0, 0.0, 20.0, 0.0, 0.0, 0.0), 0.03, 30.0, dt=dt)
    a = DYNAMIC.lateral_accel(states, dt)
    assert a is not None
    late = states[-500:]  # the last 5 s: steady
    v = np.hypot(late[:, 3], late[:, 4])
    x = late[:, 0] + P.lr * np.cos(late[:, 2])
    y = late[:, 1] + P.lr * np.sin(late[:, 2])
    # the circle through the CG's track: its radius from three far-apart points
    (x1, y1), (x2, y2), (x3, y3) = (x[0], y[0]), (x[200], y[200]), (x[400], y[400])
    d = 2.0 * (x1 * (y2 - y3) + x2 * (y3 - y1) + x3 * (y1 - y2))
    q1, q2, q3 = x1**2 + y1**2, x2**2 + y2**2, x3**2 + y3**2
    ux = (q1 * (y2 - y3) + q2 * (y3 - y1) + q3 * (y1 - y2)) / d
    uy = (q1 * (x3 - x2) + q2 * (x1 - x3) + q3 * (x2 - x1)) / d
    radius = math.hypot(x1 - ux, y1 - uy)
    np.testing.assert_allclose(a[-500:], v * v / radius, rtol=1e-3)
    # ... and it is the track's own normal acceleration, in the turn and in between
    np.testing.assert_allclose(a[2:-2], _cg_track_accel(states, dt)[2:-2], atol=5e-3)


def test_in_a_slide_the_body_lateral_acceleration_stays_within_the_grip() -> None:
    """0.3 rad at 25 m/s with Fiala tyres at mu = 1: the car slides; ``v r`` reports far
    more than any tyre gives, the body's own acceleration is the tyres' (within mu g) and
    the longitudinal part the model holds its ``vx`` with (``vx' - vy r``: it has no
    longitudinal tyre force, ``vx`` follows the speed law)."""
    dt = 0.01
    states = _drive(DYNAMIC, (0.0, 0.0, 0.0, 25.0, 0.0, 0.0, 0.0), 0.3, 4.0, dt=dt)
    a = DYNAMIC.lateral_accel(states, dt)
    assert a is not None
    vx, vy, r = states[:, 3], states[:, 4], states[:, 5]
    along = np.gradient(vx, dt) - vy * r  # the body's longitudinal acceleration
    assert np.all(np.abs(a) <= GRAVITY * 1.02 + np.abs(along))  # 2 %: differences of beta
    vr = states[:, 3] * states[:, 5]
    assert np.abs(vr).max() > 1.2 * GRAVITY  # the yaw rate is no longer v / R
    np.testing.assert_allclose(a[2:-2], _cg_track_accel(states, dt)[2:-2], atol=0.05)


def test_on_the_kinematic_model_v_r_is_the_lateral_acceleration() -> None:
    states = _drive(KINEMATIC, (0.0, 0.0, 0.0, 20.0, 0.0), 0.03, 10.0)
    assert KINEMATIC.lateral_accel(states, 0.05) is None  # v r, exact at the rear axle

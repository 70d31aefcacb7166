"""Vehicle models: steady circles, the understeer gradient, limits and the stepper."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.config.world import VehicleParams
from sim.world.vehicle import DYNAMIC, KINEMATIC, kinematic_derivative, rk4_step

P = VehicleParams()


def _drive(model, state, steer, seconds, dt=0.05, accel=0.0):  # type: ignore[no-untyped-def]
    step = model.stepper(P)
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
    traj = _drive(DYNAMIC, (0.0, 0.0, 0.0, speed, 0.0, 0.0, delta), delta, 20.0)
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
    dyn = _drive(DYNAMIC, (0.0, 0.0, 0.0, 5.0, 0.0, 0.0, delta), delta, 20.0)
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
            assert step(x, u, 0.05) == pytest.approx(
                rk4_step(deriv, 0.0, x, u, P, 0.05), abs=1e-12
            )


def test_a_model_of_your_own_has_no_compiled_step() -> None:
    from sim.world.vehicle import VehicleModel

    mine = VehicleModel("mine", kinematic_derivative, KINEMATIC.fields)
    assert mine.kernel(P) is None and KINEMATIC.kernel(P) is not None
    x = (0.0, 0.0, 0.0, 20.0, 0.0)
    assert mine.stepper(P)(x, (0.0, 0.0), 0.1)[0] == pytest.approx(2.0, abs=1e-12)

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

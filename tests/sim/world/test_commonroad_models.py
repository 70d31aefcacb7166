"""The dynamic bicycle against an independent implementation: commonroad-vehicle-models (TUM).

Both cars are CommonRoad's vehicle 2 (BMW 320i) without load transfer (``h_s = 0``; ours
has none). CommonRoad's tyres are load-proportional: an axle's cornering stiffness is
``-p_ky1 Fz`` and its peak ``p_dy1 Fz``, so ours get the same stiffness per axle and
``friction = p_dy1``.

- Against the linear single-track model (``vehicle_dynamics_st``) our ``tyre = "linear"``
  is the same equation set: steady yaw rate and sideslip to 1e-4, the step steer to
  1 % of the steady yaw rate (our steering is held over each 1 ms step; theirs ramps).
- Against the single-track drift model (``vehicle_dynamics_std``: Pacejka's magic formula,
  combined slip, wheel spin) our Fiala tyres give the steady yaw rate within 0.5 %, the
  step steer within 5 % of it, the largest lateral acceleration of a slow steering ramp
  within 2 %; the sideslip within 0.4 deg up to 3/4 of the grip (a brush model's curve
  bends earlier than a magic formula of the same stiffness and peak).

CommonRoad's drift model has no drive for a zero acceleration input and its tyres' drag
slows it in a curve (ours holds ``vx``), so a speed controller holds its speed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from vehiclemodels.init_std import init_std
from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
from vehiclemodels.vehicle_dynamics_ks import vehicle_dynamics_ks
from vehiclemodels.vehicle_dynamics_st import vehicle_dynamics_st
from vehiclemodels.vehicle_dynamics_std import vehicle_dynamics_std

from sim.config.world import VehicleParams
from sim.world.vehicle import DYNAMIC, GRAVITY, KINEMATIC, dynamic_rates, model_params

CR = parameters_vehicle2()
CR.h_s = 0.0
L = CR.a + CR.b
SPEED = 20.0  # [m/s]
RATE = 0.3  # [rad/s] the step steer's ramp (CommonRoad's limit is 0.4)
DT = 1e-3  # [s] our steps


def _ours(tyre: str) -> VehicleParams:
    fz_front, fz_rear = CR.m * GRAVITY * CR.b / L, CR.m * GRAVITY * CR.a / L
    return VehicleParams(
        wheelbase=L, lf=CR.a, mass=CR.m, yaw_inertia=CR.I_z,
        cornering_stiffness_front=-CR.tire.p_ky1 * fz_front,
        cornering_stiffness_rear=-CR.tire.p_ky1 * fz_rear,
        friction=CR.tire.p_dy1, tyre=tyre, max_steer=1.0, max_steer_rate=10.0,
        length=CR.l, width=CR.w, rear_overhang=0.9,
    )  # fmt: skip


def _commonroad(model: Callable[..., Any], rate: float, steer: float, seconds: float) -> Any:
    """CommonRoad's car steered at ``rate`` up to ``steer``, its speed held, integrated by
    scipy (an integrator not ours either)."""
    x0 = [0.0, 0.0, 0.0, SPEED, 0.0, 0.0, 0.0]
    if model is vehicle_dynamics_std:
        x0 = init_std(x0, CR)

    def rhs(t: float, x: Any) -> Any:
        steering = rate if x[2] < steer - 1e-12 else 0.0
        return model(list(x), [steering, 5.0 * (SPEED - x[3])], CR)

    return solve_ivp(
        rhs, (0.0, seconds), x0, max_step=5e-3, rtol=1e-9, atol=1e-9, dense_output=True
    )


def _ours_run(tyre: str, rate: float, steer: float, seconds: float) -> np.ndarray:
    """Our car on the same road-wheel angle ramp (held over each step): rows of time, yaw
    rate, sideslip at the centre of gravity and lateral acceleration (the tyre forces)."""
    p = _ours(tyre)
    step, veh = DYNAMIC.stepper(p), model_params(p)
    x: tuple[float, ...] = (0.0, 0.0, 0.0, SPEED, 0.0, 0.0, 0.0)
    rows = []
    for k in range(round(seconds / DT) + 1):
        delta = min(rate * k * DT, steer)
        x = (*x[:6], delta)
        a_y = dynamic_rates(x, delta, 0.0, veh)[4] + x[3] * x[5]
        rows.append((k * DT, x[5], math.atan2(x[4], x[3]), a_y))
        x = step(x, (delta, 0.0), DT)
    return np.array(rows)


@pytest.mark.parametrize("steer", [0.01, 0.03, 0.05])
def test_linear_tyres_match_the_single_track_model(steer: float) -> None:
    theirs = _commonroad(vehicle_dynamics_st, RATE, steer, 6.0)
    ours = _ours_run("linear", RATE, steer, 6.0)
    y = theirs.sol(ours[:, 0])
    steady = y[5, -1]
    assert ours[-1, 1] == pytest.approx(steady, rel=1e-4)
    assert ours[-1, 2] == pytest.approx(y[6, -1], rel=1e-3)  # the sideslip
    assert np.abs(ours[:, 1] - y[5]).max() < 0.01 * steady


@pytest.mark.parametrize(("steer", "sideslip_tol"), [(0.01, 0.001), (0.03, 0.004), (0.05, 0.007)])
def test_fiala_tyres_match_the_drift_model_with_pacejka_tyres(
    steer: float, sideslip_tol: float
) -> None:
    theirs = _commonroad(vehicle_dynamics_std, RATE, steer, 6.0)
    ours = _ours_run("fiala", RATE, steer, 6.0)
    y = theirs.sol(ours[:, 0])
    steady = y[5, -1]
    assert ours[-1, 1] == pytest.approx(steady, rel=5e-3)
    assert np.abs(ours[:, 1] - y[5]).max() < 0.05 * steady
    assert abs(ours[-1, 2] - y[6, -1]) < sideslip_tol  # [rad]; 0.007 rad = 0.4 deg


@pytest.mark.slow  # 10 s of their drift model through solve_ivp at 1e-9
def test_both_cars_corner_at_the_tyres_peak_and_no_more() -> None:
    """A slow steering ramp (0.02 rad/s to 0.2 rad): the largest lateral acceleration."""
    ours = _ours_run("fiala", 0.02, 0.2, 10.0)
    theirs = _commonroad(vehicle_dynamics_std, 0.02, 0.2, 10.0)
    grip = CR.tire.p_dy1 * GRAVITY
    ay_theirs = []
    for x in theirs.sol(ours[::20, 0]).T:
        rates = vehicle_dynamics_std(list(x), [0.0, 0.0], CR)
        ay_theirs.append(x[3] * (x[5] + rates[6]))
    peak_ours, peak_theirs = np.abs(ours[:, 3]).max(), max(abs(a) for a in ay_theirs)
    assert peak_ours <= grip * (1 + 1e-9)
    assert peak_ours == pytest.approx(peak_theirs, rel=0.02)
    assert peak_theirs == pytest.approx(grip, rel=0.02)


def test_the_kinematic_model_matches_commonroads_kinematic_single_track() -> None:
    """Both at the rear axle: the same circle from the same steering."""
    p = _ours("linear")
    step = KINEMATIC.stepper(p)
    steer = 0.05
    x: tuple[float, ...] = (0.0, 0.0, 0.0, SPEED, steer)
    for _ in range(round(5.0 / DT)):
        x = step(x, (steer, 0.0), DT)
    theirs = solve_ivp(
        lambda t, s: vehicle_dynamics_ks(list(s), [0.0, 0.0], CR),
        (0.0, 5.0), [0.0, 0.0, steer, SPEED, 0.0], rtol=1e-10, atol=1e-10,
    )  # fmt: skip
    sx, sy, _, _, yaw = theirs.y[:, -1]
    assert (x[0], x[1], x[2]) == pytest.approx((sx, sy, yaw), abs=1e-6)

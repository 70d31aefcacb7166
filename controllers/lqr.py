"""LQR on the linear lateral-error model, gains from python-control once per run.

The error model is the kinematic bicycle linearised about the path at speed ``v``,
with the first-order steering lag of the car as a third state::

    e'      = v * e_psi                          (lateral error of the rear axle, left +)
    e_psi'  = v / L * steer_fb                   (heading error)
    steer_fb' = (u - steer_fb) / tau             (road-wheel angle lag)

discretised at the loop's step (zero-order hold) and solved with ``control.dlqr``. The
command is a curvature feed-forward plus the state feedback:
``u = atan(L kappa) + K_us v^2 kappa - K x`` with ``kappa`` the path curvature at the rear
axle and ``K_us`` the car's understeer gradient (zero for the kinematic model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from controllers.base import wrap
from planner.types import PlannedPath, VehicleState


@dataclass(frozen=True)
class LQRParams:
    """Parameters of the LQR controller (weights as inverse squared acceptable values)."""

    max_lateral_error: float = 0.05  # [m] Q weight 1/e^2
    max_heading_error: float = 0.02  # [rad]
    max_steer: float = 0.02  # [rad] R weight 1/u^2
    wheelbase: float = 2.686  # [m]
    steer_time_constant: float = 0.05  # [s]
    understeer_gradient: float = 0.0  # [rad per m/s^2]


def lqr_gain(params: LQRParams, speed: float, dt: float) -> np.ndarray:
    """State-feedback gain ``K`` (1x3) of the discretised error model at ``speed``."""
    v, L, tau = max(speed, 1.0), params.wheelbase, params.steer_time_constant
    A = np.array([[0.0, v, 0.0], [0.0, 0.0, v / L], [0.0, 0.0, -1.0 / tau]])
    B = np.array([[0.0], [0.0], [1.0 / tau]])
    sys_d = control.sample_system(control.ss(A, B, np.eye(3), np.zeros((3, 1))), dt)
    Q = np.diag([params.max_lateral_error**-2, params.max_heading_error**-2, 0.0])
    R = np.array([[params.max_steer**-2]])
    K, _, _ = control.dlqr(sys_d.A, sys_d.B, Q, R)
    return np.asarray(K, dtype=float)


class LQR:
    """LQR steering with curvature feed-forward; gains computed once, at construction."""

    def __init__(self, params: LQRParams, speed: float, dt: float) -> None:
        self.params = params
        k = lqr_gain(params, speed, dt)[0]
        self._k = (float(k[0]), float(k[1]), float(k[2]))
        self._hint = 0

    def reset(self) -> None:
        """Forget the search hint."""
        self._hint = 0

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        """Steering command [rad]."""
        p = self.params
        if replanned:
            self._hint = 0
        i, t, d = path.locate(state.x, state.y, self._hint)
        self._hint = i
        h0, h1 = float(path.heading[i]), float(path.heading[i + 1])
        e_psi = wrap(state.yaw - (h0 + t * wrap(h1 - h0)))
        kappa = float(path.curvature[i]) + t * float(path.curvature[i + 1] - path.curvature[i])
        ff = math.atan(p.wheelbase * kappa) + p.understeer_gradient * state.v**2 * kappa
        k_e, k_psi, k_steer = self._k
        return ff - (k_e * d + k_psi * e_psi + k_steer * (state.steer - ff))

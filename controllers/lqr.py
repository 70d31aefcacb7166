"""LQR on the linear lateral-error model, gains from python-control once per run.

Two error models, matching the two vehicle models (states in brackets, inputs the
steering command ``u`` through the car's first-order steering lag ``tau``):

- **kinematic** ``[e, e_psi, steer]``: ``e`` the rear axle's lateral error (left +),
  ``e' = v e_psi``, ``e_psi' = v / L * steer - v * kappa``;
- **dynamic** ``[e1, e1', e2, e2', steer]``: Rajamani's error model of the linear
  bicycle (Vehicle Dynamics and Control, 2nd ed., Eq. 2.45), ``e1`` the centre of
  gravity's lateral error, ``e2`` the heading error, axle cornering stiffnesses ``Cf``,
  ``Cr``; the road's yaw rate ``v * kappa`` is the disturbance.

The continuous model is discretised at the loop's step (zero-order hold,
``control.sample_system``) and ``control.dlqr`` gives ``K``. The command is
``u = g_ff * kappa - K x``, where the feed-forward gain ``g_ff`` is the one that makes the
lateral error's steady state zero on a circle (solved from the continuous closed loop),
``kappa`` the path curvature at the car.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import control
import numpy as np

from controllers.base import PathTracker, path_heading, wrap
from planner.types import PlannedPath, VehicleState


@dataclass(frozen=True)
class LQRParams:
    """Weights (as inverse squares of acceptable values) and the car's model."""

    max_lateral_error: float = 0.2  # [m]
    max_heading_error: float = 0.05  # [rad]
    max_steer: float = 0.02  # [rad]
    model: Literal["kinematic", "dynamic"] = "kinematic"
    wheelbase: float = 2.686  # [m]
    lf: float = 1.0  # [m]
    mass: float = 1519.0  # [kg]
    yaw_inertia: float = 1818.0  # [kg m^2]
    cornering_stiffness_front: float = 1.2e5  # [N/rad] per axle
    cornering_stiffness_rear: float = 1.2e5  # [N/rad] per axle
    steer_time_constant: float = 0.05  # [s]


def error_model(p: LQRParams, speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, E)`` of ``x' = A x + B u + E kappa`` at ``speed``."""
    v, tau = max(speed, 1.0), p.steer_time_constant
    if p.model == "kinematic":
        A = np.array([[0.0, v, 0.0], [0.0, 0.0, v / p.wheelbase], [0.0, 0.0, -1.0 / tau]])
        B = np.array([[0.0], [0.0], [1.0 / tau]])
        E = np.array([[0.0], [-v], [0.0]])
        return A, B, E
    m, iz, lf = p.mass, p.yaw_inertia, p.lf
    lr = p.wheelbase - lf
    cf, cr = p.cornering_stiffness_front, p.cornering_stiffness_rear
    A = np.zeros((5, 5))
    A[0, 1] = 1.0
    A[1, 1] = -(cf + cr) / (m * v)
    A[1, 2] = (cf + cr) / m
    A[1, 3] = (-cf * lf + cr * lr) / (m * v)
    A[1, 4] = cf / m
    A[2, 3] = 1.0
    A[3, 1] = -(cf * lf - cr * lr) / (iz * v)
    A[3, 2] = (cf * lf - cr * lr) / iz
    A[3, 3] = -(cf * lf * lf + cr * lr * lr) / (iz * v)
    A[3, 4] = cf * lf / iz
    A[4, 4] = -1.0 / tau
    B = np.zeros((5, 1))
    B[4, 0] = 1.0 / tau
    E = np.zeros((5, 1))  # times kappa: the desired yaw rate is v * kappa
    E[1, 0] = ((-cf * lf + cr * lr) / (m * v) - v) * v
    E[3, 0] = -(cf * lf * lf + cr * lr * lr) / (iz * v) * v
    return A, B, E


def lqr_design(p: LQRParams, speed: float, dt: float) -> tuple[np.ndarray, float]:
    """The gain ``K`` (1 x n) and the feed-forward gain ``g_ff`` [rad per 1/m]."""
    A, B, E = error_model(p, speed)
    n = A.shape[0]
    sys_d = control.sample_system(control.ss(A, B, np.eye(n), np.zeros((n, 1))), dt)
    q = np.zeros(n)
    q[0] = p.max_lateral_error**-2
    q[1 if p.model == "kinematic" else 2] = p.max_heading_error**-2
    K, _, _ = control.dlqr(sys_d.A, sys_d.B, np.diag(q), np.array([[p.max_steer**-2]]))
    K = np.asarray(K, dtype=float)
    # Steady state on a circle: 0 = (A - B K) x + B g kappa + E kappa, with x[0] = 0.
    closed = np.linalg.inv(A - B @ K)
    g_ff = float(-(closed @ E)[0, 0] / (closed @ B)[0, 0])
    return K, g_ff


class LQR(PathTracker):
    """LQR steering with feed-forward; gains computed once, at construction."""

    def __init__(self, params: LQRParams, speed: float, dt: float) -> None:
        super().__init__()
        self.params = params
        K, self._g_ff = lqr_design(params, speed, dt)
        self._k = [float(v) for v in K[0]]

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        """Steering command [rad]."""
        p = self.params
        c, s = math.cos(state.yaw), math.sin(state.yaw)
        lr = p.wheelbase - p.lf
        dynamic = p.model == "dynamic"
        # the error model's reference point: rear axle (kinematic) or centre of gravity
        rx, ry = (state.x + lr * c, state.y + lr * s) if dynamic else (state.x, state.y)
        i, t, d = self._locate(path, rx, ry, replanned)
        e_psi = wrap(state.yaw - path_heading(path, i, t))
        kappa = float(path.curvature[i]) + t * float(path.curvature[i + 1] - path.curvature[i])
        k = self._k
        if dynamic:
            vy_cg = state.vy + lr * state.yaw_rate
            e_dot = vy_cg + state.v * e_psi
            e_psi_dot = state.yaw_rate - state.v * kappa
            fb = k[0] * d + k[1] * e_dot + k[2] * e_psi + k[3] * e_psi_dot + k[4] * state.steer
        else:
            fb = k[0] * d + k[1] * e_psi + k[2] * state.steer
        return self._g_ff * kappa - fb

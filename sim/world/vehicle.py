"""Bicycle vehicle models as pure ``derivative(t, x, u, params)`` functions, and a stepper.

Both models put the vehicle's position at the centre of the rear axle (the planners'
vehicle-frame origin). Inputs ``u = (steer_command, acceleration)`` [rad, m/s^2]; the
road-wheel angle follows its command as a first-order lag with time constant
``steer_time_constant``, limited in angle and rate.

- **Kinematic bicycle** (default): ``x = (x, y, yaw, v, steer)``; no slip,
  ``yaw_rate = v tan(steer) / L``.
- **Linear dynamic bicycle**: ``x = (x, y, yaw, vx, vy, r, steer)`` with ``vy`` the
  lateral speed of the centre of gravity and ``r`` the yaw rate; linear tyres
  ``F = C * alpha`` per axle. Its understeer gradient is
  ``K = m (lr / Cf - lf / Cr) / L`` [rad per m/s^2].

Defaults are the paper's test car, a Skoda Octavia Mk3 (``shared/reference``): published
length 4.659 m, width 1.814 m, wheelbase 2.686 m; the authors' mass 1519 kg and yaw
inertia 1818 kg m^2 and front axle 1.0 m ahead of the centre of gravity (so lr = 1.686 m
on the published wheelbase, 63 % of the weight on the front axle). The authors' code
gives the cornering stiffness as "8600" without a unit; read as N/rad it makes a car
that needs 13 deg of slip for 2 m/s^2, read as N/deg it is three times a typical axle.
We use 1.2e5 N/rad per axle, which gives 1.8 deg/g of understeer, typical of a
front-heavy family car. The overhangs are taken equal (0.9865 m).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.types import VehicleState
from sim.config.world import VehicleParams

State = tuple[float, ...]
Input = tuple[float, float]
Derivative = Callable[[float, State, Input, "VehicleParams"], State]


def _steer_rate(steer: float, command: float, p: VehicleParams) -> float:
    target = min(max(command, -p.max_steer), p.max_steer)
    rate = (target - steer) / p.steer_time_constant
    return min(max(rate, -p.max_steer_rate), p.max_steer_rate)


def kinematic_derivative(t: float, x: State, u: Input, p: VehicleParams) -> State:
    """Kinematic bicycle at the rear axle: ``(x, y, yaw, v, steer)``."""
    _, _, yaw, v, steer = x
    return (
        v * math.cos(yaw),
        v * math.sin(yaw),
        v * math.tan(steer) / p.wheelbase,
        u[1],
        _steer_rate(steer, u[0], p),
    )


def dynamic_derivative(t: float, x: State, u: Input, p: VehicleParams) -> State:
    """Linear dynamic bicycle: ``(x, y, yaw, vx, vy, r, steer)``, position at the rear axle."""
    _, _, yaw, vx, vy, r, steer = x
    vx_safe = max(vx, 1.0)  # linear tyres are undefined at standstill
    alpha_f = steer - (vy + p.lf * r) / vx_safe
    alpha_r = -(vy - p.lr * r) / vx_safe
    fyf = p.cornering_stiffness_front * alpha_f
    fyr = p.cornering_stiffness_rear * alpha_r
    v_rear = vy - p.lr * r  # lateral speed of the rear axle
    c, s = math.cos(yaw), math.sin(yaw)
    return (
        vx * c - v_rear * s,
        vx * s + v_rear * c,
        r,
        u[1],
        (fyf + fyr) / p.mass - vx * r,
        (p.lf * fyf - p.lr * fyr) / p.yaw_inertia,
        _steer_rate(steer, u[0], p),
    )


def rk4_step(f: Derivative, t: float, x: State, u: Input, p: VehicleParams, dt: float) -> State:
    """One classical Runge-Kutta step of ``dx/dt = f(t, x, u, p)`` with ``u`` held."""
    k1 = f(t, x, u, p)
    h = 0.5 * dt
    k2 = f(t + h, tuple(a + h * b for a, b in zip(x, k1, strict=True)), u, p)
    k3 = f(t + h, tuple(a + h * b for a, b in zip(x, k2, strict=True)), u, p)
    k4 = f(t + dt, tuple(a + dt * b for a, b in zip(x, k3, strict=True)), u, p)
    w = dt / 6.0
    return tuple(
        a + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)
    )


def _kinematic_rk4(p: VehicleParams) -> Callable[[State, Input, float], State]:
    """``rk4_step`` of ``kinematic_derivative``, fused into one function of plain floats."""
    inv_l, tau, rate, lim = 1.0 / p.wheelbase, p.steer_time_constant, p.max_steer_rate, p.max_steer
    cos, sin, tan = math.cos, math.sin, math.tan

    def step(x: State, u: Input, dt: float) -> State:
        px, py, yaw, v, st = x
        target = min(max(u[0], -lim), lim)
        a = u[1]
        h = 0.5 * dt
        # k1
        d1 = min(max((target - st) / tau, -rate), rate)
        x1, y1, w1 = v * cos(yaw), v * sin(yaw), v * tan(st) * inv_l
        # k2
        v2, st2, yaw2 = v + h * a, st + h * d1, yaw + h * w1
        d2 = min(max((target - st2) / tau, -rate), rate)
        x2, y2, w2 = v2 * cos(yaw2), v2 * sin(yaw2), v2 * tan(st2) * inv_l
        # k3
        st3, yaw3 = st + h * d2, yaw + h * w2
        d3 = min(max((target - st3) / tau, -rate), rate)
        x3, y3, w3 = v2 * cos(yaw3), v2 * sin(yaw3), v2 * tan(st3) * inv_l
        # k4
        v4, st4, yaw4 = v + dt * a, st + dt * d3, yaw + dt * w3
        d4 = min(max((target - st4) / tau, -rate), rate)
        x4, y4, w4 = v4 * cos(yaw4), v4 * sin(yaw4), v4 * tan(st4) * inv_l
        w = dt / 6.0
        return (
            px + w * (x1 + 2.0 * x2 + 2.0 * x3 + x4),
            py + w * (y1 + 2.0 * y2 + 2.0 * y3 + y4),
            yaw + w * (w1 + 2.0 * w2 + 2.0 * w3 + w4),
            v + dt * a,
            st + w * (d1 + 2.0 * d2 + 2.0 * d3 + d4),
        )

    return step


@dataclass(frozen=True)
class VehicleModel:
    """A model: its derivative, its state layout, and how the state maps to the common pose.

    ``fields`` names the entries of the state tuple. Every model starts with
    ``x, y, yaw`` and ends with ``steer``; the rest is its own. The loop never reads the
    state itself: :meth:`reader` gives the :class:`planner.types.VehicleState` of a
    state, :meth:`series` the recorded signals of a run.
    """

    name: str
    derivative: Derivative
    fields: tuple[str, ...]

    def initial_state(self, x: float, y: float, yaw: float, v: float, steer: float) -> State:
        """State at a pose, driving straight at speed ``v`` with the given steer."""
        if self.name == "kinematic":
            return (x, y, yaw, v, steer)
        return (x, y, yaw, v, 0.0, 0.0, steer)

    def stepper(self, p: VehicleParams) -> Callable[[State, Input, float], State]:
        """``(x, u, dt) -> x_next``: one RK4 step of this model with ``u`` held.

        The kinematic model has a fused kernel (the same arithmetic as ``rk4_step`` of
        ``kinematic_derivative``, tested equal); the dynamic model uses ``rk4_step``.
        """
        if self.name == "kinematic":
            return _kinematic_rk4(p)
        f = self.derivative
        return lambda x, u, dt: rk4_step(f, 0.0, x, u, p, dt)

    def reader(self, p: VehicleParams) -> Callable[[State], VehicleState]:
        """``state -> VehicleState``: pose, speed, steer, lateral speed and yaw rate."""
        if self.name == "kinematic":
            inv_l, tan = 1.0 / p.wheelbase, math.tan
            return lambda x: VehicleState(
                x[0], x[1], x[2], x[3], x[4], 0.0, x[3] * tan(x[4]) * inv_l
            )
        lr = p.lr
        return lambda x: VehicleState(x[0], x[1], x[2], x[3], x[6], x[4] - lr * x[5], x[5])

    def series(
        self, states: NDArray[np.float64], p: VehicleParams
    ) -> dict[str, NDArray[np.float64]]:
        """The recorded signals of a run's states ``(n, len(fields))``.

        ``x``, ``y`` [m] (rear axle), ``yaw`` [rad], ``v`` [m/s], ``steer`` [rad] and
        ``yaw_rate`` [rad/s].
        """
        v, steer = states[:, 3], states[:, -1]
        if self.name == "kinematic":
            yaw_rate = v * np.tan(steer) * (1.0 / p.wheelbase)
        else:
            yaw_rate = states[:, 5]
        return {
            "x": states[:, 0],
            "y": states[:, 1],
            "yaw": states[:, 2],
            "v": v,
            "steer": steer,
            "yaw_rate": yaw_rate,
        }


KINEMATIC = VehicleModel("kinematic", kinematic_derivative, ("x", "y", "yaw", "v", "steer"))
DYNAMIC = VehicleModel(
    "dynamic", dynamic_derivative, ("x", "y", "yaw", "vx", "vy", "yaw_rate", "steer")
)
MODELS = {"kinematic": KINEMATIC, "dynamic": DYNAMIC}

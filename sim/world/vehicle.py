"""Bicycle vehicle models as pure ``derivative(t, x, u, params)`` functions, and a stepper.

Both models put the vehicle's position at the centre of the rear axle (the planners'
vehicle-frame origin). Inputs ``u = (steer_command, acceleration)`` [rad, m/s^2]; the
road-wheel angle follows its command as a first-order lag with time constant
``steer_time_constant``, limited in angle and rate.

- **Kinematic bicycle** (default): ``x = (x, y, yaw, v, steer)``; no slip,
  ``yaw_rate = v tan(steer) / L``. It has no tyres: any demand beyond the road's grip
  (``|a| > mu g``, :func:`grip_demand`) is flagged.
- **Dynamic bicycle**: ``x = (x, y, yaw, vx, vy, r, steer)`` with ``vy`` the lateral
  speed of the centre of gravity and ``r`` the yaw rate; one tyre force per axle at the
  slip angle ``alpha_f = steer - (vy + lf r) / vx``, ``alpha_r = -(vy - lr r) / vx``.

Tyres (``vehicle.tyre``). ``"fiala"`` (default), Fiala's brush model (Pacejka, *Tyre and
Vehicle Dynamics*, 3rd ed., sec. 3.2.2, with ``tan(alpha)`` taken as ``alpha``, as the
slip angles above are): with ``theta = C |alpha| / (3 F_max)``,
``F = F_max (1 - (1 - theta)^3) sign(alpha)`` up to ``theta = 1`` and ``F_max`` beyond:
``C alpha`` at small slip, saturating at ``F_max`` when the whole contact patch slides.
``"linear"``: ``F = C alpha``, never saturating (the model before tyres saturated).

Friction and combined slip. ``F_max = mu_y Fz`` with the static axle load ``Fz`` (``m g
lr / L`` front, ``m g lf / L`` rear; no load transfer) and a friction circle: the
longitudinal acceleration ``a`` is shared by the axles in proportion to their loads, so
each keeps ``mu_y = sqrt(mu^2 - (a / g)^2)`` for cornering. ``mu = vehicle.friction``
(1.0, dry asphalt; wet asphalt 0.5-0.7, snow 0.2-0.3). An axle with ``theta > 1`` (for
linear tyres ``C |alpha| > F_max``) demands more than the road gives: it slides
(:func:`grip_demand`). The longitudinal speed follows the speed law's acceleration in
both models (the tyres' longitudinal slip is not modelled).

Defaults are the paper's test car, a Skoda Octavia Mk3 (``shared/reference``): published
length 4.659 m, width 1.814 m, wheelbase 2.686 m; the authors' mass 1519 kg and yaw
inertia 1818 kg m^2 and front axle 1.0 m ahead of the centre of gravity (so lr = 1.686 m
on the published wheelbase, 63 % of the weight on the front axle). The authors' code
gives the cornering stiffness as "8600" without a unit; read as N/rad it makes a car
that needs 13 deg of slip for 2 m/s^2, read as N/deg it is three times a typical axle.
We use 1.2e5 N/rad per axle, which gives 1.8 deg/g of understeer, typical of a
front-heavy family car. The overhangs are taken equal (0.9865 m).

The dynamic model is cross-checked against commonroad-vehicle-models (TUM), an
independent implementation: its linear single-track model and its single-track drift
model with Pacejka tyres (``tests/sim/world/test_commonroad_models.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

from planner.types import KernelSpec, VehicleState
from sim.config.world import VehicleParams

State = tuple[float, ...]
Input = tuple[float, float]
Derivative = Callable[[float, State, Input, "VehicleParams"], State]
Vector = tuple[float, ...] | NDArray[np.float64]  # a state or ``veh``: a tuple, or an array

#: the built-in models, by number (:class:`planner.types.KernelSpec.kind` of a model)
KINEMATIC_KIND, DYNAMIC_KIND = 0, 1
GRAVITY = 9.81  # [m/s^2]
TYRES = ("linear", "fiala")  # ``vehicle.tyre``, by number (``veh[11]``)


def model_params(p: VehicleParams) -> tuple[float, ...]:
    """The models' parameter tuple ``veh``: ``1/L``, steering lag ``tau``, steering rate and
    angle limits, ``lf``, ``lr``, axle cornering stiffnesses ``Cf``, ``Cr``, mass, yaw
    inertia, friction ``mu`` and the tyre model's number in :data:`TYRES` (every step
    function below reads it by index)."""
    return (
        1.0 / p.wheelbase, p.steer_time_constant, p.max_steer_rate, p.max_steer, p.lf, p.lr,
        p.cornering_stiffness_front, p.cornering_stiffness_rear, p.mass, p.yaw_inertia,
        p.friction, float(TYRES.index(p.tyre)),
    )  # fmt: skip


@register_jitable
def steer_rate(steer: float, target: float, tau: float, max_rate: float) -> float:
    """The road-wheel angle's rate [rad/s] toward ``target`` (already within the angle
    limit): a first-order lag of time constant ``tau``, limited to ``+-max_rate``."""
    return min(max((target - steer) / tau, -max_rate), max_rate)


@register_jitable
def kinematic_yaw_rate(v: float, steer: float, inv_l: float) -> float:
    """The kinematic bicycle's yaw rate ``v tan(steer) / L`` [rad/s]."""
    return v * math.tan(steer) * inv_l


@register_jitable
def kinematic_step(x: Vector, command: float, accel: float, veh: Vector, dt: float) -> State:
    """One RK4 step of the kinematic bicycle ``(x, y, yaw, v, steer)`` with the command and
    acceleration held: the classical four stages of :func:`kinematic_derivative`, with
    the speed's stages in closed form (``v`` is linear in time)."""
    inv_l, tau, rate, lim = veh[0], veh[1], veh[2], veh[3]
    px, py, yaw, v, st = x[0], x[1], x[2], x[3], x[4]
    target = min(max(command, -lim), lim)
    h = 0.5 * dt
    d1 = steer_rate(st, target, tau, rate)
    x1, y1, w1 = v * math.cos(yaw), v * math.sin(yaw), kinematic_yaw_rate(v, st, inv_l)
    v2, st2, yaw2 = v + h * accel, st + h * d1, yaw + h * w1
    d2 = steer_rate(st2, target, tau, rate)
    x2, y2, w2 = v2 * math.cos(yaw2), v2 * math.sin(yaw2), kinematic_yaw_rate(v2, st2, inv_l)
    st3, yaw3 = st + h * d2, yaw + h * w2
    d3 = steer_rate(st3, target, tau, rate)
    x3, y3, w3 = v2 * math.cos(yaw3), v2 * math.sin(yaw3), kinematic_yaw_rate(v2, st3, inv_l)
    v4, st4, yaw4 = v + dt * accel, st + dt * d3, yaw + dt * w3
    d4 = steer_rate(st4, target, tau, rate)
    x4, y4, w4 = v4 * math.cos(yaw4), v4 * math.sin(yaw4), kinematic_yaw_rate(v4, st4, inv_l)
    w = dt / 6.0
    return (
        px + w * (x1 + 2.0 * x2 + 2.0 * x3 + x4),
        py + w * (y1 + 2.0 * y2 + 2.0 * y3 + y4),
        yaw + w * (w1 + 2.0 * w2 + 2.0 * w3 + w4),
        v + dt * accel,
        st + w * (d1 + 2.0 * d2 + 2.0 * d3 + d4),
    )


@register_jitable
def axle_capacity(accel: float, veh: Vector) -> tuple[float, float]:
    """The largest lateral force [N] of the front and the rear axle at the longitudinal
    acceleration ``accel``: ``sqrt(mu^2 - (a / g)^2)`` times the static axle load (the
    friction circle, the longitudinal force shared in proportion to the loads)."""
    inv_l, lf, lr, mass, mu = veh[0], veh[4], veh[5], veh[8], veh[10]
    ax = accel / GRAVITY
    mu_y = math.sqrt(max(mu * mu - ax * ax, 0.0))
    weight = mass * GRAVITY * mu_y * inv_l
    return weight * lr, weight * lf


@register_jitable
def tyre_force(alpha: float, stiffness: float, capacity: float, fiala: bool) -> float:
    """An axle's lateral force [N] at slip angle ``alpha`` [rad]: Fiala's brush model
    saturating at ``capacity`` (``fiala``), else linear ``stiffness * alpha``."""
    if not fiala:
        return stiffness * alpha
    if capacity <= 0.0:
        return 0.0
    theta = stiffness * abs(alpha) / (3.0 * capacity)
    if theta >= 1.0:
        return math.copysign(capacity, alpha)
    # 1 - (1 - theta)^3 without the cancellation at small slip
    return math.copysign(capacity * theta * (3.0 - theta * (3.0 - theta)), alpha)


@register_jitable
def slip_angles(x: Vector, veh: Vector) -> tuple[float, float]:
    """The front and rear slip angles [rad] of a dynamic-model state."""
    lf, lr = veh[4], veh[5]
    vx, vy, r, steer = x[3], x[4], x[5], x[6]
    vx_safe = max(vx, 1.0)  # the slip angles are undefined at standstill
    return steer - (vy + lf * r) / vx_safe, -(vy - lr * r) / vx_safe


@register_jitable
def dynamic_rates(x: Vector, command: float, accel: float, veh: Vector) -> State:
    """The dynamic bicycle's derivative of ``(x, y, yaw, vx, vy, r, steer)``."""
    tau, rate, lim, lf, lr = veh[1], veh[2], veh[3], veh[4], veh[5]
    cf, cr, mass, iz = veh[6], veh[7], veh[8], veh[9]
    fiala = veh[11] > 0.5
    yaw, vx, vy, r, steer = x[2], x[3], x[4], x[5], x[6]
    alpha_f, alpha_r = slip_angles(x, veh)
    cap_f, cap_r = axle_capacity(accel, veh) if fiala else (0.0, 0.0)
    fyf = tyre_force(alpha_f, cf, cap_f, fiala)
    fyr = tyre_force(alpha_r, cr, cap_r, fiala)
    v_rear = vy - lr * r  # lateral speed of the rear axle
    c, s = math.cos(yaw), math.sin(yaw)
    return (
        vx * c - v_rear * s,
        vx * s + v_rear * c,
        r,
        accel,
        (fyf + fyr) / mass - vx * r,
        (lf * fyf - lr * fyr) / iz,
        steer_rate(steer, min(max(command, -lim), lim), tau, rate),
    )


@register_jitable
def kinematic_grip(x: Vector, accel: float, veh: Vector) -> float:
    """The kinematic model's :func:`grip_demand` (and any model's whose state starts ``x,
    y, yaw, v, steer``): ``|a| / (mu g)`` of its lateral ``v^2 tan(steer) / L`` and
    longitudinal ``accel``."""
    v, steer, inv_l, mu = x[3], x[4], veh[0], veh[10]
    a_lat = v * kinematic_yaw_rate(v, steer, inv_l)
    return math.sqrt(a_lat * a_lat + accel * accel) / (mu * GRAVITY)


@register_jitable
def dynamic_grip(x: Vector, accel: float, veh: Vector) -> float:
    """The dynamic model's :func:`grip_demand`: the larger axle's slide measure, Fiala's
    ``theta = C |alpha| / (3 F_max)`` (``C |alpha| / F_max`` for linear tyres), at or below
    1 while the tyre grips."""
    alpha_f, alpha_r = slip_angles(x, veh)
    cap_f, cap_r = axle_capacity(accel, veh)
    scale = 3.0 if veh[11] > 0.5 else 1.0
    front = veh[6] * abs(alpha_f) / (scale * cap_f) if cap_f > 0.0 else math.inf
    rear = veh[7] * abs(alpha_r) / (scale * cap_r) if cap_r > 0.0 else math.inf
    return max(front, rear)


@register_jitable
def grip_demand(model: int, x: Vector, accel: float, veh: Vector) -> float:
    """What a state asks of the road's grip (above 1: more than it gives, the car slides):
    :func:`dynamic_grip` of the dynamic model, :func:`kinematic_grip` of any other."""
    if model != DYNAMIC_KIND:
        return kinematic_grip(x, accel, veh)
    return dynamic_grip(x, accel, veh)


@register_jitable
def _stage(x: Vector, h: float, k: State) -> State:
    """``x + h k`` of a dynamic-model state (7 entries)."""
    return (
        x[0] + h * k[0], x[1] + h * k[1], x[2] + h * k[2], x[3] + h * k[3],
        x[4] + h * k[4], x[5] + h * k[5], x[6] + h * k[6],
    )  # fmt: skip


@register_jitable
def dynamic_step(x: Vector, command: float, accel: float, veh: Vector, dt: float) -> State:
    """One classical RK4 step of :func:`dynamic_rates` with the inputs held."""
    h = 0.5 * dt
    k1 = dynamic_rates(x, command, accel, veh)
    k2 = dynamic_rates(_stage(x, h, k1), command, accel, veh)
    k3 = dynamic_rates(_stage(x, h, k2), command, accel, veh)
    k4 = dynamic_rates(_stage(x, dt, k3), command, accel, veh)
    w = dt / 6.0
    return (
        x[0] + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        x[2] + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        x[3] + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        x[4] + w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        x[5] + w * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
        x[6] + w * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
    )


def friction_use(v: float, yaw_rate: float, accel: float, mu: float) -> float:
    """``|a| / (mu g)`` of a car at speed ``v`` turning at ``yaw_rate`` and accelerating at
    ``accel`` (lateral ``v r``): the grip demand of a model of your own."""
    return math.hypot(v * yaw_rate, accel) / (mu * GRAVITY)


def kinematic_derivative(t: float, x: State, u: Input, p: VehicleParams) -> State:
    """Kinematic bicycle at the rear axle: ``(x, y, yaw, v, steer)``."""
    _, _, yaw, v, steer = x
    target = min(max(u[0], -p.max_steer), p.max_steer)
    return (
        v * math.cos(yaw),
        v * math.sin(yaw),
        kinematic_yaw_rate(v, steer, 1.0 / p.wheelbase),
        u[1],
        steer_rate(steer, target, p.steer_time_constant, p.max_steer_rate),
    )


def dynamic_derivative(t: float, x: State, u: Input, p: VehicleParams) -> State:
    """Dynamic bicycle: ``(x, y, yaw, vx, vy, r, steer)``, position at the rear axle."""
    return dynamic_rates(x, u[0], u[1], model_params(p))


def rk4_step(f: Derivative, t: float, x: State, u: Input, p: VehicleParams, dt: float) -> State:
    """One classical Runge-Kutta step of ``dx/dt = f(t, x, u, p)`` with ``u`` held: the
    stepper of a model of your own (the built-in ones have compiled-callable steps)."""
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
    kind: int | None = None  # the compiled step's number (built-in models); None: rk4_step

    def initial_state(self, x: float, y: float, yaw: float, v: float, steer: float) -> State:
        """State at a pose, driving straight at speed ``v`` with the given steer."""
        if len(self.fields) == 5:
            return (x, y, yaw, v, steer)
        return (x, y, yaw, v, *([0.0] * (len(self.fields) - 5)), steer)

    def kernel(self, p: VehicleParams) -> KernelSpec | None:
        """The compiled step the fast path runs (:func:`kinematic_step` or
        :func:`dynamic_step`) and its parameters; None for a model of your own."""
        return None if self.kind is None else KernelSpec(self.kind, model_params(p))

    def stepper(self, p: VehicleParams) -> Callable[[State, Input, float], State]:
        """``(x, u, dt) -> x_next``: one RK4 step of this model with ``u`` held (the built-in
        models' compiled-callable steps, the same functions the fast path runs)."""
        veh = model_params(p)
        if self.kind == KINEMATIC_KIND:
            return lambda x, u, dt: kinematic_step(x, u[0], u[1], veh, dt)
        if self.kind == DYNAMIC_KIND:
            return lambda x, u, dt: dynamic_step(x, u[0], u[1], veh, dt)
        f = self.derivative
        return lambda x, u, dt: rk4_step(f, 0.0, x, u, p, dt)

    def reader(self, p: VehicleParams) -> Callable[[State], VehicleState]:
        """``state -> VehicleState``: pose, speed, steer, lateral speed and yaw rate."""
        if self.kind == DYNAMIC_KIND:
            lr = p.lr
            return lambda x: VehicleState(x[0], x[1], x[2], x[3], x[6], x[4] - lr * x[5], x[5])
        inv_l, rate = 1.0 / p.wheelbase, kinematic_yaw_rate
        return lambda x: VehicleState(x[0], x[1], x[2], x[3], x[-1], 0.0, rate(x[3], x[-1], inv_l))

    def lateral_accel(self, states: NDArray[np.float64], dt: float) -> NDArray[np.float64] | None:
        """The body's acceleration [m/s^2] normal to its velocity, per recorded state; None
        where ``v r`` is that already (the kinematic bicycle's rear axle never slips).

        The dynamic model's centre of gravity moves at ``V = |(vx, vy)|`` with side slip
        ``beta = atan2(vy, vx)``: its normal acceleration is ``V (beta' + r)`` (``beta'`` by
        central differences over the steps). In a slide the yaw rate is not ``V / R``, and
        ``v r`` is no acceleration of anything (``tests/sim/world/test_vehicle.py`` holds
        this against the track's own curvature)."""
        if self.kind != DYNAMIC_KIND:
            return None
        vx, vy, r = states[:, 3], states[:, 4], states[:, 5]
        beta = np.unwrap(np.arctan2(vy, vx))
        rate = np.gradient(beta, dt) if beta.size > 1 else np.zeros_like(beta)
        return np.asarray(np.hypot(vx, vy) * (rate + r), dtype=float)

    def series(
        self, states: NDArray[np.float64], p: VehicleParams
    ) -> dict[str, NDArray[np.float64]]:
        """The recorded signals of a run's states ``(n, len(fields))``.

        ``x``, ``y`` [m] (rear axle), ``yaw`` [rad], ``v`` [m/s], ``steer`` [rad] and
        ``yaw_rate`` [rad/s].
        """
        v, steer = states[:, 3], states[:, -1]
        if "yaw_rate" in self.fields:
            yaw_rate = states[:, self.fields.index("yaw_rate")]
        else:  # the kinematic model's
            yaw_rate = v * np.tan(steer) * (1.0 / p.wheelbase)
        return {
            "x": states[:, 0],
            "y": states[:, 1],
            "yaw": states[:, 2],
            "v": v,
            "steer": steer,
            "yaw_rate": yaw_rate,
        }


KINEMATIC = VehicleModel(
    "kinematic", kinematic_derivative, ("x", "y", "yaw", "v", "steer"), KINEMATIC_KIND
)
DYNAMIC = VehicleModel(
    "dynamic",
    dynamic_derivative,
    ("x", "y", "yaw", "vx", "vy", "yaw_rate", "steer"),
    DYNAMIC_KIND,
)
MODELS = {"kinematic": KINEMATIC, "dynamic": DYNAMIC}

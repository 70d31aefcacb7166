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

import contextlib
import hashlib
import json
import os
from collections.abc import Callable
from typing import Literal, Protocol

import numpy as np

from controllers.base import PathTracker
from controllers.laws import LQR as LQR_LAW
from controllers.params import LQRParams
from planner.defaults import cache_root
from planner.types import KernelSpec

ErrorModel = Literal["kinematic", "dynamic"]


class LateralVehicle(Protocol):
    """What the error models need of the car (``sim.config.scenario.VehicleParams``)."""

    @property
    def wheelbase(self) -> float: ...  # [m]
    @property
    def lf(self) -> float: ...  # [m] centre of gravity to front axle
    @property
    def mass(self) -> float: ...  # [kg]
    @property
    def yaw_inertia(self) -> float: ...  # [kg m^2]
    @property
    def cornering_stiffness_front(self) -> float: ...  # [N/rad]
    @property
    def cornering_stiffness_rear(self) -> float: ...  # [N/rad]
    @property
    def steer_time_constant(self) -> float: ...  # [s]


def error_model(
    car: LateralVehicle, model: ErrorModel, speed: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, E)`` of ``x' = A x + B u + E kappa`` at ``speed``."""
    v, tau = max(speed, 1.0), car.steer_time_constant
    if model == "kinematic":
        A = np.array([[0.0, v, 0.0], [0.0, 0.0, v / car.wheelbase], [0.0, 0.0, -1.0 / tau]])
        B = np.array([[0.0], [0.0], [1.0 / tau]])
        E = np.array([[0.0], [-v], [0.0]])
        return A, B, E
    m, iz, lf = car.mass, car.yaw_inertia, car.lf
    lr = car.wheelbase - lf
    cf, cr = car.cornering_stiffness_front, car.cornering_stiffness_rear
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


_DESIGNS: dict[tuple[float, ...], tuple[np.ndarray, float]] = {}  # a sweep's repeats
#: the libraries a design's numbers come from (a new release: a new key on disk)
_DESIGN_LIBRARIES = ("control", "numpy", "scipy")


def lqr_design(
    p: LQRParams, car: LateralVehicle, model: ErrorModel, speed: float, dt: float
) -> tuple[np.ndarray, float]:
    """The gain ``K`` (1 x n) and the feed-forward gain ``g_ff`` [rad per 1/m] (kept per
    process for the same inputs, and on disk: the design is a pure function of them and of
    the libraries' versions, and importing python-control costs a run 1 s)."""
    key = (
        p.max_lateral_error, p.max_heading_error, p.max_steer_effort, car.wheelbase, car.lf,
        car.mass, car.yaw_inertia, car.cornering_stiffness_front, car.cornering_stiffness_rear,
        car.steer_time_constant, float(model == "dynamic"), speed, dt,
    )  # fmt: skip
    known = _DESIGNS.get(key)
    if known is None:
        known = _DESIGNS[key] = _on_disk(key, lambda: _design(p, car, model, speed, dt))
    return known[0].copy(), known[1]


def _on_disk(
    key: tuple[float, ...], design: Callable[[], tuple[np.ndarray, float]]
) -> tuple[np.ndarray, float]:
    """``design()``, kept in ``$LDMSIM_CACHE/lqr`` (default ``~/.cache/ldmsim``) by a hash
    of ``key`` and the libraries' versions: JSON floats, which read back to the bit. A
    cache that cannot be read or written is passed by."""
    from importlib.metadata import version

    versions = tuple(version(name) for name in _DESIGN_LIBRARIES)
    digest = hashlib.sha256(repr((key, versions)).encode()).hexdigest()[:24]
    path = cache_root() / "lqr" / f"{digest}.json"
    try:
        kept = json.loads(path.read_text())
        return np.array(kept["K"], dtype=float), float(kept["g_ff"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    K, g_ff = design()
    with contextlib.suppress(OSError):
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"K": K.tolist(), "g_ff": g_ff, "libraries": versions}))
        os.replace(tmp, path)
    return K, g_ff


def _design(
    p: LQRParams, car: LateralVehicle, model: ErrorModel, speed: float, dt: float
) -> tuple[np.ndarray, float]:
    import control  # python-control: heavy, imported only when an LQR is built

    A, B, E = error_model(car, model, speed)
    n = A.shape[0]
    sys_d = control.sample_system(control.ss(A, B, np.eye(n), np.zeros((n, 1))), dt)
    q = np.zeros(n)
    q[0] = p.max_lateral_error**-2
    q[1 if model == "kinematic" else 2] = p.max_heading_error**-2
    K, _, _ = control.dlqr(sys_d.A, sys_d.B, np.diag(q), np.array([[p.max_steer_effort**-2]]))
    K = np.asarray(K, dtype=float)
    # Steady state on a circle: 0 = (A - B K) x + B g kappa + E kappa, with x[0] = 0.
    closed = np.linalg.inv(A - B @ K)
    g_ff = float(-(closed @ E)[0, 0] / (closed @ B)[0, 0])
    return K, g_ff


class LQR(PathTracker):
    """LQR steering with feed-forward (:func:`controllers.laws.lqr_law`); gains computed
    once, at construction."""

    def __init__(
        self,
        params: LQRParams,
        car: LateralVehicle,
        model: ErrorModel,
        speed: float,
        dt: float,
    ) -> None:
        self.params = params
        self.model = model
        K, g_ff = lqr_design(params, car, model, speed, dt)
        dynamic = 1.0 if model == "dynamic" else 0.0
        gains = tuple(float(v) for v in K[0])
        super().__init__(KernelSpec(LQR_LAW, (dynamic, car.wheelbase - car.lf, g_ff, *gains)))

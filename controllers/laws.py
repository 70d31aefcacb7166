"""The control laws, written once: the controller classes and the loop's compiled fast path
(:mod:`sim.run.fast`) both call these functions.

Each steering law is one function of the same shape::

    law(ctl, x, y, yaw, v, vy, yaw_rate, steer, px, py, ph, pk, spacing, hint, memo, mi)
        -> (command [rad], segment)

``ctl`` is the law's parameter array (:class:`planner.types.KernelSpec` says which law and
which parameters), ``x .. yaw_rate`` the car's :class:`planner.types.VehicleState` (rear
axle; ``vy`` its lateral speed), ``px, py, ph, pk`` the path's x, y, heading and
curvature rows, ``spacing`` its mean sample spacing, and ``hint, memo, mi`` the path search's
start segment and one-query memo (:meth:`planner.types.PlannedPath.locate`). It returns
the road-wheel angle command and the segment the search ended on (the next call's hint).

The functions are ``register_jitable``: numba compiles them into the fast path's kernel,
and :data:`steer_command` is them compiled for the classes' per-step calls (one call a
step: cheaper than the searches it contains, each called from Python).
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

from planner.jit import kernel
from planner.kernels import locate_py, point_at_distance_py, wrap

FloatArray = NDArray[np.float64]

#: the steering laws, by number (:class:`planner.types.KernelSpec.kind` of a controller)
PURE_PURSUIT, STANLEY, LQR = 0, 1, 2


@register_jitable
def pure_pursuit_law(
    ctl: FloatArray, x: float, y: float, yaw: float, v: float, vy: float, yaw_rate: float,
    steer: float, px: FloatArray, py: FloatArray, ph: FloatArray, pk: FloatArray, spacing: float,
    hint: int, memo: FloatArray,
    mi: NDArray[np.int64],
) -> tuple[float, int]:  # fmt: skip
    """Pure pursuit, ``ctl = (wheelbase, lookahead_gain, min_lookahead)``.

    ``steer = atan(2 L sin(alpha) / l_d)``, ``alpha`` the bearing (from the car's heading)
    of the path point at straight-line distance ``l_d = max(min_lookahead, gain v)`` from
    the rear axle.
    """
    wheelbase, gain, min_lookahead = ctl[0], ctl[1], ctl[2]
    i, _, _ = locate_py(px, py, x, y, hint, memo, mi)
    ld = max(min_lookahead, gain * v)
    tx, ty = point_at_distance_py(px, py, spacing, x, y, i, ld)
    alpha = wrap(math.atan2(ty - y, tx - x) - yaw)
    return math.atan(2.0 * wheelbase * math.sin(alpha) / ld), i


@register_jitable
def stanley_law(
    ctl: FloatArray, x: float, y: float, yaw: float, v: float, vy: float, yaw_rate: float,
    steer: float, px: FloatArray, py: FloatArray, ph: FloatArray, pk: FloatArray, spacing: float,
    hint: int, memo: FloatArray,
    mi: NDArray[np.int64],
) -> tuple[float, int]:  # fmt: skip
    """Stanley, ``ctl = (wheelbase, gain, softening)``.

    ``steer = heading_error + atan2(-gain e, softening + v)``, ``e`` the signed offset of
    the front-axle centre from the path (left positive: a path to the right steers right).
    """
    wheelbase, gain, softening = ctl[0], ctl[1], ctl[2]
    fx = x + wheelbase * math.cos(yaw)
    fy = y + wheelbase * math.sin(yaw)
    i, t, d = locate_py(px, py, fx, fy, hint, memo, mi)
    heading = ph[i] + t * wrap(ph[i + 1] - ph[i])
    return wrap(heading - yaw) + math.atan2(-gain * d, softening + v), i


@register_jitable
def lqr_law(
    ctl: FloatArray, x: float, y: float, yaw: float, v: float, vy: float, yaw_rate: float,
    steer: float, px: FloatArray, py: FloatArray, ph: FloatArray, pk: FloatArray, spacing: float,
    hint: int, memo: FloatArray,
    mi: NDArray[np.int64],
) -> tuple[float, int]:  # fmt: skip
    """LQR state feedback with curvature feed-forward, ``ctl = (dynamic, lr, g_ff, K...)``.

    ``u = g_ff kappa - K e``. Kinematic (``dynamic = 0``, 3 gains): ``e = (lateral error
    of the rear axle, heading error, steer)``; dynamic (``dynamic = 1``, 5 gains): the
    centre of gravity's ``(e1, e1', e2, e2', steer)`` (:mod:`controllers.lqr`).
    """
    dynamic, lr, g_ff = ctl[0] > 0.5, ctl[1], ctl[2]
    c, s = math.cos(yaw), math.sin(yaw)
    rx, ry = (x + lr * c, y + lr * s) if dynamic else (x, y)
    i, t, d = locate_py(px, py, rx, ry, hint, memo, mi)
    e_psi = wrap(yaw - (ph[i] + t * wrap(ph[i + 1] - ph[i])))
    kappa = pk[i] + t * (pk[i + 1] - pk[i])
    if dynamic:
        vy_cg = vy + lr * yaw_rate
        e_dot = vy_cg + v * e_psi
        e_psi_dot = yaw_rate - v * kappa
        fb = ctl[3] * d + ctl[4] * e_dot + ctl[5] * e_psi + ctl[6] * e_psi_dot + ctl[7] * steer
    else:
        fb = ctl[3] * d + ctl[4] * e_psi + ctl[5] * steer
    return g_ff * kappa - fb, i


#: each steering law's function, by its number (the loop's kernel of a law calls it:
#: sim.run.held.held_kernel)
LAWS = {PURE_PURSUIT: pure_pursuit_law, STANLEY: stanley_law, LQR: lqr_law}


@register_jitable
def steer_law(
    law: int, ctl: FloatArray, x: float, y: float, yaw: float, v: float, vy: float,
    yaw_rate: float, steer: float, px: FloatArray, py: FloatArray, ph: FloatArray,
    pk: FloatArray, spacing: float, hint: int,
    memo: FloatArray, mi: NDArray[np.int64],
) -> tuple[float, int]:  # fmt: skip
    """The steering law number ``law`` (:data:`PURE_PURSUIT` ...): ``(command, segment)``."""
    if law == PURE_PURSUIT:
        return pure_pursuit_law(
            ctl, x, y, yaw, v, vy, yaw_rate, steer, px, py, ph, pk, spacing, hint, memo, mi
        )
    if law == STANLEY:
        return stanley_law(
            ctl, x, y, yaw, v, vy, yaw_rate, steer, px, py, ph, pk, spacing, hint, memo, mi
        )
    return lqr_law(ctl, x, y, yaw, v, vy, yaw_rate, steer, px, py, ph, pk, spacing, hint, memo, mi)


@register_jitable
def speed_law(v: float, v_set: float, feed: float, gain: float, max_accel: float) -> float:
    """The longitudinal controller: the set-point's own acceleration ``feed`` (its rate
    along the route, ``v dv_set/ds``: 0 for a constant set-point) plus ``gain (v_set - v)``
    [m/s^2], within ``+-max_accel``. The feed-forward brakes with the speed envelope when
    it brakes, so the P term's lag (``1 / gain``, 2 s at 0.5/s) does not delay it."""
    accel = feed + gain * (v_set - v)
    return max_accel if accel > max_accel else -max_accel if accel < -max_accel else accel


@kernel
def steer_command(
    law: int, ctl: FloatArray, x: float, y: float, yaw: float, v: float, vy: float,
    yaw_rate: float, steer: float, rows: FloatArray, spacing: float, hint: int,
    memo: FloatArray, mi: NDArray[np.int64],
) -> tuple[float, int]:  # fmt: skip
    """:func:`steer_law` compiled, on a path's ``(5, n)`` rows: the controllers' per-step
    call (one call a step from Python)."""
    return steer_law(
        law, ctl, x, y, yaw, v, vy, yaw_rate, steer, rows[1], rows[2], rows[3], rows[4],
        spacing, hint, memo, mi,
    )  # fmt: skip

"""The loop's compiled fast path: the steps along a held path in one kernel call.

Between two replans a planner holds its path; following it with a built-in controller on a
built-in vehicle model is then a pure function of the state. :func:`advance_held` does
those steps compiled (numba). Each step does what the per-step Python path of
:meth:`sim.run.loop.Simulation.advance` does, in the same order and with the same
arithmetic (the Python path is the reference: a test runs every shipped scenario both
ways):

1. record the state; locate the rear axle on the path (the loop's search) and the
   controller's reference point (its own search), both through the path's one-query memo
   (:meth:`planner.types.PlannedPath.locate`);
2. the steering command (:mod:`controllers.pure_pursuit`, :mod:`controllers.stanley`,
   :mod:`controllers.lqr`), the speed controller's acceleration;
3. one RK4 step of the vehicle model (:mod:`sim.world.vehicle`), the dead-reckoned
   station and, every ``STOP_CHECK_EVERY`` steps, the station against the road's centre
   line (:meth:`sim.world.polyline.Polyline.locate_near`): stop or off the road.

The kernel takes plain arrays and numbers only; :class:`FastPath` packs them from the
parts of a run, calls the planner in Python on the steps it must, and answers a road search
the kernel gives up on (``FAR``: the tree) between calls. A traffic step, a user-written
controller or model, or a planner that cannot say how long it holds its path keep the
per-step Python path.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from planner.kernels import locate_py as _locate
from planner.kernels import point_at_distance_py as _point_at_distance
from sim.world.polyline import locate_near_py as _locate_near

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# the end codes of a kernel call
RUNNING, STOP, LEFT_ROAD, FAR = 0, 1, 2, 3  # FAR: the road search needs Python (tree)
# the built-in parts, by number
PURE_PURSUIT, STANLEY, LQR_KINEMATIC, LQR_DYNAMIC = 0, 1, 2, 3
KINEMATIC, DYNAMIC = 0, 1
PI, TWO_PI = math.pi, 2.0 * math.pi
_jit: Callable[[Any], Any] = numba.njit(cache=True)


@_jit
def _wrap(angle: float) -> float:
    return (angle + PI) % TWO_PI - PI


@_jit
def _steer_rate(steer: float, command: float, lim: float, tau: float, rate: float) -> float:
    target = min(max(command, -lim), lim)
    r = (target - steer) / tau
    return min(max(r, -rate), rate)


@_jit
def _dynamic_derivative(
    x: FloatArray, u0: float, u1: float, veh: FloatArray, out: FloatArray
) -> None:
    """:func:`sim.world.vehicle.dynamic_derivative` into ``out``."""
    lf, lr, cf, cr, mass, iz = veh[4], veh[5], veh[6], veh[7], veh[8], veh[9]
    yaw, vx, vy, r, steer = x[2], x[3], x[4], x[5], x[6]
    vx_safe = max(vx, 1.0)
    alpha_f = steer - (vy + lf * r) / vx_safe
    alpha_r = -(vy - lr * r) / vx_safe
    fyf = cf * alpha_f
    fyr = cr * alpha_r
    v_rear = vy - lr * r
    c, s = math.cos(yaw), math.sin(yaw)
    out[0] = vx * c - v_rear * s
    out[1] = vx * s + v_rear * c
    out[2] = r
    out[3] = u1
    out[4] = (fyf + fyr) / mass - vx * r
    out[5] = (lf * fyf - lr * fyr) / iz
    out[6] = _steer_rate(steer, u0, veh[3], veh[1], veh[2])


@_jit
def _dynamic_rk4(
    x: FloatArray, u0: float, u1: float, veh: FloatArray, dt: float, work: FloatArray
) -> None:
    """:func:`sim.world.vehicle.rk4_step` of the dynamic model, ``x`` in place."""
    k1, k2, k3, k4, tmp = work[0], work[1], work[2], work[3], work[4]
    n = x.size
    h = 0.5 * dt
    _dynamic_derivative(x, u0, u1, veh, k1)
    for j in range(n):
        tmp[j] = x[j] + h * k1[j]
    _dynamic_derivative(tmp, u0, u1, veh, k2)
    for j in range(n):
        tmp[j] = x[j] + h * k2[j]
    _dynamic_derivative(tmp, u0, u1, veh, k3)
    for j in range(n):
        tmp[j] = x[j] + dt * k3[j]
    _dynamic_derivative(tmp, u0, u1, veh, k4)
    w = dt / 6.0
    for j in range(n):
        x[j] = x[j] + w * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@_jit
def _kinematic_rk4(x: FloatArray, u0: float, a: float, veh: FloatArray, dt: float) -> None:
    """:func:`sim.world.vehicle._kinematic_rk4`, ``x`` in place."""
    inv_l, tau, rate, lim = veh[0], veh[1], veh[2], veh[3]
    px, py, yaw, v, st = x[0], x[1], x[2], x[3], x[4]
    target = min(max(u0, -lim), lim)
    h = 0.5 * dt
    d1 = min(max((target - st) / tau, -rate), rate)
    x1, y1, w1 = v * math.cos(yaw), v * math.sin(yaw), v * math.tan(st) * inv_l
    v2, st2, yaw2 = v + h * a, st + h * d1, yaw + h * w1
    d2 = min(max((target - st2) / tau, -rate), rate)
    x2, y2, w2 = v2 * math.cos(yaw2), v2 * math.sin(yaw2), v2 * math.tan(st2) * inv_l
    st3, yaw3 = st + h * d2, yaw + h * w2
    d3 = min(max((target - st3) / tau, -rate), rate)
    x3, y3, w3 = v2 * math.cos(yaw3), v2 * math.sin(yaw3), v2 * math.tan(st3) * inv_l
    v4, st4, yaw4 = v + dt * a, st + dt * d3, yaw + dt * w3
    d4 = min(max((target - st4) / tau, -rate), rate)
    x4, y4, w4 = v4 * math.cos(yaw4), v4 * math.sin(yaw4), v4 * math.tan(st4) * inv_l
    w = dt / 6.0
    x[0] = px + w * (x1 + 2.0 * x2 + 2.0 * x3 + x4)
    x[1] = py + w * (y1 + 2.0 * y2 + 2.0 * y3 + y4)
    x[2] = yaw + w * (w1 + 2.0 * w2 + 2.0 * w3 + w4)
    x[3] = v + dt * a
    x[4] = st + w * (d1 + 2.0 * d2 + 2.0 * d3 + d4)


@_jit
def advance_held(
    k0: int,
    k_end: int,
    replanned: bool,
    state: FloatArray,
    X: FloatArray,
    seg: IntArray,
    frac: FloatArray,
    err: FloatArray,
    path_no: IntArray,
    new: NDArray[np.bool_],
    number: int,
    path: FloatArray,
    spacing: float,
    hints: IntArray,
    memo: FloatArray,
    mi: IntArray,
    model: int,
    veh: FloatArray,
    controller: int,
    ctl: FloatArray,
    speed: FloatArray,
    s_grid: FloatArray,
    v_grid: FloatArray,
    centre: FloatArray,
    ds: float,
    dt: float,
    stop: float,
    off_road: float,
    check_every: int,
    s_est: float,
) -> tuple[int, int, float]:
    """Steps ``k0 .. k_end - 1`` along the held ``path`` (rows ``s, x, y, heading,
    curvature``); returns the next step, an end code and the dead-reckoned station.

    ``state`` (the model's state vector) is advanced in place; ``X[k]``, ``seg[k]``,
    ``frac[k]``, ``err[k]``, ``path_no[k]`` (= ``number``, the path's) and ``new[k]`` are
    written for each step.
    ``replanned``: the path is new at ``k0`` (the controller's search restarts).
    ``hints = (loop, controller)``: the two searches' last segments; ``memo``, ``mi``: the
    path's locate memo (:meth:`planner.types.PlannedPath.locate`), read and written.
    ``speed = (gain, max_accel, set-point or NaN for the envelope s_grid, v_grid)``.
    ``centre`` rows ``x, y, nx, ny`` of the road's centre line at spacing ``ds``.
    """
    px, py, ph, pk = path[1], path[2], path[3], path[4]
    cx, cy, nx, ny = centre[0], centre[1], centre[2], centre[3]
    gain, a_max, v_const = speed[0], speed[1], speed[2]
    varying = math.isnan(v_const)
    dyn = model == DYNAMIC
    inv_l, lr_veh = veh[0], veh[5]
    work = np.empty((5, state.size))
    loop_hint, ctrl_hint = hints[0], hints[1]
    k = k0
    code = RUNNING
    while k < k_end:
        for j in range(state.size):
            X[k, j] = state[j]
        x, y, yaw, v = state[0], state[1], state[2], state[3]
        steer = state[state.size - 1]
        if dyn:
            vy_ra, r = state[4] - lr_veh * state[5], state[5]
        else:
            vy_ra, r = 0.0, v * math.tan(steer) * inv_l
        i, t, e = _locate(px, py, x, y, loop_hint, memo, mi)
        loop_hint = i
        seg[k], frac[k], err[k] = i, t, e
        first = replanned and k == k0
        path_no[k], new[k] = number, first
        h0 = 0 if first else ctrl_hint
        if controller == PURE_PURSUIT:
            wheelbase, la_gain, la_min = ctl[0], ctl[1], ctl[2]
            ci, _, _ = _locate(px, py, x, y, h0, memo, mi)
            ctrl_hint = ci
            ld = max(la_min, la_gain * v)
            tx, ty = _point_at_distance(px, py, spacing, x, y, ci, ld)
            alpha = _wrap(math.atan2(ty - y, tx - x) - yaw)
            command = math.atan(2.0 * wheelbase * math.sin(alpha) / ld)
        elif controller == STANLEY:
            wheelbase, s_gain, soft = ctl[0], ctl[1], ctl[2]
            fx = x + wheelbase * math.cos(yaw)
            fy = y + wheelbase * math.sin(yaw)
            ci, ct, cd = _locate(px, py, fx, fy, h0, memo, mi)
            ctrl_hint = ci
            heading = ph[ci] + ct * _wrap(ph[ci + 1] - ph[ci])
            command = _wrap(heading - yaw) + math.atan2(-s_gain * cd, soft + v)
        else:
            lr, g_ff = ctl[0], ctl[1]
            c, s = math.cos(yaw), math.sin(yaw)
            dynamic = controller == LQR_DYNAMIC
            rx, ry = (x + lr * c, y + lr * s) if dynamic else (x, y)
            ci, ct, cd = _locate(px, py, rx, ry, h0, memo, mi)
            ctrl_hint = ci
            e_psi = _wrap(yaw - (ph[ci] + ct * _wrap(ph[ci + 1] - ph[ci])))
            kappa = pk[ci] + ct * (pk[ci + 1] - pk[ci])
            if dynamic:
                vy_cg = vy_ra + lr * r
                e_dot = vy_cg + v * e_psi
                e_psi_dot = r - v * kappa
                fb = (
                    ctl[2] * cd
                    + ctl[3] * e_dot
                    + ctl[4] * e_psi
                    + ctl[5] * e_psi_dot
                    + ctl[6] * steer
                )
            else:
                fb = ctl[2] * cd + ctl[3] * e_psi + ctl[4] * steer
            command = g_ff * kappa - fb
        v_set = np.interp(s_est, s_grid, v_grid) if varying else v_const
        accel = gain * (v_set - v)
        accel = a_max if accel > a_max else -a_max if accel < -a_max else accel
        if dyn:
            _dynamic_rk4(state, command, accel, veh, dt, work)
        else:
            _kinematic_rk4(state, command, accel, veh, dt)
        s_est += v * dt
        k += 1
        if (k - 1) % check_every == 0:
            s_new, d_new, found = _locate_near(cx, cy, nx, ny, ds, state[0], state[1], s_est)
            if not found:
                code = FAR
                break
            s_est = s_new
            if s_est >= stop:
                code = STOP
                break
            if abs(d_new) > off_road:
                code = LEFT_ROAD
                break
    hints[0], hints[1] = loop_hint, ctrl_hint
    return k, code, s_est


def kernels_cached() -> bool:
    """Whether this machine has the fast path's compiled code cached; if not, the first run
    compiles it (about 10 s, once). Reads numba's cache index (a numba without it: True)."""
    try:
        return os.path.exists(advance_held._cache._cache_file._index_path)
    except AttributeError:
        return True


def _holds(planner: Any) -> bool:
    """Whether ``planner`` says how long it holds its path, for the ``plan`` it runs: the
    class that defines ``plan`` defines ``held_until`` too (a subclass that overrides only
    ``plan`` inherits a ``held_until`` that does not describe it: the Python path)."""
    mro = type(planner).__mro__
    owner = next((c for c in mro if "plan" in vars(c)), None)
    return owner is not None and "held_until" in vars(owner)


class FastPath:
    """The compiled path of one :class:`sim.run.loop.Simulation`: its parts as arrays,
    and :meth:`advance`, the loop that calls the planner in Python on the steps it must
    and :func:`advance_held` for the steps between."""

    def __init__(
        self, sim: Any, controller: int, ctl: FloatArray, model: int, veh: FloatArray, every: int
    ) -> None:
        self.sim, self.controller, self.ctl, self.model, self.veh = sim, controller, ctl, model, veh
        self.check_every = every
        c = sim.road.centre
        self.centre = np.stack([c.x, c.y, c.nx, c.ny])
        self.ds = float(c.ds)
        sp, grid = sim.speed, sim.speed_grid
        self.speed = np.array([sp.gain, sp.max_accel, math.nan if grid else sp.value])
        if grid is None:
            grid = (np.zeros(1), np.zeros(1))
        self.s_grid: FloatArray = grid[0]
        self.v_grid: FloatArray = grid[1]

    @classmethod
    def build(
        cls, sim: Any, planner: Any, controller: Any, model: Any, p: Any, every: int
    ) -> FastPath | None:
        """The fast path of ``sim``, or None where a part needs Python every step.
        ``every``: steps between the checks of the station against the road."""
        from controllers.lqr import LQR
        from controllers.pure_pursuit import PurePursuit
        from controllers.stanley import Stanley
        from sim.world.vehicle import MODELS

        name = str(model.name)
        if not _holds(planner) or MODELS.get(name) is not model:
            return None
        kind = type(controller)
        if kind is PurePursuit:
            c = controller.params
            code, ctl = PURE_PURSUIT, [controller.wheelbase, c.lookahead_gain, c.min_lookahead]
        elif kind is Stanley:
            c = controller.params
            code, ctl = STANLEY, [controller.wheelbase, c.gain, c.softening]
        elif kind is LQR:
            code = LQR_DYNAMIC if controller.model == "dynamic" else LQR_KINEMATIC
            ctl = [controller._lr, controller._g_ff, *controller._k]
        else:
            return None
        veh = [1.0 / p.wheelbase, p.steer_time_constant, p.max_steer_rate, p.max_steer, p.lf]
        veh += [p.lr, p.cornering_stiffness_front, p.cornering_stiffness_rear, p.mass]
        veh += [p.yaw_inertia]
        m = KINEMATIC if name == "kinematic" else DYNAMIC
        return cls(sim, code, np.array(ctl, dtype=float), m, np.array(veh, dtype=float), every)

    def advance(self, last: int) -> str:
        """Steps up to ``last``; returns the end reason ("" while running)."""
        sim = self.sim
        planner, controller, read, measure = sim.planner, sim.controller, sim._read, sim._measure
        current, paths = sim._current, sim._paths
        road, stop = sim.road, sim.stop
        off_road = sim.off_road
        k, path, hint, s_est = sim.k, sim._path, sim._hint, sim._s_est
        st = np.array(sim.state, dtype=float)
        hints = np.zeros(2, dtype=np.int64)
        path_no = len(paths) - 1
        end = ""
        while k < last:
            if k >= sim._seg.size:
                sim._reserve(k + 1)
            sim._X[k] = st
            current[0] = k
            state = tuple(st.tolist())
            step = planner.plan(k, read(state), measure)
            if step.path is not path:
                path, hint = step.path, 0
                paths.append(path)
                path_no += 1
            k_end = min(max(planner.held_until(k + 1), k + 1), last)
            if k_end > sim._seg.size:
                sim._reserve(k_end)
            hints[0], hints[1] = hint, controller._hint
            k_new, code, s_est = advance_held(
                k, k_end, step.replanned, st, sim._X, sim._seg, sim._frac, sim._err,
                sim._path_no, sim._new, path_no,
                path.rows, path._spacing, hints, path._memo, path._memo_i, self.model,
                self.veh, self.controller, self.ctl, self.speed, self.s_grid, self.v_grid,
                self.centre, self.ds, sim.dt, stop, off_road, self.check_every, s_est,
            )  # fmt: skip
            hint, controller._hint = hints.tolist()
            k = k_new
            if code == FAR:  # the car is far from where it was: the road's tree search
                s_est, d_est = road.centre.locate_near(float(st[0]), float(st[1]), s_est)
                code = STOP if s_est >= stop else LEFT_ROAD if abs(d_est) > off_road else RUNNING
            if code == STOP:
                end = "stop"
            elif code == LEFT_ROAD:
                end = "left_road"
            else:
                sim._timeout(k - 1)
            if end:
                break
        sim.k, sim.state, sim._path, sim._hint, sim._s_est = (
            k,
            tuple(st.tolist()),
            path,
            hint,
            s_est,
        )
        return end

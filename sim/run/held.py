"""The held-path kernel: the steps along a held path in one kernel call (the loop's
compiled fast path, :mod:`sim.run.fast`).

It restates no rule: each step calls the functions the per-step Python path calls
(:meth:`sim.run.loop.Simulation.advance`), in the same order, so the two give the same
record bit for bit:

1. record the state; locate the rear axle on the path (:func:`planner.kernels.locate_py`,
   through the path's one-query memo);
2. the controller's law (:data:`controllers.laws.LAWS`, the law's number and parameters from the
   controller's :class:`planner.types.KernelSpec`) and the speed law
   (:func:`controllers.laws.speed_law`);
3. the grip the step asks of the road (:func:`sim.world.vehicle.kinematic_grip` or
   ``dynamic_grip``, :func:`sim.run.step.sliding`), the model's step
   (:func:`sim.world.vehicle.kinematic_step` or ``dynamic_step``: :data:`MODELS`, by the
   model's ``KernelSpec``), the dead-reckoned station and, every
   ``STOP_CHECK_EVERY`` steps, the station against the road's centre line
   (:func:`sim.world.polyline.locate_near_py`, :func:`sim.run.step.road_check`).

The held kernel (:func:`held_kernel` of a law and a model) is
``advance_held(k0, k_end, replanned, state, X, seg, frac, err, path_no, new, grip, at,
number, rows, spacing, hints, memo, mi, veh, ctl, speed, s_grid, v_grid, a_grid, centre,
ds, dt, stop, lane, check, check_every, slide_steps, s_est) -> (k, code, s_est)``:
steps ``k0 .. k_end - 1`` along the held path (``rows``: ``s, x, y, heading,
curvature``); returns the next step, an end code and the dead-reckoned station.

``state`` (the model's state vector) is advanced in place; ``X[k]``, ``seg[k]``,
``frac[k]``, ``err[k]``, ``path_no[k]`` (= ``number``, the path's), ``new[k]`` and
``grip[k]`` are written for each step (:class:`sim.run.step.Record`).
``replanned``: the path is new at ``k0`` (the controller's search restarts).
``hints = (loop, controller, slide)``: the two searches' last segments and the steps
beyond grip so far (:func:`sim.run.step.sliding`; ``slide_steps`` of them end the run
with ``BEYOND_GRIP``); ``memo``, ``mi``: the path's locate memo
(:meth:`planner.types.PlannedPath.locate`), read and written. ``veh`` and ``ctl``: the
model's and the controller's ``KernelSpec`` parameters. ``speed = (gain, max_accel,
set-point or NaN for the envelope s_grid, v_grid)``, the envelope's feed-forward
acceleration ``a_grid`` (:func:`controllers.laws.speed_law`). ``centre`` rows ``x, y,
nx, ny`` of the road's centre line at spacing ``ds``; ``lane`` its rows of
:meth:`sim.world.road.Road.lane_rows`; ``check = (body half width, left border is the
road's edge, farthest station found)``, the last written at each road check
(:func:`sim.run.step.road_check`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

from controllers.laws import LAWS, speed_law
from planner.jit import kernel
from planner.kernels import (
    locate_py,
    wrap,
)
from sim.run.step import (
    BEYOND_GRIP,
    FAR,
    RUNNING,
    interp_pair,
    lane_at,
    road_check,
    sliding,
)
from sim.world.polyline import locate_near_py
from sim.world.vehicle import (
    DYNAMIC_KIND,
    KINEMATIC_KIND,
    dynamic_grip,
    dynamic_step,
    kinematic_grip,
    kinematic_step,
)
from sim.world.vehicle import kinematic_yaw_rate as _yaw_rate

if TYPE_CHECKING:
    pass

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _record_kinematic(
    k: int, state: FloatArray, X: FloatArray, veh: FloatArray
) -> tuple[float, float, float, float, float, float, float]:
    """Records the kinematic model's ``state`` in ``X[k]``; returns x, y, yaw, v, steer
    and the reader's vy, r (:meth:`sim.world.vehicle.VehicleModel.reader`)."""
    for j in range(5):
        X[k, j] = state[j]
    x, y, yaw, v, steer = state[0], state[1], state[2], state[3], state[4]
    return x, y, yaw, v, steer, 0.0, _yaw_rate(v, steer, veh[0])


def _record_dynamic(
    k: int, state: FloatArray, X: FloatArray, veh: FloatArray
) -> tuple[float, float, float, float, float, float, float]:
    """:func:`_record_kinematic` of the dynamic model's state."""
    for j in range(7):
        X[k, j] = state[j]
    return state[0], state[1], state[2], state[3], state[6], state[4] - veh[5] * state[5], state[5]


def _step_kinematic(
    state: FloatArray, command: float, accel: float, veh: FloatArray, dt: float
) -> None:
    """Advances the kinematic model's ``state`` in place by one step."""
    state[0], state[1], state[2], state[3], state[4] = kinematic_step(
        state, command, accel, veh, dt
    )


def _step_dynamic(
    state: FloatArray, command: float, accel: float, veh: FloatArray, dt: float
) -> None:
    """Advances the dynamic model's ``state`` in place by one step."""
    state[0], state[1], state[2], state[3], state[4], state[5], state[6] = dynamic_step(
        state, command, accel, veh, dt
    )


#: an interpreted run checks every this many kernel calls whether the compiled kernels
#: are ready (planner.jit.refresh: one file check; the two tiers give the same numbers)
RECHECK_EVERY = 64
#: each built-in model's record, grip demand and step, by its number (sim.world.vehicle)
MODELS: dict[int, tuple[Callable[..., Any], ...]] = {
    KINEMATIC_KIND: (register_jitable(_record_kinematic), kinematic_grip,
                     register_jitable(_step_kinematic)),
    DYNAMIC_KIND: (register_jitable(_record_dynamic), dynamic_grip,
                   register_jitable(_step_dynamic)),
}  # fmt: skip


@functools.cache
def held_kernel(law: int, model: int) -> Callable[..., tuple[int, int, float]]:
    """The held-path loop of one steering law and one model (:data:`controllers.laws.LAWS`,
    :data:`MODELS`), a kernel compiled on first use and cached: a run compiles only the law
    and the model it drives (one kernel of every law and model inlined took 7 s).

    Its arguments are in this module's docstring.
    """
    steer_law = LAWS[law]
    record, grip_of, step_model = MODELS[model]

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
        grip: FloatArray,
        at: FloatArray,
        number: int,
        rows: FloatArray,
        spacing: float,
        hints: IntArray,
        memo: FloatArray,
        mi: IntArray,
        veh: FloatArray,
        ctl: FloatArray,
        speed: FloatArray,
        s_grid: FloatArray,
        v_grid: FloatArray,
        a_grid: FloatArray,
        centre: FloatArray,
        ds: float,
        dt: float,
        stop: float,
        lane: FloatArray,
        check: FloatArray,
        check_every: int,
        slide_steps: int,
        s_est: float,
    ) -> tuple[int, int, float]:
        px, py, ph, pk = rows[1], rows[2], rows[3], rows[4]
        cx, cy, nx, ny = centre[0], centre[1], centre[2], centre[3]
        gain, a_max, v_const = speed[0], speed[1], speed[2]
        varying = math.isnan(v_const)
        loop_hint, ctrl_hint, slide = hints[0], hints[1], hints[2]
        k = k0
        code = RUNNING
        while k < k_end:
            x, y, yaw, v, steer, vy, r = record(k, state, X, veh)
            i, t, e = locate_py(px, py, x, y, loop_hint, memo, mi)
            loop_hint = i
            seg[k], frac[k], err[k] = i, t, e
            at[k, 0] = px[i] + t * (px[i + 1] - px[i])  # the path's point there
            at[k, 1] = py[i] + t * (py[i + 1] - py[i])
            at[k, 2] = ph[i] + t * wrap(ph[i + 1] - ph[i])
            at[k, 3] = pk[i] + t * (pk[i + 1] - pk[i])
            first = replanned and k == k0
            path_no[k], new[k] = number, first
            h0 = 0 if first else ctrl_hint
            command, ctrl_hint = steer_law(
                ctl, x, y, yaw, v, vy, r, steer, px, py, ph, pk, spacing, h0, memo, mi
            )
            if varying:
                v_set, feed = interp_pair(s_est, s_grid, v_grid, a_grid)
            else:
                v_set, feed = v_const, 0.0
            accel = speed_law(v, v_set, feed, gain, a_max)
            demand = grip_of(state, accel, veh)
            grip[k] = demand
            slide = sliding(demand, slide)
            step_model(state, command, accel, veh, dt)
            s_est += v * dt
            k += 1
            if slide >= slide_steps:
                code = BEYOND_GRIP
                break
            if (k - 1) % check_every == 0:
                code, s_est = _check_road(state, s_est, cx, cy, nx, ny, ds, stop, lane, check)
                if code != RUNNING:
                    break
        hints[0], hints[1], hints[2] = loop_hint, ctrl_hint, slide
        return k, code, s_est

    # a name of its own: numba keeps each function's compiled code under its name (one
    # index of six closures, compiled by two processes at once, could mix them up)
    name = f"advance_held_{law}_{model}"
    advance_held.__name__ = name
    advance_held.__qualname__ = f"held_kernel.<locals>.{name}"
    held = kernel(advance_held)
    held.rebuild = (held_kernel, (law, model))  # type: ignore[attr-defined]
    return held



@register_jitable
def _check_road(
    state: FloatArray, s_est: float, cx: FloatArray, cy: FloatArray, nx: FloatArray,
    ny: FloatArray, ds: float, stop: float, lane: FloatArray, check: FloatArray,
) -> tuple[int, float]:  # fmt: skip
    """Checks the car against its lane (:func:`check_lane`); returns the end code and the
    station."""
    s_new, d_new, found = locate_near_py(cx, cy, nx, ny, ds, state[0], state[1], s_est)
    if not found:
        return FAR, s_est
    return check_lane(s_new, d_new, stop, ds, lane, check), s_new


@register_jitable
def check_lane(
    s: float, d: float, stop: float, ds: float, lane: FloatArray, check: FloatArray
) -> int:
    """:func:`sim.run.step.road_check` of the car at ``(s, d)`` against its lane at ``s``;
    the farthest station found (``check[2]``) moves on to ``s``."""
    half, right_edge = lane_at(s, ds, lane)
    code = road_check(s, d, stop, half, check[0], check[1] > 0.5, right_edge, check[2])
    check[2] = max(check[2], s)
    return code

"""The loop's compiled fast path: the steps along a held path in one kernel call.

Between two replans a planner holds its path; following it with a controller and a
vehicle model that have compiled steps is then a pure function of the state.
:func:`held_kernel` does those steps in one kernel call (compiled by numba, or interpreted
while it compiles: :mod:`planner.jit`). It restates no rule: each step
calls the functions the per-step Python path calls (:meth:`sim.run.loop.Simulation.advance`),
in the same order, so the two give the same record bit for bit (a test runs every shipped
scenario both ways):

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

How the fast path learns about a part: a controller's ``kernel()`` and a model's
``kernel(vehicle)`` give a :class:`planner.types.KernelSpec` (a number and a parameter
tuple); a planner's ``held_until(k)`` says how long it holds its path. A part without
these (a user's controller or model, a planner that cannot say), or SUMO traffic, keeps
the per-step Python path. :class:`FastPath` calls the planner in Python on the steps it
must and answers a road search the kernel gives up on (``FAR``: the tree) between calls.

Where the replans themselves can run compiled, they do (:func:`replan_kernel`): a planner
whose ``compiled_replan(view_range)`` gives a :class:`planner.ldm.ReplanSpec` (the
mid-lane's g2 plan, no triggers) and a camera whose ``compiled_camera()`` gives a
:class:`sim.world.sensor.CameraSpec` (no noise, dropouts, preview or oncoming check).
One call then makes up to :data:`REPLAN_CHUNK` cycles: the camera's fit, the plan and the
held steps, through the functions Python calls (the same record, bit for bit; a 40 km
mid-lane run spent a third of its time in the Python between them). The planner and the
camera take over what it made (their ``adopt``). A cycle the kernel cannot make the
way Python would (the camera lost its place or must shorten its fit, the plan failed) is
left to Python, the next one is the kernel's again.

The held kernel (:func:`held_kernel` of a law and a model) is
``advance_held(k0, k_end, replanned, state, X, seg, frac, err, path_no, new, grip,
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
import types
from collections.abc import Callable
from itertools import pairwise
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

from controllers.base import Controller
from controllers.laws import LAWS, speed_law
from planner.jit import Kernel, kernel, refresh, tier
from planner.kernels import NO_PATH, locate_py, midlane_plan, midlane_plan_py
from planner.types import KernelSpec, LaneModel, PlannedPath, Planner, VehicleState
from sim.config.world import SpeedConfig, VehicleParams
from sim.run.step import (
    BEYOND_GRIP,
    END_REASONS,
    FAR,
    RUNNING,
    Cursor,
    Record,
    grip_steps,
    interp,
    lane_at,
    road_check,
    sliding,
)
from sim.world.polyline import Polyline, locate_near_py
from sim.world.sensor import CameraSpec, LaneSensor, _camera, camera_py
from sim.world.vehicle import (
    DYNAMIC_KIND,
    KINEMATIC_KIND,
    VehicleModel,
    dynamic_grip,
    dynamic_step,
    kinematic_grip,
    kinematic_step,
)
from sim.world.vehicle import kinematic_yaw_rate as _yaw_rate

if TYPE_CHECKING:
    from planner.ldm import ReplanSpec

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


#: the code of a cycle's step the compiled replans leave to Python (replan_kernel)
IN_PYTHON = -1
#: replans in one call of the compiled replans (the run's deadline is checked between)
REPLAN_CHUNK = 64
#: the columns of a run's first path, about (the first call of the compiled replans),
#: and the columns more than the last path's a path may have (a longer one is Python's)
FIRST_WIDTH, STORE_SLACK = 256, 16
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
            first = replanned and k == k0
            path_no[k], new[k] = number, first
            h0 = 0 if first else ctrl_hint
            command, ctrl_hint = steer_law(
                ctl, x, y, yaw, v, vy, r, steer, px, py, ph, pk, spacing, h0, memo, mi
            )
            if varying:
                v_set, feed = interp(s_est, s_grid, v_grid), interp(s_est, s_grid, a_grid)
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


@functools.cache
def replan_kernel(law: int, model: int) -> Callable[..., tuple[Any, ...]]:
    """:func:`held_kernel`'s loop with the replans in it, for a planner and a camera that
    say how (:meth:`planner.ldm.LDMPlanner.compiled_replan`,
    :meth:`sim.world.sensor.LaneSensor.compiled_camera`): at each cycle's step the
    camera's fit (:func:`sim.world.sensor.camera_py`) and the mid-lane's g2 plan
    (:func:`planner.kernels.midlane_plan_py`), the calls :meth:`LaneSensor.measure` and
    :meth:`LDMPlanner.plan` make, in their order, then the held steps; up to ``chunk``
    replans a call (:meth:`FastPath._replans` hands the parts what they made).

    ``advance_replanning(k, last, chunk, state, X .. grip, number, rows, hints, memo, mi,
    has_path, hint, veh .. s_est, <a CameraSpec>, s_hint, distances, period,
    transition, spacing, store, ends, kappas) -> (k, code, s_est, n, s_hint, k_plan,
    rows, memo, mi, coef, rms)`` (the held kernel's arguments as in this module's
    docstring): ``k`` a cycle's step, ``rows, memo, mi`` the path being followed
    (``has_path`` False: none yet, the car's motion). Each new path's rows go to
    ``store`` (columns ``ends[i] .. ends[i + 1]``), its nodes' curvatures to ``kappas[i]``.
    Returns the ``n`` paths made (the last one's ``rows, memo, mi``, planned at
    ``k_plan``), the camera's last station and cubics, and ``code``: the held steps'
    end code, or :data:`IN_PYTHON` at cycle step ``k`` where the step needs Python (the
    camera lost its place or its fit is to be shortened, the plan failed, ``store`` is
    full): nothing of that step is taken over, and Python makes it as it would.
    """
    held = held_kernel(law, model)
    name = f"advance_replanning_{law}_{model}"  # a name of its own (held_kernel's note)
    calls = {"_RECORD": MODELS[model][0]}
    compiled = _with_calls(name, {
        **calls, "_HELD": _tier(held, "compiled"), "_CAMERA": _tier(_camera, "compiled"),
        "_PLAN": _tier(midlane_plan, "compiled"),
    })  # fmt: skip
    interpreted = _with_calls(name, {
        **calls, "_HELD": _tier(held, "py_func"), "_CAMERA": camera_py, "_PLAN": midlane_plan_py,
    })  # fmt: skip
    fused = Kernel(compiled, py_func=interpreted)
    fused.rebuild = (replan_kernel, (law, model))
    return cast(Callable[..., tuple[Any, ...]], fused)


def _tier(k: object, which: str) -> Callable[..., Any]:
    """A kernel's function of one tier (:class:`planner.jit.Kernel`: ``compiled`` or
    ``py_func``)."""
    return cast(Callable[..., Any], getattr(k, which))


def _with_calls(name: str, calls: dict[str, Any]) -> Callable[..., tuple[Any, ...]]:
    """:func:`_advance_replanning` of its own name, calling the functions ``calls`` names.

    They are its globals, not a closure's: numba compiles a call of a compiled kernel as
    a call (not that kernel's source again: a compile of seconds less), and keys its
    disk cache by the code and what a closure holds (a compiled kernel pickles with a
    name new in each process: never found again)."""
    fn = types.FunctionType(_advance_replanning.__code__, {**globals(), **calls}, name)
    fn.__qualname__ = f"replan_kernel.<locals>.{name}"
    fn.__doc__ = _advance_replanning.__doc__
    return fn


def _unset(*args: Any) -> Any:
    """The calls of :func:`_advance_replanning` itself: set in each of its copies
    (:func:`_with_calls`), the only ones that run."""
    raise RuntimeError("_advance_replanning runs only as a copy of replan_kernel's")


_RECORD = _CAMERA = _PLAN = _HELD = _unset


def _advance_replanning(
    k: int, last: int, chunk: int, state: FloatArray, X: FloatArray, seg: IntArray,
    frac: FloatArray, err: FloatArray, path_no: IntArray, new: NDArray[np.bool_],
    grip: FloatArray, number: int, rows: FloatArray, hints: IntArray, memo: FloatArray,
    mi: IntArray, has_path: bool, hint: int, veh: FloatArray, ctl: FloatArray,
    speed: FloatArray, s_grid: FloatArray, v_grid: FloatArray, a_grid: FloatArray,
    centre: FloatArray, ds: float, dt: float, stop: float, lane: FloatArray,
    check: FloatArray, check_every: int, slide_steps: int, s_est: float, lx: FloatArray,
    ly: FloatArray, lnx: FloatArray, lny: FloatArray, lds: float, halves: FloatArray,
    count: int, stride: int, weights: FloatArray, view: float, max_fit_error: float,
    latency: int, s_hint: float, distances: FloatArray, period: int, transition: float,
    spacing: float, store: FloatArray, ends: IntArray, kappas: FloatArray,
) -> tuple[Any, ...]:  # fmt: skip
    n, used, k_plan, code = 0, ends[0], k, RUNNING
    coef, rms = np.zeros((3, 4)), np.zeros(3)
    while k < last and n < chunk:
        # LaneSensor.measure: the pose `latency` steps ago (the record's), its fit
        x, y, yaw, v, _, _, r = _RECORD(k, state, X, veh)
        j = max(k - latency, 0)
        found, s0, _, c, rm, worst = _CAMERA(
            lx, ly, lnx, lny, lds, halves, s_hint, count, stride, X[j, 0], X[j, 1],
            X[j, 2], weights, view,
        )  # fmt: skip
        if not found or worst > max_fit_error:  # the tree search, a shortened fit
            code = IN_PYTHON
            break
        # LDMPlanner._zero_g2 from the path being followed (or the car's motion); the
        # arguments of a value numba would take as a constant are variables: one
        # compile of each call, shared with Python's
        failed, out, kappa, _ = _PLAN(
            rows, has_path, x, y, yaw, v, r, hint, memo, mi, c[0], view, distances,
            v * transition, spacing,
        )  # fmt: skip
        m = out.shape[1]
        if failed != 0 or used + m > store.shape[1]:  # a failure's fallback: Python's
            code = IN_PYTHON
            break
        for i in range(5):  # loops: numba's slice assignment takes seconds to compile
            for col in range(m):
                store[i, used + col] = out[i, col]
        for i in range(kappa.size):
            kappas[n, i] = kappa[i]
        used += m
        ends[n + 1] = used
        n, k_plan, s_hint, coef, rms = n + 1, k, s0, c, rm
        rows, memo, mi, has_path = out, np.zeros(5), np.zeros(1, dtype=np.int64), True
        number += 1
        k_end = -(-(k + 1) // period) * period  # held_until(k + 1)
        k_end = last if k_end > last else k_end
        hints[0] = 0  # a new path: the loop's search from its start
        k, code, s_est = _HELD(
            k, k_end, has_path, state, X, seg, frac, err, path_no, new, grip, number, rows,
            max(out[0, m - 1] / max(m - 1, 1), 1e-9), hints, memo, mi, veh, ctl, speed,
            s_grid, v_grid, a_grid, centre, ds, dt, stop, lane, check, check_every,
            slide_steps, s_est,
        )  # fmt: skip
        if code != RUNNING:
            break
    return k, code, s_est, n, s_hint, k_plan, rows, memo, mi, coef, rms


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


def defines_together(part: object, method: str, companion: str) -> bool:
    """Whether the class of ``part`` that defines ``method`` defines ``companion`` too (a
    subclass that overrides only ``method`` inherits a ``companion`` that does not
    describe it: the Python path)."""
    owner = next((c for c in type(part).__mro__ if method in vars(c)), None)
    return owner is not None and companion in vars(owner)


def controller_kernel(controller: Controller) -> KernelSpec | None:
    """The compiled law a controller's ``steer`` runs (its ``kernel()``), or None."""
    if not defines_together(controller, "steer", "kernel") or not hasattr(controller, "hint"):
        return None
    spec = controller.kernel()  # type: ignore[attr-defined]
    return spec if isinstance(spec, KernelSpec) else None


class FastPath:
    """The compiled path of one run: its parts as arrays, and :meth:`advance`, the loop that
    calls the planner in Python on the steps it must and :func:`advance_held` for the
    steps between."""

    def __init__(
        self,
        planner: Planner,
        controller: Controller,
        law: KernelSpec,
        model: KernelSpec,
        *,
        read: Callable[[tuple[float, ...]], VehicleState],
        measure: Callable[[], LaneModel],
        centre: Polyline,
        speed: SpeedConfig,
        speed_grid: tuple[FloatArray, ...] | None,
        dt: float,
        stop: float,
        lane: FloatArray,
        body: float,
        left_edge: bool,
        check_every: int,
        check_deadline: Callable[[int], None],
        sensor: LaneSensor | None = None,
    ) -> None:
        self.planner, self.controller = planner, controller
        self.kernel = held_kernel(law.kind, model.kind)
        # the replans in the kernel too, where the planner and the camera can say how
        self.camera: CameraSpec | None = None
        if sensor is not None and defines_together(planner, "plan", "compiled_replan"):
            self.camera = sensor.compiled_camera()
        self.sensor = sensor
        self.fused = replan_kernel(law.kind, model.kind) if self.camera is not None else None
        self.ctl, self.veh = law.array, model.array
        self.read, self.measure, self.line = read, measure, centre
        self.centre = np.stack([centre.x, centre.y, centre.nx, centre.ny])
        self.ds = float(centre.ds)
        self.speed = np.array(
            [speed.gain, speed.max_accel, math.nan if speed_grid else speed.value]
        )
        grid = speed_grid or (np.zeros(1), np.zeros(1), np.zeros(1))
        self.s_grid, self.v_grid, self.a_grid = grid
        self.dt, self.stop, self.lane, self.check_every = dt, stop, lane, check_every
        self.body, self.left_edge = body, left_edge
        self.slide_steps = grip_steps(dt)
        self.check_deadline = check_deadline

    @classmethod
    def build(
        cls,
        planner: Planner,
        controller: Controller,
        model: VehicleModel,
        vehicle: VehicleParams,
        **parts: Any,
    ) -> FastPath | None:
        """The fast path of these parts, or None where one needs Python every step: a
        planner without ``held_until``, a controller without ``kernel()``, a model
        without a compiled step. ``parts``: the rest of :meth:`__init__`'s arguments."""
        law = controller_kernel(controller)
        spec = model.kernel(vehicle)
        if law is None or spec is None or not defines_together(planner, "plan", "held_until"):
            return None
        if law.kind not in LAWS or spec.kind not in MODELS:
            return None
        return cls(planner, controller, law, spec, **parts)

    def advance(self, at: Cursor, record: Record, paths: list[PlannedPath], last: int) -> str:
        """Steps from ``at`` up to ``last``, written into ``record`` (new paths appended to
        ``paths``); ``at`` is left where the steps stopped. Returns the end reason ("" while
        running)."""
        planner, controller, read, measure = self.planner, self.controller, self.read, self.measure
        holds: Callable[[int], int] = planner.held_until  # type: ignore[attr-defined]
        plan, kernel = planner.plan, self.kernel
        k, path, hint, s_est = at.k, at.path, at.hint, at.s_est
        st = np.array(at.state, dtype=float)
        hints = np.zeros(3, dtype=np.int64)
        hints[2] = at.slide
        check = np.array([self.body, float(self.left_edge), at.s_prev])
        # the kernel's arguments that stay the same through this call
        tail = (self.veh, self.ctl, self.speed, self.s_grid, self.v_grid, self.a_grid,
                self.centre, self.ds, self.dt, self.stop, self.lane, check, self.check_every,
                self.slide_steps)  # fmt: skip
        rec = record.arrays()
        path_no = len(paths) - 1
        end = ""
        calls = 0
        fused, period = self.fused is not None, 0
        while k < last:
            calls += 1
            if calls % RECHECK_EVERY == 0 and tier() == "interpreted":
                refresh()  # compiled from here on if the background compile is done
            if fused and (period == 0 or k % period == 0):
                spec = planner.compiled_replan(self.camera.view)  # type: ignore[attr-defined,union-attr]
                fused, period = spec is not None, spec.period if spec is not None else 0
                if spec is not None and k % period == 0:
                    hints[0], hints[1] = hint, controller.hint  # type: ignore[attr-defined]
                    k, code, s_est, path, path_no = self._replans(
                        spec, k, last, st, record, paths, path, path_no, hints, check, s_est,
                        tail,
                    )  # fmt: skip
                    rec = record.arrays()
                    hint, controller.hint, _ = hints.tolist()  # type: ignore[attr-defined]
                    if code != IN_PYTHON:  # else this step is Python's, as below
                        code, s_est = self._far(code, st, s_est, check)
                        if code != RUNNING:
                            end = END_REASONS[code]
                            break
                        self.check_deadline(k - 1)
                        continue
            if k >= rec[0].shape[0]:
                record.reserve(k + 1)
                rec = record.arrays()
            rec[0][k] = st
            at.k = k  # the step the camera measures at
            step = plan(k, read(tuple(st.tolist())), measure)
            if step.path is not path:
                path, hint = step.path, 0
                paths.append(path)
                path_no += 1
            assert path is not None
            k_end = holds(k + 1)
            k_end = last if k_end > last else k + 1 if k_end <= k else k_end
            if k_end > rec[0].shape[0]:
                record.reserve(k_end)
                rec = record.arrays()
            hints[0], hints[1] = hint, controller.hint  # type: ignore[attr-defined]
            k, code, s_est = kernel(
                k, k_end, step.replanned, st, *rec, path_no, path.rows, path.spacing, hints,
                path.memo, path.memo_segment, *tail, s_est,
            )  # fmt: skip
            hint, controller.hint, _ = hints.tolist()  # type: ignore[attr-defined]
            code, s_est = self._far(code, st, s_est, check)
            if code != RUNNING:
                end = END_REASONS[code]
                break
            self.check_deadline(k - 1)
        at.k, at.state, at.path, at.hint, at.s_est = k, tuple(st.tolist()), path, hint, s_est
        at.slide, at.s_prev = int(hints[2]), float(check[2])
        return end

    def _far(
        self, code: int, st: FloatArray, s_est: float, check: FloatArray
    ) -> tuple[int, float]:
        """A kernel's end ``code`` and station, the road's tree search answering ``FAR``
        (the car is far from where it was)."""
        if code != FAR:
            return code, s_est
        s_est, d_est = self.line.locate_near(float(st[0]), float(st[1]), s_est)
        return check_lane(s_est, d_est, self.stop, self.ds, self.lane, check), s_est

    def _replans(
        self,
        spec: ReplanSpec,
        k: int,
        last: int,
        st: FloatArray,
        record: Record,
        paths: list[PlannedPath],
        path: PlannedPath | None,
        path_no: int,
        hints: IntArray,
        check: FloatArray,
        s_est: float,
        tail: tuple[Any, ...],
    ) -> tuple[int, int, float, PlannedPath | None, int]:
        """The compiled replans (:func:`replan_kernel`) from cycle step ``k``, their paths
        appended to ``paths`` and taken over by the planner and the camera. Returns the
        next step, the end code, the station, the path followed and its number."""
        camera, sensor = self.camera, self.sensor
        assert camera is not None and sensor is not None
        chunk = min(REPLAN_CHUNK, -(-(last - k) // spec.period))
        reach = min(last, k + chunk * spec.period)
        if reach > record.size:
            record.reserve(reach)
        rows, memo, mi = NO_PATH if path is None else (path.rows, path.memo, path.memo_segment)
        # a path's columns, about (a longer one is Python's; the first plan's: a guess)
        width = (rows.shape[1] if path is not None else FIRST_WIDTH) + STORE_SLACK
        store = np.empty((5, chunk * width))
        ends = np.zeros(chunk + 1, dtype=np.int64)
        kappas = np.empty((chunk, spec.distances.size))
        k, code, s_est, n, s_hint, k_plan, rows, memo, mi, coef, rms = self.fused(  # type: ignore[misc]
            k, last, chunk, st, *record.arrays(), path_no, rows, hints, memo, mi,
            path is not None, 0, *tail, s_est, *camera, sensor.station_hint, spec.distances,
            spec.period, spec.transition, spec.spacing, store, ends, kappas,
        )  # fmt: skip
        if n == 0:
            return k, code, s_est, path, path_no
        bounds = ends.tolist()
        paths.extend(PlannedPath.from_rows(store[:, a:b]) for a, b in pairwise(bounds[:n]))
        path = PlannedPath.from_rows(rows)
        path.memo[:], path.memo_segment[:] = memo, mi
        paths.append(path)
        self.planner.adopt(path, kappas[n - 1].copy(), n, spec.pulled)  # type: ignore[attr-defined]
        seen = record.X[max(k_plan - camera.latency, 0)]
        sensor.adopt(n, s_hint, coef, rms, k_plan, float(seen[3]))
        return k, code, s_est, path, path_no + n

"""The loop's replans compiled (:mod:`sim.run.fast`): a cycle's camera fit, plan and held
steps in kernels, where the planner and the camera say how.

A planner whose ``compiled_replan(view_range)`` gives a :class:`planner.ldm.ReplanSpec`
and a camera whose ``compiled_camera()`` gives a :class:`sim.world.sensor.CameraSpec`
(no noise, dropouts, preview or oncoming check) have their cycles made here, through the
functions Python calls, in its order (the same record, bit for bit):

- ``"g2"`` (the mid-lane's g2 path: :func:`replan_kernel`, :func:`g2_replans`): one call
  makes up to :data:`REPLAN_CHUNK` cycles, the camera's fit, the plan and the held steps
  (a 40 km mid-lane run spent a third of its time in the Python between them);
- ``"g1"`` (the paper's path: :func:`g1_kernel`, :func:`g1_replans`): one call a cycle,
  the sampling of the last G1 fits, the held steps, then the camera's fit, the origin and
  the nodes of the next; the offsets and the fits (pyclothoids) are the planner's, in
  Python (:meth:`planner.ldm.LDMPlanner.g1_chain`).

The planner and the camera take over what the kernels made (their ``adopt``). A cycle the
kernels cannot make as Python would (the camera lost its place or must shorten its fit, a
failed plan, a full store, the run's first plan of the g1 path) is left to Python
(:data:`IN_PYTHON`); the next one is the kernels' again.
"""

from __future__ import annotations

import functools
import math
import types
from collections.abc import Callable
from itertools import pairwise
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np
from numpy.typing import NDArray

from planner.clothoid import FitFailure
from planner.jit import Kernel, refresh, tier
from planner.kernels import (
    NO_PATH,
    TWO_PI,
    lane_nodes_py,
    midlane_plan,
    midlane_plan_py,
    origin_on_path,
    origin_on_path_py,
    remainder,
    sample_chain_py,
)
from planner.kernels import _sample_chain as sample_chain_kernel
from planner.types import PlannedPath
from sim.run.held import MODELS, RECHECK_EVERY, held_kernel
from sim.run.step import RUNNING, Record
from sim.world.sensor import CameraSpec, LaneSensor, _camera, camera_py

if TYPE_CHECKING:
    from planner.ldm import ReplanSpec

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class FastPath(Protocol):
    """What the replans use of the run's :class:`sim.run.fast.FastPath`."""

    planner: Any  # with compiled_replan, adopt and (g1) g1_chain
    sensor: LaneSensor | None
    camera: CameraSpec | None
    fused: Callable[..., tuple[Any, ...]] | None
    g1: Callable[..., tuple[Any, ...]] | None

    def check_deadline(self, k: int) -> None: ...


#: the code of a cycle's step the compiled replans leave to Python (replan_kernel)
IN_PYTHON = -1
#: replans in one call of the compiled replans (the run's deadline is checked between)
REPLAN_CHUNK = 64
#: the fits given to g1_kernel where it makes none
NO_FITS = np.zeros((0, 6))
#: the columns of a run's first path, about (the first call of the compiled replans),
#: and the columns more than the last path's a path may have (a longer one is Python's)
FIRST_WIDTH, STORE_SLACK = 256, 16


@functools.cache
def replan_kernel(law: int, model: int) -> Callable[..., tuple[Any, ...]]:
    """:func:`held_kernel`'s loop with the replans in it, for a planner and a camera that
    say how (:meth:`planner.ldm.LDMPlanner.compiled_replan`,
    :meth:`sim.world.sensor.LaneSensor.compiled_camera`): at each cycle's step the
    camera's fit (:func:`sim.world.sensor.camera_py`) and the mid-lane's g2 plan
    (:func:`planner.kernels.midlane_plan_py`), the calls :meth:`LaneSensor.measure` and
    :meth:`LDMPlanner.plan` make, in their order, then the held steps; up to ``chunk``
    replans a call (:func:`g2_replans` hands the parts what they made).

    ``advance_replanning(k, last, chunk, state, X .. grip, at, number, rows, hints, memo,
    mi, has_path, hint, veh .. s_est, <a CameraSpec>, s_hint, distances, period,
    transition, spacing, store, ends, kappas) -> (k, code, s_est, n, s_hint, k_plan,
    rows, memo, mi, coef, rms)`` (the held kernel's arguments as in :mod:`sim.run.held`):
    ``k`` a cycle's step, ``rows, memo, mi`` the path being followed (``has_path`` False:
    none yet, the car's motion). Each new path's rows go to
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
    compiled = _with_calls(_advance_replanning, name, {
        **calls, "_HELD": _tier(held, "compiled"), "_CAMERA": _tier(_camera, "compiled"),
        "_PLAN": _tier(midlane_plan, "compiled"),
    })  # fmt: skip
    interpreted = _with_calls(_advance_replanning, name, {
        **calls, "_HELD": _tier(held, "py_func"), "_CAMERA": camera_py, "_PLAN": midlane_plan_py,
    })  # fmt: skip
    fused = Kernel(compiled, py_func=interpreted)
    fused.rebuild = (replan_kernel, (law, model))
    return cast(Callable[..., tuple[Any, ...]], fused)


@functools.cache
def g1_kernel(law: int, model: int) -> Callable[..., tuple[Any, ...]]:
    """:func:`replan_kernel` for the paper's g1 path, whose G1 fits are Python's
    (pyclothoids): one call per cycle, ``_advance_g1`` (:func:`g1_replans`).

    ``advance_g1(k, last, has_par, par, <the arguments of replan_kernel from state to
    s_hint>, distances, period, spacing, g, coef, rms) -> (k, code, s_est, rows, step, ox,
    oy, oth, okappa, x, y, yaw, v, s0)``: with ``has_par``, the path ``rows`` of the fits
    ``par`` (:func:`planner.kernels.sample_chain_py`, as :meth:`planner.ldm.LDMPlanner.
    _g1` samples them; its mean spacing ``step``, its search memo ``memo, mi`` as given:
    a new one's zeros) followed from cycle step ``k`` up to the next one; then, at that
    step, what :meth:`planner.ldm.LDMPlanner.plan` has before its offsets: the camera's
    fit (the station ``s0``, cubics ``coef, rms``), the origin on the path
    (``ox, oy, oth, okappa``: :meth:`planner.ldm.LDMPlanner._origin`) and the nodes ``g``
    (:func:`planner.kernels.lane_nodes_py`), for the car at ``x, y, yaw, v``; ``g``,
    ``coef`` and ``rms`` are written into the arrays given (a new array returned cost a
    call 0.4-0.7 us to box). ``code``:
    RUNNING with those made, the held steps' end code, or :data:`IN_PYTHON` where that
    step needs Python (no path yet, the camera lost or its fit to be shortened, no
    finite curvature, a node beyond the view: nothing of it taken over).
    """
    held = held_kernel(law, model)
    name = f"advance_g1_{law}_{model}"  # a name of its own (held_kernel's note)
    calls = {"_RECORD": MODELS[model][0], "_NODES": lane_nodes_py}
    compiled = _with_calls(_advance_g1, name, {
        **calls, "_HELD": _tier(held, "compiled"), "_CAMERA": _tier(_camera, "compiled"),
        "_ORIGIN": _tier(origin_on_path, "compiled"),
        "_SAMPLE": _tier(sample_chain_kernel, "compiled"),
    })  # fmt: skip
    interpreted = _with_calls(_advance_g1, name, {
        **calls, "_HELD": _tier(held, "py_func"), "_CAMERA": camera_py,
        "_ORIGIN": origin_on_path_py, "_SAMPLE": sample_chain_py,
    })  # fmt: skip
    fused = Kernel(compiled, py_func=interpreted)
    fused.rebuild = (g1_kernel, (law, model))
    return cast(Callable[..., tuple[Any, ...]], fused)


def _tier(k: object, which: str) -> Callable[..., Any]:
    """A kernel's function of one tier (:class:`planner.jit.Kernel`: ``compiled`` or
    ``py_func``)."""
    return cast(Callable[..., Any], getattr(k, which))


def _with_calls(
    template: Callable[..., Any], name: str, calls: dict[str, Any]
) -> Callable[..., tuple[Any, ...]]:
    """``template`` (:func:`_advance_replanning`, :func:`_advance_g1`) of its own name,
    calling the functions ``calls`` names.

    They are its globals, not a closure's: numba compiles a call of a compiled kernel as
    a call (not that kernel's source again: a compile of seconds less), and keys its
    disk cache by the code and what a closure holds (a compiled kernel pickles with a
    name new in each process: never found again)."""
    fn = types.FunctionType(template.__code__, {**globals(), **calls}, name)
    fn.__qualname__ = f"{template.__name__}.<copy>.{name}"
    fn.__doc__ = template.__doc__
    return fn


def _unset(*args: Any) -> Any:
    """The calls of :func:`_advance_replanning` and :func:`_advance_g1` themselves: set
    in each of their copies (:func:`_with_calls`), the only ones that run."""
    raise RuntimeError("a kernel template runs only as a copy (sim.run.replans._with_calls)")


_RECORD = _CAMERA = _PLAN = _HELD = _ORIGIN = _NODES = _SAMPLE = _unset


def _advance_replanning(
    k: int, last: int, chunk: int, state: FloatArray, X: FloatArray, seg: IntArray,
    frac: FloatArray, err: FloatArray, path_no: IntArray, new: NDArray[np.bool_],
    grip: FloatArray, at: FloatArray, number: int, rows: FloatArray, hints: IntArray,
    memo: FloatArray, mi: IntArray, has_path: bool, hint: int, veh: FloatArray, ctl: FloatArray,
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
            k, k_end, has_path, state, X, seg, frac, err, path_no, new, grip, at, number, rows,
            max(out[0, m - 1] / max(m - 1, 1), 1e-9), hints, memo, mi, veh, ctl, speed,
            s_grid, v_grid, a_grid, centre, ds, dt, stop, lane, check, check_every,
            slide_steps, s_est,
        )  # fmt: skip
        if code != RUNNING:
            break
    return k, code, s_est, n, s_hint, k_plan, rows, memo, mi, coef, rms


def _advance_g1(
    k: int, last: int, has_par: bool, par: FloatArray, state: FloatArray, X: FloatArray,
    seg: IntArray, frac: FloatArray, err: FloatArray, path_no: IntArray,
    new: NDArray[np.bool_], grip: FloatArray, at: FloatArray, number: int, rows: FloatArray,
    hints: IntArray, memo: FloatArray, mi: IntArray, has_path: bool, hint: int,
    veh: FloatArray, ctl: FloatArray, speed: FloatArray, s_grid: FloatArray,
    v_grid: FloatArray, a_grid: FloatArray, centre: FloatArray, ds: float, dt: float,
    stop: float, lane: FloatArray, check: FloatArray, check_every: int, slide_steps: int,
    s_est: float, lx: FloatArray, ly: FloatArray, lnx: FloatArray, lny: FloatArray,
    lds: float, halves: FloatArray, count: int, stride: int, weights: FloatArray,
    view: float, max_fit_error: float, latency: int, s_hint: float,
    distances: FloatArray, period: int, spacing: float, g: FloatArray, c: FloatArray,
    rm: FloatArray,
) -> tuple[Any, ...]:  # fmt: skip
    code, step = RUNNING, 0.0
    if has_par:  # LDMPlanner._g1's sampling of the fits, then the held steps
        rows = _SAMPLE(par, spacing)
        has_path = has_par
        m = rows.shape[1]
        step = max(rows[0, m - 1] / max(m - 1, 1), 1e-9)  # planner.types._spacing
        k_end = -(-(k + 1) // period) * period  # held_until(k + 1)
        k_end = last if k_end > last else k_end
        hints[0] = 0  # a new path: the loop's search from its start
        k, code, s_est = _HELD(
            k, k_end, has_par, state, X, seg, frac, err, path_no, new, grip, at, number + 1,
            rows, step, hints, memo, mi, veh, ctl, speed, s_grid, v_grid, a_grid, centre, ds,
            dt, stop, lane, check, check_every, slide_steps, s_est,
        )  # fmt: skip
    x = y = yaw = v = s0 = ox = oy = oth = okappa = 0.0
    if code == RUNNING and k < last and not has_path:  # the first plan: g2, Python's
        code = IN_PYTHON
    elif code == RUNNING and k < last:
        # LaneSensor.measure (the pose `latency` steps ago), then LDMPlanner.plan_path up
        # to its offsets: the origin on the path (LDMPlanner._origin), the nodes
        x, y, yaw, v, _, _, _ = _RECORD(k, state, X, veh)
        j = max(k - latency, 0)
        found, s0, _, coef, rms, worst = _CAMERA(
            lx, ly, lnx, lny, lds, halves, s_hint, count, stride, X[j, 0], X[j, 1],
            X[j, 2], weights, view,
        )  # fmt: skip
        c[:, :] = coef
        rm[:] = rms
        if found and not worst > max_fit_error:
            ox, oy, h0, h1, t, okappa = _ORIGIN(rows, x, y, yaw, hint, memo, mi)
            heading = h0 + t * remainder(h1 - h0, TWO_PI)
            oth = remainder(heading - yaw, TWO_PI)
            g[:, :] = _NODES(c[0], ox, oy, distances)
            n = distances.size
            for i in range(n):
                if not math.isfinite(g[4, i]):
                    found = False
            if not g[0, n - 1] <= view + 1.0:
                found = False
        if not found or worst > max_fit_error:  # the tree search, a shortened fit, a
            code = IN_PYTHON  # failure: Python's
    return k, code, s_est, rows, step, ox, oy, oth, okappa, x, y, yaw, v, s0


def g2_replans(
    fast: FastPath,
    spec: ReplanSpec,
    k: int,
    last: int,
    st: FloatArray,
    record: Record,
    paths: list[PlannedPath],
    path: PlannedPath | None,
    path_no: int,
    hints: IntArray,
    s_est: float,
    tail: tuple[Any, ...],
) -> tuple[int, int, float, PlannedPath | None, int]:
    """The compiled replans of the g2 path (:func:`replan_kernel`) of ``fast``'s run from
    cycle step ``k``, their paths appended to ``paths`` and taken over by the planner and
    the camera. Returns the next step, the end code, the station, the path followed and
    its number."""
    camera, sensor = fast.camera, fast.sensor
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
    k, code, s_est, n, s_hint, k_plan, rows, memo, mi, coef, rms = fast.fused(  # type: ignore[misc]
        k, last, chunk, st, *record.arrays(), path_no, rows, hints, memo, mi,
        path is not None, 0, *tail, s_est, *camera, sensor.station_hint, spec.distances,
        spec.period, spec.transition, spec.spacing, store, ends, kappas,
    )  # fmt: skip
    if n == 0:
        return k, code, s_est, path, path_no
    bounds = ends.tolist()
    paths.extend(PlannedPath.from_rows(store[:, a:b]) for a, b in pairwise(bounds[:n]))
    path = PlannedPath.from_rows(rows, memo, mi)
    paths.append(path)
    _adopt(fast, record, spec, path, kappas[n - 1].copy(), n, (s_hint, coef, rms, k_plan))
    return k, code, s_est, path, path_no + n


def _adopt(
    fast: FastPath, record: Record, spec: ReplanSpec, path: PlannedPath, kappa: FloatArray,
    n: int, measured: tuple[float, FloatArray, FloatArray, int],
) -> None:  # fmt: skip
    """The planner and the camera take over ``n`` replans the kernels made: the last
    ``path`` (its nodes' curvatures ``kappa``) and the last measurement (its station,
    cubics, residuals and step), from the pose ``latency`` steps before it."""
    assert fast.camera is not None and fast.sensor is not None
    s0, coef, rms, k_plan = measured
    fast.planner.adopt(path, kappa, n, spec.pulled)
    seen = record.X[max(k_plan - fast.camera.latency, 0)]
    fast.sensor.adopt(n, s0, coef, rms, k_plan, float(seen[3]))


def g1_replans(
    fast: FastPath,
    spec: ReplanSpec,
    k: int,
    last: int,
    st: FloatArray,
    record: Record,
    paths: list[PlannedPath],
    path: PlannedPath | None,
    path_no: int,
    hints: IntArray,
    s_est: float,
    tail: tuple[Any, ...],
) -> tuple[int, int, float, PlannedPath | None, int]:
    """:func:`g2_replans` of the g1 path (:func:`g1_kernel`): per cycle one kernel call,
    then the planner's offsets and G1 fits (:meth:`planner.ldm.LDMPlanner.g1_chain`),
    until a cycle needs Python or the run ends or leaves the held steps (``FAR``)."""
    camera, sensor, planner, kernel = fast.camera, fast.sensor, fast.planner, fast.g1
    assert camera is not None and sensor is not None and kernel is not None
    chain: Callable[..., Any] = planner.g1_chain
    rows, memo, mi = NO_PATH if path is None else (path.rows, path.memo, path.memo_segment)
    par, has_par, s_hint, n, calls = NO_FITS, False, sensor.station_hint, 0, 0
    taken: tuple[Any, ...] = ()
    rec = record.arrays()
    # the kernel's nodes, cubics and residuals, in turns: the other set is the one taken
    sets = [(np.zeros((5, spec.distances.size)), np.zeros((3, 4)), np.zeros(3)) for _ in "ab"]
    # the new paths' search memos (zeros), one row each: a path a cycle boundary at most
    cycles = (last - k) // spec.period + 2
    memos, segments = np.zeros((cycles, 5)), np.zeros((cycles, 1), dtype=np.int64)
    while True:
        g, coef, rms = sets[calls % 2]
        calls += 1
        if calls % RECHECK_EVERY == 0 and tier() == "interpreted":
            refresh()
        if k + spec.period >= record.size:
            record.reserve(min(last, k + spec.period) + 1)
            rec = record.arrays()
        if has_par:  # the new path's memo
            memo, mi = memos[n], segments[n]
        k, code, s_est, rows, step, ox, oy, oth, okappa, x, y, yaw, _, s0 = kernel(
            k, last, has_par, par, st, *rec, path_no, rows, hints, memo, mi, path is not None,
            0, *tail, s_est, *camera, s_hint, spec.distances, spec.period, spec.spacing, g,
            coef, rms,
        )  # fmt: skip
        if has_par:  # the path of the last fits, followed up to this cycle
            path = PlannedPath.from_rows(rows, memo, mi, step)
            paths.append(path)
            path_no, n = path_no + 1, n + 1
        if code != RUNNING or k >= last:
            break
        fast.check_deadline(k - 1)
        par = chain(x, y, yaw, g, (ox, oy, oth, okappa))
        if isinstance(par, FitFailure):  # the failure's fallback: Python's
            code = IN_PYTHON
            break
        taken, has_par, s_hint = (g[4], s0, coef, rms, k), True, s0
    if n:
        assert path is not None
        _adopt(fast, record, spec, path, taken[0], n, taken[1:])
    return k, code, s_est, path, path_no

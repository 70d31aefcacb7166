"""The loop's compiled fast path: the steps along a held path in one kernel call.

Between two replans a planner holds its path; following it with a controller and a
vehicle model that have compiled steps is then a pure function of the state.
:func:`sim.run.held.held_kernel` does those steps in one kernel call (compiled by numba,
or interpreted while it compiles: :mod:`planner.jit`), calling the functions the per-step
Python path calls (:meth:`sim.run.loop.Simulation.advance`), in the same order, so the
two give the same record bit for bit (a test runs every shipped scenario both ways).

How the fast path learns about a part: a controller's ``kernel()`` and a model's
``kernel(vehicle)`` give a :class:`planner.types.KernelSpec` (a number and a parameter
tuple); a planner's ``held_until(k)`` says how long it holds its path. A part without
these (a user's controller or model, a planner that cannot say), or SUMO traffic, keeps
the per-step Python path. :class:`FastPath` calls the planner in Python on the steps it
must and answers a road search the kernel gives up on (``FAR``: the tree) between calls.

Where the replans themselves can run compiled, they do (:mod:`sim.run.replans`: a
planner's ``compiled_replan`` and a camera's ``compiled_camera`` say how).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controllers.base import Controller
from controllers.laws import LAWS
from planner.jit import refresh, tier
from planner.types import KernelSpec, LaneModel, PlannedPath, Planner, VehicleState
from sim.config.world import SpeedConfig, VehicleParams
from sim.run import replans
from sim.run.held import MODELS, RECHECK_EVERY, check_lane
from sim.run.held import held_kernel as held_kernel  # bench.step_parts times it here
from sim.run.step import END_REASONS, FAR, RUNNING, Cursor, Record, grip_steps
from sim.world.polyline import Polyline
from sim.world.sensor import CameraSpec, LaneSensor
from sim.world.vehicle import VehicleModel

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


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
        fused = self.camera is not None
        self.fused = replans.replan_kernel(law.kind, model.kind) if fused else None
        self.g1 = replans.g1_kernel(law.kind, model.kind) if fused else None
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
                    made = replans.g1_replans if spec.path == "g1" else replans.g2_replans
                    k, code, s_est, path, path_no = made(
                        self, spec, k, last, st, record, paths, path, path_no, hints, s_est,
                        tail,
                    )  # fmt: skip
                    rec = record.arrays()
                    hint, controller.hint, _ = hints.tolist()  # type: ignore[attr-defined]
                    if code != replans.IN_PYTHON:  # else this step is Python's, as below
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

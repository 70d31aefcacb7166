"""A plugin in the loop: guards around someone else's planner and controller, and the
vehicle-model protocol of plugins.

The guards make a plugin's failure the plugin's: an exception raised inside it, or a path,
steering angle or state that is NaN, infinite, empty or too short, becomes a
:class:`PluginFailure` that the loop turns into a :class:`sim.config.errors.PluginRunError`
naming the plugin, the step and the time, with the plugin's own traceback frames. The
inputs a plugin gets cannot be changed under the run: a ``VehicleState`` is a tuple and a
``LaneModel`` is frozen with read-only arrays.

A guarded planner that defines ``held_until`` (in the class that defines ``plan``) keeps
the compiled fast path between its replans, as the built-in planners do.

**Vehicle-model plugins** (``[vehicle] model = "python"``) have::

    fields: tuple[str, ...]      # the state's entries: x, y, yaw first, v fourth, steer last
    initial_state(x, y, yaw, v, steer) -> tuple[float, ...]
    step(state, command, accel, dt) -> tuple[float, ...]   # one step, inputs held
    read(state) -> VehicleState   # optional; default: the layout above, kinematic yaw rate

in SI units, the rear-axle frame of :mod:`planner.types` (``command``: the road-wheel
angle command [rad], left positive; ``accel`` [m/s^2]).
"""

from __future__ import annotations

import math
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.jit import kernel
from planner.types import LaneModel, PlannedPath, PlanStep, VehicleState
from sim.config.errors import PluginRunError, RunTimeoutError, plugins_exit
from sim.config.plugins import Plugin
from sim.config.world import VehicleParams
from sim.run.fast import defines_together
from sim.world.vehicle import State, VehicleModel, kinematic_derivative

_OURS = tuple(
    str(Path(__file__).resolve().parents[2] / p) for p in ("sim", "planner", "controllers")
)


class PluginFailure(Exception):  # noqa: N818  (the loop turns it into PluginRunError)
    """A plugin broke; the loop adds the step and the time (:meth:`at`)."""

    def __init__(self, plugin: Plugin, what: str, cause: BaseException | None = None) -> None:
        super().__init__(what)
        self.plugin, self.what, self.cause = plugin, what, cause

    def at(self, k: int, dt: float) -> PluginRunError:
        """The error the user sees: the plugin, the step, the time and what happened."""
        p = self.plugin
        message = f"error in {p.role} {p.entry} at step {k} (t = {k * dt:.2f} s): {self.what}"
        return PluginRunError(message, _plugin_frames(self.cause))


def _plugin_frames(exc: BaseException | None) -> str:
    """The plugin's own frames of a traceback (ldmsim's are left out)."""
    if exc is None or exc.__traceback__ is None:
        return ""
    frames = [
        f for f in traceback.extract_tb(exc.__traceback__) if not f.filename.startswith(_OURS)
    ]
    return "".join(traceback.format_list(frames)).rstrip()


def _raised(plugin: Plugin, exc: BaseException) -> BaseException:
    """The plugin's exception as a failure of the plugin, and so its ``sys.exit``, its
    ``GeneratorExit`` or a ``KeyboardInterrupt`` it raised (a plugin never ends ldmsim's
    process); the run's own timeout (raised where the plugin was stuck) and the user's
    Ctrl-C stay what they are."""
    if isinstance(exc, RunTimeoutError | PluginFailure) or not plugins_exit(exc):
        return exc
    if isinstance(exc, SystemExit):
        what = f"called sys.exit({exc.code!r}): a plugin does not end the run"
        return PluginFailure(plugin, what, exc)
    return PluginFailure(plugin, f"{type(exc).__name__}: {exc}", exc)


def check_path(plugin: Plugin, path: Any) -> None:
    """A planned path the loop can follow: a PlannedPath of at least two finite points."""
    if not isinstance(path, PlannedPath):
        raise PluginFailure(
            plugin, f"returned {type(path).__name__} as the path, not a PlannedPath"
        )
    # the arrays as they are now (rows is cached the first time it is read); each step a
    # plugin without held_until returns its path: the usual one (five float64 arrays of
    # one length) goes straight to the compiled check, without a copy
    arrays = (path.s, path.x, path.y, path.heading, path.curvature)
    n = arrays[0].size if isinstance(arrays[0], np.ndarray) else -1
    usual = n >= 2 and all(
        isinstance(a, np.ndarray) and a.dtype == np.float64 and a.ndim == 1 and a.size == n
        for a in arrays
    )
    if usual:
        bad = _bad_point(*arrays, MAX_PATH_COORDINATE)
    else:
        rs, rx, ry, rh, rk = _real_rows(plugin, arrays)
        bad = _bad_point(rs, rx, ry, rh, rk, MAX_PATH_COORDINATE)
    if bad >= 0:
        raise PluginFailure(plugin, f"returned a path with a NaN or infinite value at point {bad}")
    if bad == -2:
        raise PluginFailure(
            plugin, "returned a path whose arc length does not strictly increase (a point "
            "repeated, or going back)"
        )  # fmt: skip
    if bad == -3:
        raise PluginFailure(
            plugin, f"returned a path beyond {MAX_PATH_COORDINATE:g} m from the origin (its "
            "x, y or s: a unit, or an overflow)"
        )  # fmt: skip


MAX_PATH_COORDINATE = 2e7  # [m] half the Earth's circumference: a path's x, y and s


def _real_rows(plugin: Plugin, arrays: tuple[Any, ...]) -> tuple[
    NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
    NDArray[np.float64],
]:  # fmt: skip
    """A path's five arrays that are not the usual float64 ones, as float64 rows, or the
    plugin's error saying why they cannot be."""
    try:
        rows = np.stack([np.asarray(a) for a in arrays])
    except Exception as exc:  # arrays of different lengths, a None field
        raise PluginFailure(
            plugin, f"returned a path whose arrays do not make rows ({type(exc).__name__}: "
            f"{exc})"[:300],
        ) from None  # fmt: skip
    if rows.dtype.kind != "f":
        raise PluginFailure(
            plugin, f"returned a path of {rows.dtype} values; its arrays are real floats"
        )
    if rows.ndim != 2 or rows.shape[0] != 5 or rows.shape[1] < 2:
        raise PluginFailure(plugin, f"returned a path of {rows.shape[-1]} point(s); at least 2")
    real = np.ascontiguousarray(rows, dtype=np.float64)
    return real[0], real[1], real[2], real[3], real[4]


@kernel
def _bad_point(
    s: NDArray[np.float64], x: NDArray[np.float64], y: NDArray[np.float64],
    h: NDArray[np.float64], k: NDArray[np.float64], limit: float,
) -> int:  # fmt: skip
    """The first point of a path with a non-finite value; -2 where the arc length does not
    strictly increase; -3 where x, y or s is beyond ``limit``; -1 where it is fine (one
    pass, no copy: well under a microsecond for a path of a few hundred points)."""
    n = s.size
    for j in range(n):
        if not (math.isfinite(s[j]) and math.isfinite(x[j]) and math.isfinite(y[j])
                and math.isfinite(h[j]) and math.isfinite(k[j])):  # fmt: skip
            return j
    for j in range(1, n):
        if s[j] <= s[j - 1]:
            return -2
    for j in range(n):
        if abs(s[j]) > limit or abs(x[j]) > limit or abs(y[j]) > limit:
            return -3
    return -1


class GuardedPlanner:
    """Someone else's planner, each call guarded (module docstring)."""

    def __init__(self, inner: Any, plugin: Plugin) -> None:
        self.inner, self.plugin = inner, plugin

    def __getattr__(self, name: str) -> Any:  # its counters (replans, fallbacks, ...)
        return getattr(self.inner, name)

    def reset(self) -> None:
        """The plugin's reset."""
        try:
            self.inner.reset()
        except BaseException as exc:  # its exit too: the plugin's, not ours
            raise _raised(self.plugin, exc) from None

    def replan_now(self) -> None:
        """The plugin's replan_now."""
        try:
            self.inner.replan_now()
        except BaseException as exc:  # its exit too: the plugin's, not ours
            raise _raised(self.plugin, exc) from None

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        """The plugin's plan, its answer checked (every time: by value, not identity)."""
        try:
            step = self.inner.plan(k, state, measure)
        except PluginFailure:
            raise
        except BaseException as exc:  # its exit too: the plugin's, not ours
            raise _raised(self.plugin, exc) from None
        try:
            path, replanned = step
        except (TypeError, ValueError):
            raise PluginFailure(
                self.plugin, f"returned {type(step).__name__}, not a PlanStep(path, replanned)"
            ) from None
        check_path(self.plugin, path)  # by value, each time: a path may change in place
        if isinstance(replanned, (bool, np.bool_)):
            return step if isinstance(step, PlanStep) else PlanStep(path, bool(replanned))
        raise PluginFailure(
            self.plugin, f"returned replanned = {replanned!r}"[:120] + ", not True or False"
        )


class HoldingPlanner(GuardedPlanner):
    """A guarded planner that says how long it holds its path (the fast path's)."""

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        """The plugin's plan (guarded)."""
        return GuardedPlanner.plan(self, k, state, measure)

    def held_until(self, k: int) -> int:
        """The plugin's held_until, checked to be a whole step."""
        try:
            until = self.inner.held_until(k)
        except BaseException as exc:  # its exit too: the plugin's, not ours
            raise _raised(self.plugin, exc) from None
        if isinstance(until, bool) or not isinstance(until, (int, np.integer)):
            raise PluginFailure(self.plugin, f"held_until({k}) returned {until!r}, not a step")
        return int(until)


def guard_planner(inner: Any, plugin: Plugin) -> GuardedPlanner:
    """The guard of a plugin planner (one that keeps the fast path if it can)."""
    holds = defines_together(inner, "plan", "held_until")
    return HoldingPlanner(inner, plugin) if holds else GuardedPlanner(inner, plugin)


class GuardedController:
    """Someone else's controller, each call guarded: a steering command must be finite."""

    def __init__(self, inner: Any, plugin: Plugin) -> None:
        self.inner, self.plugin = inner, plugin

    def reset(self) -> None:
        """The plugin's reset."""
        try:
            self.inner.reset()
        except BaseException as exc:  # its exit too: the plugin's, not ours
            raise _raised(self.plugin, exc) from None

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        """The plugin's steering command [rad], checked."""
        try:
            command = self.inner.steer(state, path, replanned)
        except BaseException as exc:  # its exit too: the plugin's, not ours
            raise _raised(self.plugin, exc) from None
        try:
            value = float(command)
        except (TypeError, ValueError, OverflowError):
            raise PluginFailure(
                self.plugin, f"returned {type(command).__name__} as the steering angle"
            ) from None
        if not math.isfinite(value):
            raise PluginFailure(self.plugin, f"returned a steering angle of {value}")
        return value


#: what a car's read-out can be (|value| at most): beyond, a model of one's own is broken
#: (a unit slip, an overflow) and ldmsim's planners and metrics would be fed garbage
READ_LIMITS: dict[str, float] = {
    "x": 2e7, "y": 2e7,  # [m] half the Earth's circumference
    "yaw": 1e4,  # [rad] unwrapped: some thousand turns
    "v": 150.0,  # [m/s] 540 km/h
    "steer": 1.6,  # [rad] past a right angle
    "vy": 150.0,  # [m/s]
    "yaw_rate": 20.0,  # [rad/s] three turns a second
}  # fmt: skip


def check_read(plugin: Plugin, vs: VehicleState) -> None:
    """A model's read-out as ldmsim uses it: real finite numbers within ``READ_LIMITS``."""
    for name, limit in READ_LIMITS.items():
        value = getattr(vs, name)
        if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.floating, np.integer)
        ):
            raise PluginFailure(
                plugin, f"read returned {name} = {value!r}, not a real number"[:200]
            )
        try:
            number = float(value)
        except OverflowError:  # an int beyond any float
            number = math.inf
        if not math.isfinite(number) or abs(number) > limit:
            raise PluginFailure(
                plugin, f"read returned {name} = {value!r}: allowed a finite number within "
                f"+-{limit:g}"
            )  # fmt: skip


@dataclass(frozen=True)
class PluginModel(VehicleModel):
    """A vehicle-model plugin behind the interface of :class:`sim.world.vehicle.VehicleModel`
    (no compiled step: the per-step Python path)."""

    impl: Any = field(default=None, compare=False, repr=False)
    plugin: Plugin | None = field(default=None, compare=False, repr=False)

    @classmethod
    def of(cls, impl: Any, plugin: Plugin) -> PluginModel:
        """The model of a built plugin object; its layout checked."""
        fields = getattr(impl, "fields", None)
        if (
            not isinstance(fields, (tuple, list))
            or len(fields) < 5
            or not all(isinstance(f, str) for f in fields)
            or tuple(fields[:3]) != ("x", "y", "yaw")
            or fields[-1] != "steer"
        ):
            raise PluginFailure(
                plugin,
                f"has fields = {fields!r}: a tuple of at least 5 names, x, y, yaw first, v "
                "fourth, steer last",
            )
        return cls(plugin.entry, kinematic_derivative, tuple(fields), None, impl, plugin)

    def initial_state(self, x: float, y: float, yaw: float, v: float, steer: float) -> State:
        """The plugin's initial state, checked."""
        try:
            state = tuple(float(a) for a in self.impl.initial_state(x, y, yaw, v, steer))
        except BaseException as exc:  # its exit too: the plugin's, not ours
            raise _raised(self._plugin, exc) from None
        self._check(state, "initial_state")
        return state

    @property
    def _plugin(self) -> Plugin:
        assert self.plugin is not None
        return self.plugin

    def _check(self, state: State, what: str) -> None:
        if len(state) != len(self.fields):
            raise PluginFailure(
                self._plugin,
                f"{what} returned {len(state)} values for fields {list(self.fields)}",
            )
        if not all(math.isfinite(a) for a in state):
            raise PluginFailure(self._plugin, f"{what} returned a NaN or infinite state {state}")

    def stepper(self, p: VehicleParams) -> Callable[[State, tuple[float, float], float], State]:
        """The plugin's step, guarded."""
        impl, check = self.impl, self._check

        def step(x: State, u: tuple[float, float], dt: float) -> State:
            try:
                out = tuple(float(a) for a in impl.step(x, u[0], u[1], dt))
            except BaseException as exc:  # its exit too: the plugin's, not ours
                raise _raised(self._plugin, exc) from None
            check(out, "step")
            return out

        return step

    def reader(self, p: VehicleParams) -> Callable[[State], VehicleState]:
        """The plugin's read, or the layout's (kinematic yaw rate)."""
        read = getattr(self.impl, "read", None)
        if callable(read):
            plugin = self._plugin

            def guarded(x: State) -> VehicleState:
                try:
                    vs = read(x)
                except BaseException as exc:  # its exit too: the plugin's, not ours
                    raise _raised(plugin, exc) from None
                if not isinstance(vs, VehicleState):
                    raise PluginFailure(plugin, f"read returned {type(vs).__name__}")
                check_read(plugin, vs)
                return vs

            return guarded
        inv_l = 1.0 / p.wheelbase
        return lambda x: VehicleState(
            x[0], x[1], x[2], x[3], x[-1], 0.0, x[3] * math.tan(x[-1]) * inv_l
        )

    def series(
        self, states: NDArray[np.float64], p: VehicleParams
    ) -> dict[str, NDArray[np.float64]]:
        """The recorded signals (yaw rate from the plugin's read)."""
        out = super().series(states, p)
        if callable(getattr(self.impl, "read", None)) and "yaw_rate" not in self.fields:
            read = self.reader(p)
            out["yaw_rate"] = np.array([read(tuple(r)).yaw_rate for r in states.tolist()])
        return out

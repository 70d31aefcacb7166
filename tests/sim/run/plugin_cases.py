"""Plugins of others, for the plugin tests: well-behaved ones and every way one can break.

Named by entry (``tests.sim.run.plugin_cases:Name``) from the tests' scenarios."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from pydantic import BaseModel, ConfigDict, Field

from planner.midlane import MidlanePlanner
from planner.params import MidlaneParams
from planner.types import LaneModel, PlannedPath, PlanStep, VehicleState


class Midlane(MidlanePlanner):
    """The built-in mid-lane planner, as someone else's (keeps ``held_until``)."""

    class Options(BaseModel):
        model_config = ConfigDict(extra="forbid")
        period: int = Field(30, ge=1)

    @classmethod
    def from_options(cls, options: Midlane.Options, context: object) -> Midlane:
        return cls(MidlaneParams(period=options.period))


class Eager(MidlanePlanner):
    """A planner without ``held_until`` of its own class: the Python path."""

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        return super().plan(k, state, measure)


class RaisesAt(MidlanePlanner):
    """Raises at step ``at``."""

    def __init__(self, at: int = 50) -> None:
        super().__init__()
        self.at = at

    def held_until(self, k: int) -> int:
        return min(super().held_until(k), self.at) if k <= self.at else super().held_until(k)

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        if k == self.at:
            raise RuntimeError("the planner's own bug")
        return super().plan(k, state, measure)


class Bad(Eager):
    """Returns garbage at step 40: a path with a NaN, one point, or not a path."""

    def __init__(self, how: str = "nan") -> None:
        super().__init__()
        self.how = how

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        step = super().plan(k, state, measure)
        if k < 40:
            return step
        p = step.path
        if self.how == "nan":
            y = p.y.copy()
            y[3] = math.nan
            return PlanStep(PlannedPath(p.s, p.x, y, p.heading, p.curvature), True)
        if self.how == "short":
            return PlanStep(
                PlannedPath(p.s[:1], p.x[:1], p.y[:1], p.heading[:1], p.curvature[:1]), True
            )
        if self.how in ("ints", "complex", "lengths", "repeated", "huge"):
            return PlanStep(_broken(p, self.how), True)
        if self.how == "inplace":  # the path it returned before, NaN'd where it lies
            p.y[3] = math.nan
            return step
        if self.how == "replanned":
            import numpy as np

            return PlanStep(p, np.array([True, False]))  # type: ignore[arg-type]
        return "a path"  # type: ignore[return-value]


def _broken(p: PlannedPath, how: str) -> PlannedPath:
    """``p`` broken the way ``how`` says (PlannedPath takes what it is given; its rows
    would not be rows ldmsim can follow)."""
    import numpy as np

    if how == "ints":
        return PlannedPath(*(np.round(a).astype(np.int64) for a in (p.s, p.x, p.y, p.heading,
                                                                    p.curvature)))  # fmt: skip
    if how == "complex":
        return PlannedPath(p.s, p.x + 0j, p.y, p.heading, p.curvature)
    if how == "lengths":
        return PlannedPath(p.s, p.x[:-3], p.y, p.heading, p.curvature)
    if how == "repeated":
        s = p.s.copy()
        s[5] = s[4]
        return PlannedPath(s, p.x, p.y, p.heading, p.curvature)
    return PlannedPath(p.s, p.x * 1e150, p.y, p.heading, p.curvature)


class Mutates(Eager):
    """Writes into the lane measurement it is given."""

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        if k == 30:
            measure().mid[0] = 1.0
        return super().plan(k, state, measure)


class Hangs(Eager):
    """Never returns from step 20 (stops by itself after 60 s: a test must not hang)."""

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        if k == 20:
            t0 = time.monotonic()
            while time.monotonic() - t0 < 60.0:
                pass
        return super().plan(k, state, measure)


class NoPlan:
    """Lacks ``plan`` and ``replan_now``."""

    def reset(self) -> None: ...


class SteersNaN:
    """A controller that steers straight, then NaN at its 60th call."""

    def __init__(self) -> None:
        self.calls = 0

    def reset(self) -> None:
        self.calls = 0

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        self.calls += 1
        return math.nan if self.calls >= 60 else 0.0


class PointMass:
    """A vehicle model of one's own: the kinematic bicycle stepped by explicit Euler."""

    fields = ("x", "y", "yaw", "v", "steer")

    def __init__(self, wheelbase: float = 2.686, nan_at: float | None = None) -> None:
        self.wheelbase, self.nan_at = wheelbase, nan_at

    def initial_state(
        self, x: float, y: float, yaw: float, v: float, steer: float
    ) -> tuple[float, ...]:
        return (x, y, yaw, v, steer)

    def step(
        self, s: tuple[float, ...], command: float, accel: float, dt: float
    ) -> tuple[float, ...]:
        x, y, yaw, v, st = s
        if self.nan_at is not None and x > self.nan_at:
            return (math.nan, y, yaw, v, st)
        st = st + (min(max(command, -0.6), 0.6) - st) * min(dt / 0.1, 1.0)
        return (
            x + v * math.cos(yaw) * dt,
            y + v * math.sin(yaw) * dt,
            yaw + v * math.tan(st) / self.wheelbase * dt,
            v + accel * dt,
            st,
        )


class BadFields(PointMass):
    fields = ("a", "b")  # type: ignore[assignment]


class Calibrated(MidlanePlanner):
    """A planner with a calibration hook: its period from the drive's planning samples."""

    seen: list[int] = []  # noqa: RUF012  (what the hook was given, for the test)

    def __init__(self, period: int = 30) -> None:
        super().__init__(MidlaneParams(period=period))

    @classmethod
    def calibrate(cls, samples: object) -> dict[str, int]:
        columns = int(samples.U.shape[1])  # type: ignore[attr-defined]
        cls.seen.append(columns)
        return {"period": 15}


class Exits(Eager):
    """At step 30 leaves the way ``how`` says: ``exit0`` / ``exit3`` (sys.exit), ``keyboard``
    (raises KeyboardInterrupt itself), ``generator`` (GeneratorExit), ``chdir`` (changes the
    working folder and goes on), ``os_exit0`` (ends the process), ``deaf`` (ignores
    SIGALRM and hangs)."""

    def __init__(self, how: str = "exit0") -> None:
        super().__init__()
        self.how = how

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        if k == 30:
            import os
            import sys

            if self.how == "exit0":
                sys.exit(0)
            if self.how == "exit3":
                sys.exit(3)
            if self.how == "keyboard":
                raise KeyboardInterrupt
            if self.how == "generator":
                raise GeneratorExit
            if self.how == "chdir":
                os.chdir("/")
            if self.how == "os_exit0":
                os._exit(0)
            if self.how == "deaf":  # deaf to SIGALRM, and busy (stops by itself after 60 s)
                import signal
                import time

                signal.signal(signal.SIGALRM, signal.SIG_IGN)
                t0 = time.monotonic()
                while time.monotonic() - t0 < 60.0:
                    pass
        return super().plan(k, state, measure)


class ReadsBad(PointMass):
    """A model whose read-out goes wrong after 2 s of driving: ``how`` = ``nan`` (a NaN yaw
    rate), ``huge`` (a speed of 1e12 m/s), ``text`` (a string yaw rate)."""

    def __init__(self, how: str = "nan") -> None:
        super().__init__()
        self.how, self.reads = how, 0

    def read(self, s: tuple[float, ...]) -> VehicleState:
        self.reads += 1
        x, y, yaw, v, st = s
        rate = v * math.tan(st) / self.wheelbase
        if self.reads > 40:
            if self.how == "nan":
                rate = math.nan
            elif self.how == "huge":
                v = 1e12
            elif self.how == "text":
                rate = "fast"  # type: ignore[assignment]
        return VehicleState(x, y, yaw, v, st, 0.0, rate)

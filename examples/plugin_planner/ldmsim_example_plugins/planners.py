"""Two planners of ldmsim's ``Planner`` protocol.

- :class:`PreviewQuintic`, a preview-point model (not the LDM's family: no node points, no
  curvature-to-offset matrix): every ``period`` cycles it looks ``preview_time`` seconds
  ahead on the camera's mid-lane, picks a target offset toward the inside of the curve
  there (``cut_gain`` x the curvature, within ``max_offset``) and joins the car's present
  offset and heading to it by a lateral quintic (zero slope and curvature at the target,
  Werling et al. 2010), then holds the target offset along the lane.
- :class:`MidlanePlugin`, the mid-lane baseline written again as a plugin (the fast-path
  benchmark's example: it says how long it holds its path).

Frames and units are ldmsim's: the camera's cubics ``y(x) = c0 + c1 x + c2 x^2 + c3 x^3``
in the vehicle frame (x forward, y left, origin at the rear axle), paths in the world frame.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from planner.kernels import midlane_rows
from planner.types import LaneModel, PlannedPath, PlanStep, VehicleState, to_world


def _curvature(c: np.ndarray, x: np.ndarray) -> np.ndarray:
    d1 = c[1] + x * (2.0 * c[2] + 3.0 * c[3] * x)
    d2 = 2.0 * c[2] + 6.0 * c[3] * x
    return d2 / (1.0 + d1 * d1) ** 1.5


def _path(x: np.ndarray, y: np.ndarray, state: VehicleState) -> PlannedPath:
    """A vehicle-frame polyline y(x) as a world-frame path (heading and curvature of the
    graph, arc length along the chords)."""
    dy, d2y = np.gradient(y, x), np.gradient(np.gradient(y, x), x)
    wx, wy = to_world(state.x, state.y, state.yaw, x, y)
    return PlannedPath.from_points(
        np.asarray(wx), np.asarray(wy), state.yaw + np.arctan(dy), d2y / (1.0 + dy * dy) ** 1.5
    )


def lateral_quintic(q0: float, slope0: float, target: float, reach: float, x: np.ndarray) -> (
    np.ndarray
):  # fmt: skip
    """The offset from the mid-lane along ``x``: the quintic from ``q0`` with slope
    ``slope0`` and no curvature at ``x = 0`` to ``target`` with neither at ``x = reach``,
    then ``target``."""
    c0, c1 = q0, slope0 * reach  # in u = x / reach
    p, v = target - (c0 + c1), -c1
    c3, c4, c5 = 10.0 * p - 4.0 * v, -15.0 * p + 7.0 * v, 6.0 * p - 3.0 * v
    u = np.clip(x / reach, 0.0, 1.0)
    return c0 + u * (c1 + u * u * (c3 + u * (c4 + u * c5)))


class _Cyclic:
    """Replan every ``period`` cycles (and when asked); hold the path between."""

    period: int

    def __init__(self, period: int) -> None:
        self.period = period
        self._path: PlannedPath | None = None
        self._due = True
        self.replans = 0

    def reset(self) -> None:
        self._path, self._due, self.replans = None, True, 0

    def replan_now(self) -> None:
        self._due = True

    def held_until(self, k: int) -> int:
        """The next cycle (or now, when a replan is due): ldmsim runs the steps before it
        compiled. (Defined beside ``plan``, in the same class, as ldmsim asks.)"""
        if self._path is None or self._due:
            return k
        return -(-k // self.period) * self.period

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        if k % self.period == 0:
            self._due = True
        if self._path is not None and not self._due:
            return PlanStep(self._path, False)
        self._path = self.replan(state, measure())
        self._due = False
        self.replans += 1
        return PlanStep(self._path, True)

    def replan(self, state: VehicleState, lane: LaneModel) -> PlannedPath:
        """The new path from the car's state and a fresh lane measurement."""
        raise NotImplementedError


class PreviewQuintic(_Cyclic):
    """A preview-point planner with a lateral quintic to a cut target (module docstring)."""

    class Options(BaseModel):
        model_config = ConfigDict(extra="forbid", frozen=True)

        preview_time: float = Field(2.0, gt=0.2, le=10.0)  # [s] to the preview point
        cut_gain: float = Field(150.0, ge=0.0, le=2000.0)  # [m per 1/m] offset into a curve
        max_offset: float = Field(0.5, ge=0.0, le=2.0)  # [m]
        period: int = Field(30, ge=1, le=10000)  # [cycles] between replans
        spacing: float = Field(1.0, gt=0.1, le=5.0)  # [m] path samples

    @classmethod
    def from_options(cls, options: PreviewQuintic.Options, context: object) -> PreviewQuintic:
        return cls(options)

    def __init__(self, options: PreviewQuintic.Options | None = None) -> None:
        self.options = options or PreviewQuintic.Options()
        super().__init__(self.options.period)

    def replan(self, state: VehicleState, lane: LaneModel) -> PlannedPath:
        """Mid-lane, plus the quintic to the cut target at the preview point."""
        o = self.options
        view = float(lane.view_range)
        x = np.arange(0.0, view + 1e-9, o.spacing)
        mid = lane.mid[0] + x * (lane.mid[1] + x * (lane.mid[2] + x * lane.mid[3]))
        reach = min(max(o.preview_time * state.v, 10.0), view)
        kappa_ahead = float(_curvature(lane.mid, np.array([reach]))[0])
        target = float(np.clip(o.cut_gain * kappa_ahead, -o.max_offset, o.max_offset))
        y = mid + lateral_quintic(-float(lane.mid[0]), -float(lane.mid[1]), target, reach, x)
        return _path(x, y, state)


class MidlanePlugin(_Cyclic):
    """The camera's mid-lane every ``period`` cycles (the built-in baseline, as a plugin)."""

    def __init__(self, period: int = 30, spacing: float = 1.0) -> None:
        if period < 1 or not 0.1 <= spacing <= 10.0:
            raise ValueError(f"period {period} must be >= 1, spacing {spacing} in [0.1, 10] m")
        super().__init__(period)
        self.spacing = spacing

    def replan(self, state: VehicleState, lane: LaneModel) -> PlannedPath:
        """The camera's mid-lane cubic as a path."""
        # ldmsim's compiled sampler of a lane cubic (planner.kernels, a public helper)
        rows = midlane_rows(lane.mid, float(lane.view_range), self.spacing, state.x, state.y,
                            state.yaw)  # fmt: skip
        return PlannedPath.from_rows(rows)

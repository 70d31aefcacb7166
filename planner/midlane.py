"""The mid-lane baseline: follow the camera's mid-lane polynomial."""

from __future__ import annotations

from collections.abc import Callable

from planner.kernels import midlane_rows
from planner.params import MidlaneParams
from planner.types import LaneModel, PlannedPath, PlanStep, VehicleState


class MidlanePlanner:
    """Plans the mid-lane of the latest lane measurement, every ``period`` cycles.

    A held (stale) measurement does not replan: the previous path is kept and the
    planner asks again every cycle until a fresh measurement arrives.
    """

    def __init__(self, params: MidlaneParams | None = None) -> None:
        self.params = params or MidlaneParams()
        self._path: PlannedPath | None = None
        self._hold: PlanStep | None = None  # the answer while following the current path
        self._due = True
        self.replans = 0
        self.stale_skips = 0

    def replan_now(self) -> None:
        """Replan at the next call of :meth:`plan`, whatever the cycle."""
        self._due = True

    def reset(self) -> None:
        """Forget the current path."""
        self._path = None
        self._hold = None
        self._due = True
        self.replans = 0
        self.stale_skips = 0

    def held_until(self, k: int) -> int:
        """The first step from ``k`` on at which :meth:`plan` may do more than return the
        held path (the loop runs the steps before it without asking: :mod:`sim.run.fast`)."""
        if self._hold is None or self._due:
            return k
        period = self.params.period
        return -(-k // period) * period

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        """Replan on the cycle, else keep following the previous path in the world frame."""
        if k % self.params.period == 0:
            self._due = True
        if self._hold is not None and not self._due:
            return self._hold
        lane = measure()
        if lane.held and self._hold is not None:
            self.stale_skips += 1
            return self._hold
        self._path = midlane_path(lane, state, self.params.spacing)
        self._hold = PlanStep(self._path, False)
        self._due = False
        self.replans += 1
        return PlanStep(self._path, True)


def midlane_path(lane: LaneModel, state: VehicleState, spacing: float) -> PlannedPath:
    """The mid-lane polynomial of ``lane`` as a world-frame path from the rear axle
    (compiled: :func:`planner.kernels.midlane_rows`)."""
    view, step = float(lane.view_range), float(spacing)
    rows = midlane_rows(lane.mid, view, step, float(state.x), float(state.y), float(state.yaw))
    return PlannedPath.from_rows(rows)

"""The mid-lane baseline: follow the camera's mid-lane polynomial.

Two paths (``MidlaneParams.path``):

- ``"g2"`` (default): each replan moves from the path being followed (its position,
  heading and curvature abreast the car) onto the new mid-lane over one period, and on
  along the camera's cubic (the LDM's g2 path with zero offsets, :mod:`planner.ldm`:
  quintic Hermite pieces, which reproduce a cubic exactly). Its curvature is continuous at
  replans: the comfort reference the LDM is compared with.
- ``"cubic"``: the camera's cubic from the rear axle, held for ``period`` cycles (the
  baseline before: its curvature steps by 30-80 % at each replan on sharp roads, as the
  cubic fitted 150 m ahead changes).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from planner.defaults import NODE_DISTANCES
from planner.kernels import midlane_rows
from planner.params import LDMParams, MidlaneParams
from planner.types import LaneModel, PlannedPath, PlanStep, VehicleState

if TYPE_CHECKING:
    from planner.ldm import ReplanSpec


class ZeroOffsets:
    """The offset model of a planner that keeps to the mid-lane."""

    uses_positions = False  # planner.offsets.OffsetModel
    no_offsets = True  # planner.offsets.OffsetModel: zero whatever the bound

    def offsets(self, kappa: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """No offset at any node."""
        return np.zeros(np.shape(kappa))


class MidlanePlanner:
    """Plans the mid-lane of the latest lane measurement, every ``period`` cycles.

    A held (stale) measurement does not replan: the previous path is kept and the
    planner asks again every cycle until a fresh measurement arrives. ``view_range`` [m]
    (the camera's) and ``dt`` [s] (the loop's) shape the ``g2`` path's nodes and its
    transition.
    """

    def __init__(
        self, params: MidlaneParams | None = None, view_range: float = 150.0, dt: float = 0.05
    ) -> None:
        self.params = params or MidlaneParams()
        self._smooth = None
        if self.params.path == "g2":
            from planner.ldm import LDMPlanner, pulled_in

            nodes = tuple(pulled_in(np.array(NODE_DISTANCES), view_range).tolist())
            ldm = LDMParams(
                node_distances=nodes, path="g2", period=self.params.period,
                spacing=self.params.spacing,
            )  # fmt: skip
            self._smooth = LDMPlanner(ldm, ZeroOffsets(), view_range, dt=dt)
        self._path: PlannedPath | None = None
        self._hold: PlanStep | None = None  # the answer while following the current path
        self._due = True
        self.replans = 0
        self.stale_skips = 0

    def replan_now(self) -> None:
        """Replan at the next call of :meth:`plan`, whatever the cycle."""
        self._due = True
        if self._smooth is not None:
            self._smooth.replan_now()

    def reset(self) -> None:
        """Forget the current path."""
        if self._smooth is not None:
            self._smooth.reset()
        self._path = None
        self._hold = None
        self._due = True
        self.replans = 0
        self.stale_skips = 0

    def held_until(self, k: int) -> int:
        """The first step from ``k`` on at which :meth:`plan` may do more than return the
        held path (the loop runs the steps before it without asking: :mod:`sim.run.fast`)."""
        if self._smooth is not None:
            return self._smooth.held_until(k)
        if self._hold is None or self._due:
            return k
        period = self.params.period
        return -(-k // period) * period

    def compiled_replan(self, view_range: float) -> ReplanSpec | None:
        """The ``g2`` path's :meth:`planner.ldm.LDMPlanner.compiled_replan` (None for the
        ``cubic`` one, and for a class that plans its own way)."""
        own = all(
            getattr(type(self), name) is getattr(MidlanePlanner, name)
            for name in ("plan", "held_until", "adopt")
        )
        if self._smooth is None or not own:
            return None
        return self._smooth.compiled_replan(view_range)

    def adopt(self, path: PlannedPath, kappa: np.ndarray, count: int, pulled: bool) -> None:
        """Take over ``count`` replans a kernel made as :meth:`plan` would."""
        smooth = self._smooth
        assert smooth is not None
        smooth.adopt(path, kappa, count, pulled)
        self.replans, self.stale_skips = smooth.replans, smooth.stale_skips
        self._path = smooth.path

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        """Replan on the cycle, else keep following the previous path in the world frame."""
        if self._smooth is not None:
            step = self._smooth.plan(k, state, measure)
            smooth = self._smooth
            self.replans, self.stale_skips = smooth.replans, smooth.stale_skips
            self._path = smooth.path
            return step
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

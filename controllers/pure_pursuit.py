"""Pure pursuit: steer the rear axle onto the circle through a look-ahead point.

``steer = atan(2 L sin(alpha) / l_d)`` with ``alpha`` the bearing of the path point at
distance ``l_d = max(min_lookahead, lookahead_gain * v)`` from the rear axle
(the authors' controller: 0.34 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.base import PathTracker, wrap
from planner.types import PlannedPath, VehicleState


@dataclass(frozen=True)
class PurePursuitParams:
    """Parameters of pure pursuit."""

    lookahead_gain: float = 0.34  # [s]
    min_lookahead: float = 3.0  # [m]
    wheelbase: float = 2.686  # [m]


class PurePursuit(PathTracker):
    """Pure-pursuit steering."""

    def __init__(self, params: PurePursuitParams | None = None) -> None:
        super().__init__()
        self.params = params or PurePursuitParams()

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        """Steering command [rad]."""
        p = self.params
        i, _, _ = self._locate(path, state.x, state.y, replanned)
        ld = max(p.min_lookahead, p.lookahead_gain * state.v)
        tx, ty = path.point_at_distance(state.x, state.y, i, ld)
        alpha = wrap(math.atan2(ty - state.y, tx - state.x) - state.yaw)
        return math.atan(2.0 * p.wheelbase * math.sin(alpha) / ld)

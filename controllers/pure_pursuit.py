"""Pure pursuit: steer the rear axle onto the circle through a look-ahead point.

``steer = atan(2 L sin(alpha) / l_d)`` with ``alpha`` the bearing of the path point at
distance ``l_d = max(min_lookahead, lookahead_gain * v)`` from the rear axle
(the authors' controller: 0.34 s).
"""

from __future__ import annotations

import math

from controllers.base import PathTracker, wrap
from controllers.params import PurePursuitParams
from planner.types import PlannedPath, VehicleState


class PurePursuit(PathTracker):
    """Pure-pursuit steering of a car with the given wheelbase [m]."""

    def __init__(self, params: PurePursuitParams | None = None, *, wheelbase: float) -> None:
        super().__init__()
        self.params = params or PurePursuitParams()
        self.wheelbase = wheelbase  # [m]

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        """Steering command [rad]."""
        p = self.params
        i, _, _ = self._locate(path, state.x, state.y, replanned)
        ld = max(p.min_lookahead, p.lookahead_gain * state.v)
        tx, ty = path.point_at_distance(state.x, state.y, i, ld)
        alpha = wrap(math.atan2(ty - state.y, tx - state.x) - state.yaw)
        return math.atan(2.0 * self.wheelbase * math.sin(alpha) / ld)

"""Pure pursuit: steer the rear axle onto the circle through a look-ahead point.

``steer = atan(2 L sin(alpha) / l_d)`` with ``alpha`` the bearing of the path point at
distance ``l_d = max(min_lookahead, lookahead_gain * v)`` from the rear axle
(the authors' controller: 0.34 s). The law: :func:`controllers.laws.pure_pursuit_law`.
"""

from __future__ import annotations

from controllers.base import PathTracker
from controllers.laws import PURE_PURSUIT
from controllers.params import PurePursuitParams
from planner.types import KernelSpec


class PurePursuit(PathTracker):
    """Pure-pursuit steering of a car with the given wheelbase [m]."""

    def __init__(self, params: PurePursuitParams | None = None, *, wheelbase: float) -> None:
        self.params = params or PurePursuitParams()
        self.wheelbase = wheelbase  # [m]
        p = self.params
        super().__init__(
            KernelSpec(PURE_PURSUIT, (float(wheelbase), p.lookahead_gain, p.min_lookahead))
        )

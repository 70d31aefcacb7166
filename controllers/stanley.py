"""Stanley: heading error plus an arctangent of the front axle's cross-track error.

``steer = heading_error + atan(gain * e / (softening + v))`` with ``e`` the cross-track
error of the front-axle centre (positive when the path is to its left), after Hoffmann
et al. (2007).
"""

from __future__ import annotations

import math

from controllers.base import PathTracker, path_heading, wrap
from controllers.params import StanleyParams
from planner.types import PlannedPath, VehicleState


class Stanley(PathTracker):
    """Stanley steering at the front axle of a car with the given wheelbase [m]."""

    def __init__(self, params: StanleyParams | None = None, *, wheelbase: float) -> None:
        super().__init__()
        self.params = params or StanleyParams()
        self.wheelbase = wheelbase  # [m]

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        """Steering command [rad]."""
        p = self.params
        fx = state.x + self.wheelbase * math.cos(state.yaw)
        fy = state.y + self.wheelbase * math.sin(state.yaw)
        i, t, d = self._locate(path, fx, fy, replanned)
        heading_error = wrap(path_heading(path, i, t) - state.yaw)
        return heading_error + math.atan2(-p.gain * d, p.softening + state.v)

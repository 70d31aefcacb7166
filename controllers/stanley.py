"""Stanley: heading error plus an arctangent of the front axle's cross-track error.

``steer = heading_error + atan(gain * e / (softening + v))`` with ``e`` the cross-track
error of the front-axle centre (positive when the path is to its left), after Hoffmann
et al. (2007).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.base import wrap
from planner.types import PlannedPath, VehicleState


@dataclass(frozen=True)
class StanleyParams:
    """Parameters of the Stanley controller."""

    gain: float = 2.0  # [1/s]
    softening: float = 1.0  # [m/s]
    wheelbase: float = 2.686  # [m]


class Stanley:
    """Stanley steering at the front axle."""

    def __init__(self, params: StanleyParams | None = None) -> None:
        self.params = params or StanleyParams()
        self._hint = 0

    def reset(self) -> None:
        """Forget the path search hint."""
        self._hint = 0

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        """Steering command [rad]."""
        p = self.params
        if replanned:
            self._hint = 0
        fx = state.x + p.wheelbase * math.cos(state.yaw)
        fy = state.y + p.wheelbase * math.sin(state.yaw)
        i, t, d = path.locate(fx, fy, self._hint)
        self._hint = i
        h0, h1 = float(path.heading[i]), float(path.heading[i + 1])
        heading_error = wrap(h0 + t * wrap(h1 - h0) - state.yaw)
        return heading_error + math.atan2(-p.gain * d, p.softening + state.v)

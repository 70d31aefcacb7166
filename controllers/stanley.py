"""Stanley: heading error plus an arctangent of the front axle's cross-track error.

``steer = heading_error + atan(gain * e / (softening + v))`` with ``e`` the cross-track
error of the front-axle centre (positive when the path is to its left), after Hoffmann
et al. (2007). The law: :func:`controllers.laws.stanley_law`.
"""

from __future__ import annotations

from controllers.base import PathTracker
from controllers.laws import STANLEY
from controllers.params import StanleyParams
from planner.types import KernelSpec


class Stanley(PathTracker):
    """Stanley steering at the front axle of a car with the given wheelbase [m]."""

    def __init__(self, params: StanleyParams | None = None, *, wheelbase: float) -> None:
        self.params = params or StanleyParams()
        self.wheelbase = wheelbase  # [m]
        p = self.params
        super().__init__(KernelSpec(STANLEY, (float(wheelbase), p.gain, p.softening)))

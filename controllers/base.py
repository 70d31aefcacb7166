"""The controller seam."""

from __future__ import annotations

import math
from typing import Protocol

from planner.types import PlannedPath, VehicleState


class Controller(Protocol):
    """A lateral controller: a steering command from the vehicle state and the path."""

    def reset(self) -> None:
        """Forget internal state (search hints, integrators) before a new run."""

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        """Road-wheel angle command [rad]; ``replanned`` says the path is new this step."""
        ...


def wrap(angle: float) -> float:
    """An angle in ``[-pi, pi)``."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi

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


class PathTracker:
    """Shared by the controllers: where the car is on the path, searched from the last time.

    A new path (``replanned``) restarts the search at its start.
    """

    def __init__(self) -> None:
        self._hint = 0

    def reset(self) -> None:
        """Forget the path search hint."""
        self._hint = 0

    def _locate(
        self, path: PlannedPath, x: float, y: float, replanned: bool
    ) -> tuple[int, float, float]:
        i, t, d = path.locate(x, y, 0 if replanned else self._hint)
        self._hint = i
        return i, t, d


def path_heading(path: PlannedPath, i: int, t: float) -> float:
    """Heading of the path at fraction ``t`` of segment ``i`` [rad]."""
    h0, h1 = float(path.heading[i]), float(path.heading[i + 1])
    return h0 + t * wrap(h1 - h0)


def wrap(angle: float) -> float:
    """An angle in ``[-pi, pi)``."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi

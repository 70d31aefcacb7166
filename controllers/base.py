"""The controller seam, and the base of the built-in controllers."""

from __future__ import annotations

from typing import Protocol

from controllers.laws import steer_command
from planner.types import KernelSpec, PlannedPath, VehicleState


class Controller(Protocol):
    """A lateral controller: a steering command from the vehicle state and the path.

    Optional: ``kernel() -> KernelSpec``, the compiled law (:mod:`controllers.laws`) that
    ``steer`` runs, with its parameters. A controller that has it (defined in the class
    that defines ``steer``) is run by the loop's compiled fast path between replans.
    """

    def reset(self) -> None:
        """Forget internal state (search hints, integrators) before a new run."""

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        """Road-wheel angle command [rad]; ``replanned`` says the path is new this step."""
        ...


class PathTracker:
    """A built-in controller: one compiled steering law of :mod:`controllers.laws`.

    ``hint`` is the segment of the path where the last search for the car ended; a new
    path (``replanned``) restarts the search at its start. The fast path reads and writes
    it between its kernel calls.
    """

    def __init__(self, spec: KernelSpec) -> None:
        self.hint = 0
        self._spec = spec
        self._ctl = spec.array

    def reset(self) -> None:
        """Forget the path search hint."""
        self.hint = 0

    def kernel(self) -> KernelSpec:
        """The law this controller runs and its parameters."""
        return self._spec

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        """Steering command [rad]."""
        command, self.hint = steer_command(
            self._spec.kind, self._ctl, state.x, state.y, state.yaw, state.v, state.vy,
            state.yaw_rate, state.steer, path.rows, path.spacing,
            0 if replanned else self.hint, path.memo, path.memo_segment,
        )  # fmt: skip
        return float(command)

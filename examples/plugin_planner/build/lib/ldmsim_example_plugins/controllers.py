"""A controller of ldmsim's ``Controller`` protocol: proportional feedback on the rear
axle's lateral and heading error, with the path's curvature fed forward.

``steer = L kappa - k_lateral e - k_heading e_psi`` with ``e`` the rear axle's signed
offset from the path (left positive), ``e_psi`` the car's heading minus the path's
(counter-clockwise positive), ``L`` the wheelbase (from the context's VehicleParams).
"""

from __future__ import annotations

import math

from planner.types import PlannedPath, VehicleState


class LateralP:
    """Proportional lateral control (module docstring)."""

    def __init__(self, k_lateral: float = 0.05, k_heading: float = 0.8, wheelbase: float = 2.686):
        self.k_lateral, self.k_heading, self.wheelbase = k_lateral, k_heading, wheelbase
        self._hint = 0

    @classmethod
    def from_options(cls, options: dict[str, float], context: object) -> LateralP:
        """Options as keyword arguments, the wheelbase from the scenario's car."""
        vehicle = getattr(context, "vehicle", None)
        wheelbase = float(getattr(vehicle, "wheelbase", 2.686))
        return cls(**{"wheelbase": wheelbase, **options})

    def reset(self) -> None:
        self._hint = 0

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        i, t, e = path.locate(state.x, state.y, 0 if replanned else self._hint)
        self._hint = i
        h0, h1 = float(path.heading[i]), float(path.heading[i + 1])
        heading = h0 + t * math.remainder(h1 - h0, 2.0 * math.pi)
        e_psi = math.remainder(state.yaw - heading, 2.0 * math.pi)
        kappa = float(path.curvature[i]) + t * float(path.curvature[i + 1] - path.curvature[i])
        return math.atan(self.wheelbase * kappa) - self.k_lateral * e - self.k_heading * e_psi

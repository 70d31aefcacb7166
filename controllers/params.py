"""Parameter sets of the controllers (light: the scenario schema imports them).

Each controller also takes the car's geometry from the vehicle parameters
(:class:`sim.config.world.VehicleParams`), never a copy of it.
"""

from __future__ import annotations

from pydantic import Field

from planner.params import Params


class PurePursuitParams(Params):
    """Parameters of pure pursuit."""

    lookahead_gain: float = Field(0.34, gt=0.0, le=5.0)  # [s]
    min_lookahead: float = Field(3.0, gt=0.0, le=100.0)  # [m]


class StanleyParams(Params):
    """Parameters of the Stanley controller."""

    gain: float = Field(2.0, gt=0.0, le=50.0)  # [1/s]
    softening: float = Field(1.0, ge=0.0, le=50.0)  # [m/s]


class LQRParams(Params):
    """Weights by Bryson's rule: the inverse squares of the values deemed acceptable."""

    max_lateral_error: float = Field(0.2, gt=0.0, le=10.0)  # [m]
    max_heading_error: float = Field(0.05, gt=0.0, le=1.0)  # [rad]
    max_steer_effort: float = Field(0.02, gt=0.0, le=1.0)  # [rad] steering command

"""The base of every parameter set: a frozen, strict pydantic model.

A parameter set is defined once, as a subclass of :class:`Params` in a light module
beside the code that uses it (here, the planners'); the scenario schema
(:mod:`sim.config.scenario`) composes these classes, so the file format and the runtime
share one definition (names, units, defaults, ranges).
Construction is by keyword only; unknown keys are an error.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

DEFAULT_NODES = (10.0, 39.0, 137.0)  # [m] the paper's node distances, Eq. 8


class Params(BaseModel):
    """Frozen, keyword-only, unknown keys rejected."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class MidlaneParams(Params):
    """Parameters of the mid-lane planner."""

    period: int = Field(30, ge=1, le=100000)  # [cycles] between replans, as the LDM's
    spacing: float = Field(1.0, ge=0.1, le=10.0)  # [m] path sample spacing along x


class LDMParams(Params):
    """Node points, offset limit, path sampling and retrigger of the planner."""

    node_distances: tuple[Annotated[float, Field(gt=0.0, le=300.0)], ...] = DEFAULT_NODES  # [m]
    offset_limit: float = Field(1.25, gt=0.0, le=3.0)  # [m]
    # scales offsets toward the centre line (left) while the lane model reports an
    # oncoming vehicle near; 1 = traffic-blind (the paper)
    oncoming_factor: float = Field(1.0, ge=0.0, le=1.0)  # [-]
    spacing: float = Field(1.0, ge=0.1, le=10.0)  # [m] path samples
    period: int = Field(30, ge=1, le=100000)  # [cycles] cyclic retrigger
    max_deviation: float | None = Field(None, gt=0.0, le=10.0)  # [m] event: off the path
    curvature_change: float | None = Field(None, gt=0.0, le=0.1)  # [1/m] event: preview
    curvature_check_period: int = Field(5, ge=1, le=1000)  # [cycles]
    min_remaining: float | None = Field(None, gt=0.0, le=300.0)  # [m] event: path ahead

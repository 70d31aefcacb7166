"""The base of every parameter set: a frozen, strict pydantic model.

A parameter set is defined once, as a subclass of :class:`Params` in a light module
beside the code that uses it (here, the planners'); the scenario schema
(:mod:`sim.config.scenario`) composes these classes, so the file format and the runtime
share one definition (names, units, defaults, ranges).
Construction is by keyword only; unknown keys are an error.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

DEFAULT_NODES = (10.0, 39.0, 137.0)  # [m] the paper's node distances, Eq. 8


class Params(BaseModel):
    """Frozen, keyword-only, unknown keys rejected, no NaN or infinity anywhere."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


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
    # where the subsection curvatures come from: "cubic" the camera's mid-lane cubic (as
    # before), "corridor" a curvature map the camera made on an earlier pass (the
    # authors' input), "road" the map's exact curvature (an HD-map planner)
    curvature_source: Literal["cubic", "corridor", "road"] = "cubic"
    # the path through the nodes: "g1" the paper's G1 Euler curves, "g2" curvature-
    # continuous quintics that move from the current path onto the new plan over
    # `transition` (see planner.ldm)
    path: Literal["g1", "g2"] = "g1"
    transition: float | None = Field(None, gt=0.0, le=10.0)  # [s] g2; None: one period
    # "fixed": offsets within +-offset_limit (the paper); "lane": within the lane the
    # camera sees, less half the body's width and `margin`
    offset_bound: Literal["fixed", "lane"] = "fixed"
    margin: float = Field(0.1, ge=0.0, le=2.0)  # [m] body to lane border, offset_bound "lane"
    # where the planned path would ask more lateral acceleration at the current speed,
    # the offsets' change from the current path is scaled back (None: no limit)
    max_lateral_accel: float | None = Field(None, gt=0.0, le=15.0)  # [m/s^2]

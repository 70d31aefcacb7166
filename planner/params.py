"""The base of every parameter set: a frozen, strict pydantic model.

A parameter set is defined once, as a subclass of :class:`Params` in a light module
beside the code that uses it (here, the planners'); the scenario schema
(:mod:`sim.config.scenario`) composes these classes, so the file format and the runtime
share one definition (names, units, defaults, ranges).
Construction is by keyword only; unknown keys are an error.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from planner import defaults
from planner.errors import PlannerConfigError

DEFAULT_NODES = defaults.NODE_DISTANCES  # [m] the paper's node distances, Eq. 8
MIN_NODE_GAP = 1.0  # [m] between node points, and from the car to the first
MAX_NODE = 300.0  # [m] the farthest node any camera here sees


def check_node_distances(
    distances: Sequence[float], view_range: float | None = None
) -> tuple[float, ...]:
    """The node-distance rule, written once (:class:`LDMParams` applies it; the scenario
    file, parameter files, the planner and calibration all ask it): at least one node,
    strictly increasing, each at least ``MIN_NODE_GAP`` from the one before (the first
    from the car), the last within ``(0, MAX_NODE]`` and, given one, the camera's
    ``view_range``. Raises :class:`planner.errors.PlannerConfigError` saying which.
    """
    d = tuple(float(v) for v in distances)
    if not d:
        raise PlannerConfigError("at least one node is needed")
    if any(b <= a for a, b in itertools.pairwise(d)):
        raise PlannerConfigError("must be strictly increasing")
    if any(b - a < MIN_NODE_GAP for a, b in itertools.pairwise((0.0, *d))):
        raise PlannerConfigError(
            f"nodes must be at least {MIN_NODE_GAP:g} m apart (and from the car)"
        )
    if d[-1] > MAX_NODE:
        raise PlannerConfigError(f"the last node is beyond {MAX_NODE:g} m")
    if view_range is not None and d[-1] > view_range:
        raise PlannerConfigError(
            f"the last node at {d[-1]:g} m is beyond the sensor's view range "
            f"{view_range:g} m (allowed (0, {view_range:g}])"
        )
    return d


class Params(BaseModel):
    """Frozen, keyword-only, unknown keys rejected, no NaN or infinity anywhere."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class MidlaneParams(Params):
    """Parameters of the mid-lane planner."""

    period: int = Field(defaults.PERIOD, ge=1, le=100000)  # [cycles] between replans, as the LDM's
    spacing: float = Field(1.0, ge=0.1, le=10.0)  # [m] path sample spacing along x
    # "g2": from the current path onto the new mid-lane over one period, curvature
    # continuous (the LDM's g2 with zero offsets); "cubic": the camera's cubic as it is,
    # held for the period (its curvature steps at each replan)
    path: Literal["g2", "cubic"] = "g2"


class LDMParams(Params):
    """Node points, offset limit, path sampling and retrigger of the planner."""

    node_distances: tuple[Annotated[float, Field(gt=0.0, le=MAX_NODE)], ...] = DEFAULT_NODES  # [m]
    offset_limit: float = Field(1.25, gt=0.0, le=3.0)  # [m]
    # scales offsets toward the centre line (left) while the lane model reports an
    # oncoming vehicle near; 1 = traffic-blind (the paper)
    oncoming_factor: float = Field(1.0, ge=0.0, le=1.0)  # [-]
    spacing: float = Field(1.0, ge=0.1, le=10.0)  # [m] path samples
    period: int = Field(defaults.PERIOD, ge=1, le=100000)  # [cycles] cyclic retrigger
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
    # camera sees, the body on the whole planned path `margin` inside it (0.5 s ahead
    # on; the offsets scaled back toward the mid-lane where it would not be)
    offset_bound: Literal["fixed", "lane"] = "fixed"
    margin: float = Field(0.1, ge=0.0, le=2.0)  # [m] body to lane border, offset_bound "lane"
    # where the planned path would ask more lateral acceleration, at the speed the car
    # will have at each of its points (the lane model's speed_ahead), the offsets' change
    # from the current path is scaled back (None: no limit)
    max_lateral_accel: float | None = Field(None, gt=0.0, le=15.0)  # [m/s^2]

    @field_validator("node_distances")
    @classmethod
    def _node_rule(cls, value: tuple[float, ...]) -> tuple[float, ...]:
        return check_node_distances(value)

    def check_view(self, view_range: float) -> None:
        """The nodes against a camera's view range (:func:`check_node_distances`)."""
        check_node_distances(self.node_distances, view_range)

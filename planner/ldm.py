"""The Linear Driver Model (LDM) planner of Igneczi et al., and its extension (ELDM).

The four models of the paper (Sec. 5.1), each a part of this planner:

**Node-point model.** ``N >= 1`` node points at distances ``node_distances`` (default
10, 39, 137 m, Eq. 8) ahead of the planning origin. A node sits on the mid-lane at the
given **straight-line distance** from the origin (as in the authors' code, not arc
length): the first point of the lane model's mid-lane polynomial that far away.

**Curvature input (Eq. 5).** The mean road curvature of each subsection (origin to node 1,
node 1 to node 2, ...), computed **analytically from the mid-lane cubic**: the mean of the
curvature over arc length is the change of the polynomial's heading ``atan(y')`` divided
by the subsection's arc length (Gauss-Legendre). Curvature is in 1/m inside, so ``P`` is
in metres per (1/m). The authors publish ``P`` for curvature in units of 1e-3 1/m
(``U = kappa / 1e-3``): give such a matrix with ``curvature_unit = "1e-3/m"``.

**Offset model (Eq. 7).** LDM: ``delta = P kappa`` (``P`` is ``N x N``). ELDM (the
authors' later model): ``delta = P_left max(kappa, 0) + P_right min(kappa, 0) +
straight``, separate left- and right-curve matrices and a constant straight-road offset.
Offsets are clipped to ``+-offset_limit`` (1.25 m) and applied perpendicular to the
mid-lane at the node (Eq. 3): ``X = x_n - sin(theta_n) delta``, ``Y = y_n + cos(theta_n)
delta``. Positive offsets are to the left.

**Curve-fitting model.** One G1 clothoid per segment (origin -> node 1 -> ... -> node N),
matching position and heading at both ends: at a node the heading is the road's (the
mid-lane polynomial's) orientation there; at the origin it is the **current planned
path's state**: the point of the path being followed nearest the car (the rear axle),
with that path's heading, so a replan continues the path the car is on without a jump.
The first plan starts at the car's pose. A fit that cannot be made (coincident nodes,
impossible headings) keeps the previous path and is counted in ``fallbacks``.

**Traffic.** With ``oncoming_factor < 1``, offsets toward the centre line are scaled by
it while the lane model reports an oncoming vehicle near (the authors gate their
offsets on oncoming traffic); the paper's planner is traffic-blind (factor 1).

**Retrigger model.** Cyclic, every ``period`` cycles (default 30 = 1.5 s at 20 Hz); and,
the paper's future work, optional events: the car deviating from the path by more than
``max_deviation``, the preview curvature changing by more than ``curvature_change`` since
the last plan (checked every ``curvature_check_period`` cycles), or less than
``min_remaining`` metres of path left ahead. Between replans the previous path is
followed in the world frame.

The paper's two simulation modes are offset models too: *validation* uses ``P``
(:class:`LinearOffsets`, :class:`ExtendedOffsets`), *estimation* reads the node offsets
from a reference (human) path (:class:`ReferenceOffsets`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from planner.clothoid import FitFailure, G1Fitter, Segment, sample_chain
from planner.kernels import lane_nodes
from planner.types import LaneModel, PlannedPath, PlanStep, VehicleState

FloatArray = NDArray[np.float64]
CurvatureUnit = Literal["1/m", "1e-3/m"]
CURVATURE_UNITS: dict[str, float] = {"1/m": 1.0, "1e-3/m": 1e-3}  # [1/m] per unit
DEFAULT_NODES = (10.0, 39.0, 137.0)  # [m] Eq. 8
#: The authors' published matrix of their driver 8 (rows near, mid, far node), for
#: curvature in 1e-3 1/m (shared/reference).
DRIVER8_P = ((2.751, -2.949, 0.327), (-0.040, 0.460, -0.297), (-1.177, 1.340, -0.023))


class PlannerConfigError(ValueError):
    """Parameters of a planner that cannot work; the message says which and why."""


def validate_nodes(distances: Sequence[float], view_range: float) -> tuple[float, ...]:
    """Node distances: at least one, positive, strictly increasing, inside the view range."""
    d = tuple(float(v) for v in distances)
    if not d:
        raise PlannerConfigError("node_distances: at least one node is needed")
    if d[0] <= 0.0:
        raise PlannerConfigError(f"node_distances: {d[0]} m must be > 0")
    if any(b <= a for a, b in itertools.pairwise(d)):
        raise PlannerConfigError(f"node_distances {list(d)} must be strictly increasing")
    if d[-1] > view_range:
        raise PlannerConfigError(
            f"node_distances: the last node at {d[-1]} m is beyond the sensor's view range "
            f"{view_range} m (allowed (0, {view_range}])"
        )
    return d


def to_internal(matrix: Sequence[Sequence[float]] | FloatArray, unit: str) -> FloatArray:
    """A matrix for curvature in ``unit`` as metres per (1/m)."""
    if unit not in CURVATURE_UNITS:
        raise PlannerConfigError(f"curvature_unit {unit!r} is not one of {list(CURVATURE_UNITS)}")
    return np.asarray(matrix, dtype=float) / CURVATURE_UNITS[unit]


# -- offset models ------------------------------------------------------------------------


class OffsetModel(Protocol):
    """Node offsets from the curvature inputs (and, for estimation, the node positions)."""

    def offsets(self, kappa: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
        """Offsets [m, left +] at the nodes; ``x``, ``y``: the nodes on the mid-lane (world)."""
        ...


@dataclass(frozen=True)
class LinearOffsets:
    """LDM, Eq. 7: ``delta = P kappa``; ``P`` in metres per (1/m)."""

    P: FloatArray

    def offsets(self, kappa: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
        """``P @ kappa``."""
        return np.asarray(self.P @ kappa, dtype=float)


@dataclass(frozen=True)
class ExtendedOffsets:
    """ELDM: ``P_left max(kappa, 0) + P_right min(kappa, 0) + straight``."""

    P_left: FloatArray  # [m per 1/m]
    P_right: FloatArray  # [m per 1/m]
    straight: FloatArray  # [m]

    def offsets(self, kappa: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
        """Left and right curvature through their own matrices, plus the constant."""
        return np.asarray(
            self.P_left @ np.maximum(kappa, 0.0)
            + self.P_right @ np.minimum(kappa, 0.0)
            + self.straight,
            dtype=float,
        )


@dataclass(frozen=True)
class ReferenceOffsets:
    """Model estimation: the offsets a reference path has at the nodes.

    ``lookup(x, y)`` gives the reference path's lateral offset from the mid-lane at world
    points on the mid-lane (the caller builds it from the road and the human path).
    """

    lookup: Callable[[FloatArray, FloatArray], FloatArray]

    def offsets(self, kappa: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
        """The reference's offsets at the nodes."""
        return np.asarray(self.lookup(x, y), dtype=float)


# -- planner --------------------------------------------------------------------------------


@dataclass(frozen=True)
class RetriggerParams:
    """When to replan (see the module docstring)."""

    period: int = 30  # [cycles]
    max_deviation: float | None = None  # [m]
    curvature_change: float | None = None  # [1/m]
    curvature_check_period: int = 5  # [cycles]
    min_remaining: float | None = None  # [m]


@dataclass(frozen=True)
class LDMParams:
    """Node points, offset limit, path sampling and retrigger of the planner."""

    node_distances: tuple[float, ...] = DEFAULT_NODES  # [m]
    offset_limit: float = 1.25  # [m]
    oncoming_factor: float = 1.0  # [-] scales offsets toward the centre line (left) when
    # the lane model reports an oncoming vehicle near; 1 = traffic-blind (the paper)
    spacing: float = 1.0  # [m] path samples
    retrigger: RetriggerParams = field(default_factory=RetriggerParams)
    record: bool = False  # keep (k, kappa, delta) of every replan in `log`


@dataclass(frozen=True)
class PlanRecord:
    """What one replan saw and chose."""

    k: int
    kappa: FloatArray  # [1/m] subsection curvatures
    delta: FloatArray  # [m] node offsets after clipping
    nodes: FloatArray  # (2, N) world positions of the offset nodes


@dataclass
class _Plan:
    geometry: LaneGeometry
    kappa: FloatArray
    delta: FloatArray
    nodes: FloatArray
    segments: list[Segment]


@dataclass(frozen=True)
class LaneGeometry:
    """Node points on the mid-lane in the vehicle frame, and the subsection curvatures."""

    x: FloatArray  # [m]
    y: FloatArray  # [m]
    heading: FloatArray  # [rad] mid-lane heading at the nodes
    kappa: FloatArray  # [1/m] mean curvature of each subsection


def lane_geometry(lane: LaneModel, ox: float, oy: float, distances: FloatArray) -> LaneGeometry:
    """Nodes at straight-line ``distances`` from ``(ox, oy)`` and the curvature inputs.

    The first subsection starts on the mid-lane abreast of the origin (``x = ox``).
    """
    g = lane_nodes(lane.mid, ox, oy, distances)
    return LaneGeometry(g[0], g[1], g[2], g[4])


class LDMPlanner:
    """The paper's planner behind the :class:`planner.types.Planner` protocol."""

    def __init__(self, params: LDMParams, offsets: OffsetModel, view_range: float) -> None:
        self.params = params
        self.offset_model = offsets
        self._distances = np.array(validate_nodes(params.node_distances, view_range))
        r = params.retrigger
        self._events = (
            r.max_deviation is not None
            or r.min_remaining is not None
            or r.curvature_change is not None
        )
        self._fitter = G1Fitter()
        self.log: list[PlanRecord] = []
        self.reset()

    def reset(self) -> None:
        """Forget the current path and the counters."""
        self._path: PlannedPath | None = None
        self._hold: PlanStep | None = None
        self._hint = 0
        self._due = True
        self._last_kappa: FloatArray | None = None
        self.replans = 0
        self.fallbacks = 0
        self.stale_skips = 0
        self.event_replans = 0
        self.log = []

    # -- triggers --------------------------------------------------------------------
    def _event(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> bool:
        r = self.params.retrigger
        path = self._path
        assert path is not None
        if r.max_deviation is not None or r.min_remaining is not None:
            i, t, d = path.locate(state.x, state.y, self._hint)
            self._hint = i
            if r.max_deviation is not None and abs(d) > r.max_deviation:
                return True
            if r.min_remaining is not None:
                ahead = path.length - (float(path.s[i]) + t * float(path.s[i + 1] - path.s[i]))
                if ahead < r.min_remaining:
                    return True
        if (
            r.curvature_change is not None
            and self._last_kappa is not None
            and k % r.curvature_check_period == 0
        ):
            lane = measure()
            if not lane.held:
                geo = lane_geometry(lane, 0.0, lane.mid[0], self._distances)
                if np.abs(geo.kappa - self._last_kappa).max() > r.curvature_change:
                    return True
        return False

    # -- planning --------------------------------------------------------------------
    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        """Follow the current path, or replan on the cycle or on an event."""
        if k % self.params.retrigger.period == 0:
            self._due = True
        if self._hold is not None and not self._due:
            if not (self._events and self._event(k, state, measure)):
                return self._hold
            self.event_replans += 1
        lane = measure()
        if lane.held and self._hold is not None:
            self.stale_skips += 1
            return self._hold
        planned = self._replan(k, state, lane)
        if planned is None:
            self.fallbacks += 1
            self._due = False
            if self._hold is not None:
                return self._hold
            planned = self._replan(k, state, lane, zero_offsets=True)
            if planned is None:
                raise RuntimeError(f"step {k}: no path can be planned even on the mid-lane")
        self._path = planned
        self._hold = PlanStep(planned, False)
        self._hint = 0
        self._due = False
        self.replans += 1
        return PlanStep(planned, True)

    def _origin(self, state: VehicleState) -> tuple[float, float, float]:
        """Origin pose in the vehicle frame: on the current path abreast the car."""
        path = self._path
        if path is None:
            return 0.0, 0.0, 0.0
        i, t, _ = path.locate(state.x, state.y, self._hint)
        px = float(path.x[i]) + t * float(path.x[i + 1] - path.x[i])
        py = float(path.y[i]) + t * float(path.y[i + 1] - path.y[i])
        h0, h1 = float(path.heading[i]), float(path.heading[i + 1])
        heading = h0 + t * math.remainder(h1 - h0, 2.0 * math.pi)
        c, s = math.cos(state.yaw), math.sin(state.yaw)
        dx, dy = px - state.x, py - state.y
        return c * dx + s * dy, c * dy - s * dx, math.remainder(heading - state.yaw, 2 * math.pi)

    def _replan(
        self, k: int, state: VehicleState, lane: LaneModel, zero_offsets: bool = False
    ) -> PlannedPath | None:
        ox, oy, oth = self._origin(state)
        geo = lane_geometry(lane, ox, oy, self._distances)
        if not (np.all(np.isfinite(geo.kappa)) and geo.x[-1] <= lane.view_range + 1.0):
            return None
        # nodes in the world frame, on the mid-lane and offset
        c, s = math.cos(state.yaw), math.sin(state.yaw)
        wx = state.x + c * geo.x - s * geo.y
        wy = state.y + s * geo.x + c * geo.y
        if zero_offsets:
            delta = np.zeros_like(geo.x)
        else:
            raw = self.offset_model.offsets(geo.kappa, wx, wy)
            delta = np.clip(raw, -self.params.offset_limit, self.params.offset_limit)
            if lane.oncoming and self.params.oncoming_factor != 1.0:
                delta = np.where(delta > 0.0, delta * self.params.oncoming_factor, delta)
        # the chain of G1 clothoids, fitted directly in the world frame (plain floats: N
        # is small and each numpy call would cost more than the arithmetic)
        x0 = state.x + c * ox - s * oy
        y0 = state.y + s * ox + c * oy
        th0 = state.yaw + oth
        segments: list[Segment] = []
        nodes: list[tuple[float, float]] = []
        fit = self._fitter.fit
        for xi, yi, hi, di in zip(
            wx.tolist(), wy.tolist(), geo.heading.tolist(), delta.tolist(), strict=True
        ):
            h = state.yaw + hi
            xn, yn = xi - math.sin(h) * di, yi + math.cos(h) * di
            seg = fit(x0, y0, th0, xn, yn, h)
            if isinstance(seg, FitFailure):
                return None
            segments.append(seg)
            nodes.append((xn, yn))
            x0, y0, th0 = xn, yn, h
        smp = sample_chain(segments, self.params.spacing)
        if self.params.record:
            self.log.append(PlanRecord(k, geo.kappa, delta, np.array(nodes).T))
        self._last_kappa = geo.kappa
        return PlannedPath(smp.s, smp.x, smp.y, smp.theta, smp.kappa)

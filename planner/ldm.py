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

**Valid range.** The lane model says how far its cubics describe the lane
(``LaneModel.view_range``: the camera shortens it in sharp curves). Nodes beyond it are
not extrapolated: they are pulled in, spread evenly between the last node inside the range
and its end (:func:`pulled_in`), and the replan is counted in ``short_preview``. The
offset model then sees subsections shorter than it was calibrated on; that is the
planner's best information, and the count says how often it happened.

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
followed in the world frame. :meth:`LDMPlanner.replan_now` asks for a replan at the next
call (an agent choosing the offsets, a test).

**Log.** Every fit that fails is kept with its reason in ``LDMPlanner.failures``; with
``record`` set, every replan is kept in ``LDMPlanner.log`` (curvature inputs, offsets,
nodes and the wall time of the replan).

The paper's two simulation modes are offset models too: *validation* uses ``P``
(:class:`planner.offsets.LinearOffsets`, ``ExtendedOffsets``), *estimation* reads the
node offsets from a reference (human) path (``ReferenceOffsets``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from planner.clothoid import FitFailure, G1Fitter
from planner.errors import PlannerConfigError
from planner.geometry import LaneGeometry, lane_geometry
from planner.kernels import (
    NO_PATH,
    PLAN_FAILURES,
    body_clearance_kernel,
    g2_rows,
    lane_bound,
    midlane_plan,
    origin_on_path,
)
from planner.kernels import sample_chain as sample_rows
from planner.offsets import NO_NODES, OffsetModel
from planner.params import MIN_NODE_GAP, LDMParams
from planner.types import (
    LaneModel,
    PlannedPath,
    PlanStep,
    VehicleState,
    poly_eval,
    to_world,
)

FloatArray = NDArray[np.float64]
CurvatureUnit = Literal["1/m", "1e-3/m"]
CURVATURE_UNITS: dict[str, float] = {"1/m": 1.0, "1e-3/m": 1e-3}  # [1/m] per unit
#: The authors' published matrix of their driver 8 (rows near, mid, far node), for
#: curvature in 1e-3 1/m (shared/reference).
DRIVER8_P = ((2.751, -2.949, 0.327), (-0.040, 0.460, -0.297), (-1.177, 1.340, -0.023))


MARGIN_TOLERANCE = 0.01  # [m] the lane margin's tolerance (LDMPlanner._margin_floor)
MARGIN_LEAD = 0.5  # [s] ahead of the car, where the lane margin starts to count


class Body(NamedTuple):
    """The car's body about its rear axle [m]: width, front and back (negative) ends."""

    width: float
    front: float
    back: float


class ReplanSpec(NamedTuple):
    """How a kernel replans as :meth:`LDMPlanner.plan` does (:meth:`LDMPlanner.
    compiled_replan`): the path (``"g2"``: the mid-lane's, all in the kernel; ``"g1"``:
    the offsets and the G1 fits in Python, :meth:`LDMPlanner.g1_chain`), the node
    distances [m] (pulled into the camera's range: ``pulled``), the period [steps], the g2
    transition [s] and the path's sample spacing [m]."""

    path: str
    distances: FloatArray
    period: int
    transition: float
    spacing: float
    pulled: bool


def body_clearance(path: PlannedPath, state: VehicleState, lane: LaneModel, body: Body) -> float:
    """The smallest distance [m] of the body placed on the path (its corners, with the
    path's heading) inside the lane borders the camera sees, over the path's points from
    ``MARGIN_LEAD`` seconds ahead (where the car is going already: no plan moves it
    there) to the lane model's range (negative: a corner beyond a border; compiled:
    :func:`planner.kernels.body_clearance_py`)."""
    clearance = body_clearance_kernel(
        path.x, path.y, path.heading, state.x, state.y, state.yaw, lane.left, lane.right,
        MARGIN_LEAD * state.v, lane.view_range, 0.5 * body.width, body.front, body.back,
    )  # fmt: skip
    return float(clearance)


def lateral_demand(path: PlannedPath, state: VehicleState, lane: LaneModel) -> float:
    """The largest lateral acceleration [m/s^2] a path asks of the car, ``v^2 |kappa|``, at
    the speed the car will have at each of its points (the lane model's
    :class:`planner.types.SpeedAhead`, the path's arc length taken as the distance ahead:
    it starts abreast the car), or at the speed it has where that is unknown."""
    kappa = np.abs(path.curvature)
    if lane.speed_ahead is None:
        return state.v * state.v * float(kappa.max())
    v = lane.speed_ahead.at(path.s)
    return float((v * v * kappa).max())


def pulled_in(
    distances: FloatArray, view_range: float, gap: float = MIN_NODE_GAP
) -> FloatArray:
    """Node distances inside a lane model's valid range: the nodes beyond it are spread
    evenly between the last node inside and the range's end (``gap`` short of it).

    >>> pulled_in(np.array([10.0, 39.0, 137.0]), 61.0).tolist()
    [10.0, 39.0, 60.0]
    >>> pulled_in(np.array([10.0, 39.0, 137.0]), 31.0).tolist()
    [10.0, 20.0, 30.0]
    """
    end = view_range - gap
    if distances[-1] <= end:
        return distances
    keep = distances[distances < end - gap]
    start = float(keep[-1]) if keep.size else 0.0
    rest = np.linspace(start, end, distances.size - keep.size + 1)[1:]
    return np.concatenate((keep, rest))


def to_internal(matrix: Sequence[Sequence[float]] | FloatArray, unit: str) -> FloatArray:
    """A matrix for curvature in ``unit`` as metres per (1/m)."""
    if unit not in CURVATURE_UNITS:
        raise PlannerConfigError(f"curvature_unit {unit!r} is not one of {list(CURVATURE_UNITS)}")
    out: FloatArray = np.asarray(matrix, dtype=float) / CURVATURE_UNITS[unit]
    return out


# -- planner --------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlanRecord:
    """What one replan saw and chose."""

    k: int
    kappa: FloatArray  # [1/m] subsection curvatures
    delta: FloatArray  # [m] node offsets after clipping
    nodes: FloatArray  # (2, N) world positions of the offset nodes
    elapsed_s: float  # [s] wall time of the replan (inputs, offsets, fits, sampling)


Attempt = tuple[PlannedPath | FitFailure, FloatArray, float]  # (path, offsets, its figure)


def _largest_scale(
    attempt: Callable[[float], Attempt], ok: Callable[[float], bool], best: Attempt
) -> Attempt:
    """The attempt at the largest scale in [0, 1] whose figure is ``ok``, by 8 bisections
    (``best``: the attempt to keep when none is; the limiter's and the margin's)."""
    lo, hi = 0.0, 1.0
    for _ in range(8):
        mid = 0.5 * (lo + hi)
        trial = attempt(mid)
        if ok(trial[2]):
            lo, best = mid, trial
        else:
            hi = mid
    return best


#: the methods a kernel's replans stand for (LDMPlanner.compiled_replan: a subclass that
#: defines one of its own plans in Python)
OWN = ("plan", "held_until", "plan_path", "_zero_g2", "_g1", "g1_chain", "_g1_fits", "_clipped",
       "_origin", "_follow")  # fmt: skip


class LDMPlanner:
    """The paper's planner behind the :class:`planner.types.Planner` protocol."""

    def __init__(
        self,
        params: LDMParams,
        offsets: OffsetModel,
        view_range: float,
        record: bool = False,
        *,
        dt: float = 0.05,
        body_width: float = 1.814,
        body_length: float = 4.659,
        rear_overhang: float = 0.9865,
    ) -> None:
        """``dt`` [s] is the loop's step (for the g2 transition); ``body_width``,
        ``body_length`` and ``rear_overhang`` [m] the car's (for the lane bound: the body
        on the planned path kept ``margin`` inside the lane the camera sees)."""
        self.params = params
        self.dt = dt
        self.body_width = body_width
        self.body = Body(body_width, body_length - rear_overhang, -rear_overhang)
        self.offset_model = offsets
        self.record = record  # keep every replan in `log`
        params.check_view(view_range)
        self._distances = np.array(params.node_distances)
        self._events = (
            params.max_deviation is not None
            or params.min_remaining is not None
            or params.curvature_change is not None
        )
        self._fitter = G1Fitter()
        self.log: list[PlanRecord] = []
        self.failures: list[tuple[int, str]] = []  # (step, reason) of every failed replan
        self.reset()

    def reset(self) -> None:
        """Forget the current path, the counters and the log."""
        self._path: PlannedPath | None = None
        self._hold: PlanStep | None = None
        self._hint = 0
        self._due = True
        self._last_kappa: FloatArray | None = None
        self.replans = 0
        self.fallbacks = 0
        self.stale_skips = 0
        self.event_replans = 0
        self.accel_limited = 0  # replans whose offsets were scaled back for the limit
        self.accel_unmet = 0  # ... that could not meet it even on the current path
        self.margin_kept = 0  # replans whose offsets were scaled back for the lane margin
        self.margin_unmet = 0  # ... that could not keep it even on the mid-lane
        self.short_preview = 0  # replans with the nodes pulled into a shorter lane model
        self.log = []
        self.failures = []

    def replan_now(self) -> None:
        """Replan at the next call of :meth:`plan`, whatever the cycle."""
        self._due = True

    @property
    def path(self) -> PlannedPath | None:
        """The path being followed."""
        return self._path

    # -- triggers --------------------------------------------------------------------
    def _event(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> bool:
        p = self.params
        path = self._path
        assert path is not None
        if p.max_deviation is not None or p.min_remaining is not None:
            i, t, d = path.locate(state.x, state.y, self._hint)
            self._hint = i
            if p.max_deviation is not None and abs(d) > p.max_deviation:
                return True
            if p.min_remaining is not None:
                ahead = path.length - (float(path.s[i]) + t * float(path.s[i + 1] - path.s[i]))
                if ahead < p.min_remaining:
                    return True
        if (
            p.curvature_change is not None
            and self._last_kappa is not None
            and k % p.curvature_check_period == 0
        ):
            lane = measure()
            if not lane.held:
                distances = pulled_in(self._distances, lane.view_range)
                geo = lane_geometry(lane, 0.0, lane.mid[0], distances, self.params.curvature_source)
                if np.abs(geo.kappa - self._last_kappa).max() > p.curvature_change:
                    return True
        return False

    # -- planning --------------------------------------------------------------------
    def held_until(self, k: int) -> int:
        """The first step from ``k`` on at which :meth:`plan` may do more than return the
        held path (the loop runs the steps before it without asking: :mod:`sim.run.fast`)."""
        if self._hold is None or self._due or self._events:
            return k
        period = self.params.period
        return -(-k // period) * period

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        """Follow the current path, or replan on the cycle or on an event."""
        if k % self.params.period == 0:
            self._due = True
        if self._hold is not None and not self._due:
            if not (self._events and self._event(k, state, measure)):
                return self._hold
            self.event_replans += 1
        lane = measure()
        if lane.held and self._hold is not None:
            self.stale_skips += 1
            return self._hold
        planned = self.plan_path(k, state, lane, self._path)
        if isinstance(planned, FitFailure):
            self.failures.append((k, planned.reason))
            self.fallbacks += 1
            self._due = False
            if self._hold is not None:
                return self._hold
            planned = self.plan_path(k, state, lane, None, zero_offsets=True)
            if isinstance(planned, FitFailure):
                raise RuntimeError(
                    f"step {k}: no path can be planned even on the mid-lane ({planned.reason})"
                )
        self._follow(planned, 1)
        return PlanStep(planned, True)

    def _follow(self, path: PlannedPath, replans: int) -> None:
        """Follow ``path``, the last of ``replans`` new ones, from the next step."""
        self._path = path
        self._hold = PlanStep(path, False)
        self._hint = 0
        self._due = False
        self.replans += replans

    def compiled_replan(self, view_range: float) -> ReplanSpec | None:
        """What a kernel needs to replan as :meth:`plan` does on its cycle, for a camera
        of ``view_range`` [m] (the loop's compiled replans, :mod:`sim.run.replans`): the g2
        path with zero offsets (:meth:`_zero_g2`), or the paper's g1 path; a cubic
        curvature source, a fixed bound, no acceleration limit, no triggers, no record
        (the first plan, from no path, is Python's). None otherwise."""
        p = self.params
        zero = getattr(self.offset_model, "no_offsets", False)
        path = "g2" if p.path == "g2" and zero else "g1" if p.path == "g1" else ""
        if (
            not path
            or self._events
            or self.record
            or p.curvature_source != "cubic"
            or p.max_lateral_accel is not None
            or p.offset_bound != "fixed"
            or any(getattr(type(self), name) is not getattr(LDMPlanner, name) for name in OWN)
            or (self._path is not None and not self._path.rows.flags.c_contiguous)
        ):
            return None
        distances, pulled = self._distances, self._distances[-1] > view_range - 1.0
        if pulled:
            distances = pulled_in(distances, view_range)
        period = p.transition or p.period * self.dt
        return ReplanSpec(path, distances, p.period, period, p.spacing, bool(pulled))

    def adopt(self, path: PlannedPath, kappa: FloatArray, count: int, pulled: bool) -> None:
        """Take over ``count`` replans a kernel made as :meth:`plan` would
        (:meth:`compiled_replan`), the last of them ``path`` (its nodes' curvatures
        ``kappa``)."""
        self._follow(path, count)
        self._last_kappa = kappa
        if pulled:
            self.short_preview += count

    def _origin(
        self, state: VehicleState, path: PlannedPath | None
    ) -> tuple[float, float, float, float]:
        """Origin pose in the vehicle frame and its curvature [1/m]: on ``path`` abreast the
        car, or the car itself (curvature from its yaw rate) when there is no path."""
        if path is None:
            return 0.0, 0.0, 0.0, state.yaw_rate / max(state.v, 0.1)
        hint = self._hint if path is self._path else 0
        ox, oy, h0, h1, t, kappa = origin_on_path(
            path.rows, state.x, state.y, state.yaw, hint, path.memo, path.memo_segment
        )
        heading = h0 + t * math.remainder(h1 - h0, 2.0 * math.pi)
        return ox, oy, math.remainder(heading - state.yaw, 2 * math.pi), kappa

    def _bounded(self, raw: FloatArray, lane: LaneModel, geo: LaneGeometry) -> FloatArray:
        """Offsets within the bound (fixed or the camera's lane), traffic-aware."""
        p = self.params
        if p.offset_bound == "fixed":
            delta = self._clipped(raw)
        else:  # the body inside the lane the camera sees, `margin` from its borders
            room = self.body_width / 2.0 + p.margin
            raw = np.asarray(raw, dtype=float)
            delta = lane_bound(raw, lane.left, lane.right, geo.x, geo.y, geo.heading, room)
        if lane.oncoming and p.oncoming_factor != 1.0:
            delta = np.where(delta > 0.0, delta * p.oncoming_factor, delta)
        return np.asarray(delta, dtype=float)

    def _clipped(self, raw: FloatArray) -> FloatArray:
        """Offsets within the fixed bound (np.clip's arithmetic, without its overhead)."""
        limit = self.params.offset_limit
        return np.minimum(np.maximum(raw, -limit), limit)

    def plan_path(
        self,
        k: int,
        state: VehicleState,
        lane: LaneModel,
        previous: PlannedPath | None,
        zero_offsets: bool = False,
    ) -> PlannedPath | FitFailure:
        """One planning cycle: the path from the car's place on ``previous`` (or the car).

        Node points and curvature inputs from ``lane``, offsets from the offset model
        (or zero) within their bound, the path through the offset nodes (``g1`` or
        ``g2``), and, with ``max_lateral_accel``, the offsets' change scaled back.
        """
        p = self.params
        if (
            p.path == "g2"
            and (zero_offsets or getattr(self.offset_model, "no_offsets", False))
            and p.curvature_source == "cubic"
            and p.max_lateral_accel is None
            and (zero_offsets or p.offset_bound == "fixed")
            and not self.record
        ):
            return self._zero_g2(state, lane, previous)
        t0 = time.perf_counter()
        origin = self._origin(state, previous)
        distances = self._distances
        if distances[-1] > lane.view_range - 1.0:  # the camera sees less: pull the nodes in
            distances = pulled_in(distances, lane.view_range)
            self.short_preview += 1
        geo = lane_geometry(lane, origin[0], origin[1], distances, self.params.curvature_source)
        if not all(map(math.isfinite, geo.kappa.tolist())):
            return FitFailure(PLAN_FAILURES[3])
        if not geo.x[-1] <= lane.view_range + 1.0:
            return FitFailure(PLAN_FAILURES[4].format(x=geo.x[-1], view=lane.view_range))
        # the first plan of a run has no path to continue: it continues the car's motion
        # (its curvature) and reaches the offsets over the transition, as g2 does
        first = previous is None and not zero_offsets
        g2 = self.params.path == "g2" or first
        build = self._g2 if g2 else self._g1
        # the nodes in the world frame, on the mid-lane: for the record and an offset model
        # that reads them (not made otherwise: 3 us of a 30 us replan; g1 places its own)
        reads = not zero_offsets and getattr(self.offset_model, "uses_positions", True)
        if self.record or reads:
            wx, wy = to_world(state.x, state.y, state.yaw, geo.x, geo.y)
        else:
            wx = wy = NO_NODES
        if zero_offsets or getattr(self.offset_model, "no_offsets", False):
            delta = np.zeros_like(geo.x)
        else:
            delta = self._bounded(self.offset_model.offsets(geo.kappa, wx, wy), lane, geo)
        planned = build(state, lane, geo, origin, delta, (wx, wy))
        if (
            self.params.offset_bound == "lane"
            and not zero_offsets
            and not isinstance(planned, FitFailure)
            and body_clearance(planned, state, lane, self.body) < self._margin_floor()
        ):
            planned, delta = self._kept_inside(state, lane, geo, origin, delta, (wx, wy))
        limit = self.params.max_lateral_accel
        if (
            limit is not None
            and not isinstance(planned, FitFailure)
            and lateral_demand(planned, state, lane) > limit
        ):
            planned, delta = self._limited(state, lane, geo, origin, delta, limit, (wx, wy))
        if isinstance(planned, FitFailure):
            return planned
        self._last_kappa = geo.kappa
        if self.record:  # timed before the record's own work
            elapsed = time.perf_counter() - t0
            h = state.yaw + geo.heading
            nodes = np.array([wx - np.sin(h) * delta, wy + np.cos(h) * delta])
            self.log.append(PlanRecord(k, geo.kappa, delta, nodes, elapsed))
        return planned

    def _zero_g2(
        self, state: VehicleState, lane: LaneModel, previous: PlannedPath | None
    ) -> PlannedPath | FitFailure:
        """:meth:`plan_path` of the g2 path with zero offsets (the mid-lane's) in one
        compiled call (:func:`planner.kernels.midlane_plan`: its steps, in its order)."""
        distances = self._distances
        if distances[-1] > lane.view_range - 1.0:  # the camera sees less: pull the nodes in
            distances = pulled_in(distances, lane.view_range)
            self.short_preview += 1
        p = self.params
        period = p.transition or p.period * self.dt
        if previous is None:
            (rows, memo, mi), hint = NO_PATH, 0
        else:
            rows, memo, mi = previous.rows, previous.memo, previous.memo_segment
            hint = self._hint if previous is self._path else 0
        # the mid-lane writable, as the loop's compiled replans have it (sim.run.replans): one
        # compile of the kernel for both
        code, out, kappa, last = midlane_plan(
            rows, previous is not None, state.x, state.y, state.yaw, state.v, state.yaw_rate,
            hint, memo, mi, lane.mid.copy(), lane.view_range, distances, state.v * period,
            p.spacing,
        )  # fmt: skip
        if code != 0:
            return FitFailure(PLAN_FAILURES[code].format(x=last, view=lane.view_range))
        self._last_kappa = kappa
        return PlannedPath.from_rows(out)

    def _limited(
        self,
        state: VehicleState,
        lane: LaneModel,
        geo: LaneGeometry,
        origin: tuple[float, float, float, float],
        delta: FloatArray,
        limit: float,
        world: tuple[FloatArray, FloatArray],
    ) -> tuple[PlannedPath | FitFailure, FloatArray]:
        """The offsets scaled back toward the car's present offset until the path asks at
        most ``limit`` of lateral acceleration (:func:`lateral_demand`; bisection on the
        scale, 8 steps)."""
        reference = self._current_offsets(origin, lane, geo)
        build = self._g2 if self.params.path == "g2" or self._path is None else self._g1

        def attempt(alpha: float) -> tuple[PlannedPath | FitFailure, FloatArray, float]:
            d = reference + alpha * (delta - reference)
            path = build(state, lane, geo, origin, d, world)
            if isinstance(path, FitFailure):
                return path, d, math.inf
            return path, d, lateral_demand(path, state, lane)

        best = attempt(0.0)
        self.accel_limited += 1
        if best[2] > limit:  # the road (or the car's own motion) asks more than the limit
            self.accel_unmet += 1
            return best[0], best[1]
        best = _largest_scale(attempt, lambda demand: demand <= limit, best)
        return best[0], best[1]

    def _margin_floor(self) -> float:
        """The clearance a lane-bounded plan keeps [m]: ``margin``, less 1 cm for the
        camera's cubics between the nodes (a bisection's tolerance)."""
        return self.params.margin - MARGIN_TOLERANCE

    def _kept_inside(
        self,
        state: VehicleState,
        lane: LaneModel,
        geo: LaneGeometry,
        origin: tuple[float, float, float, float],
        delta: FloatArray,
        world: tuple[FloatArray, FloatArray],
    ) -> tuple[PlannedPath | FitFailure, FloatArray]:
        """The offsets scaled back toward the mid-lane until the body on the whole path
        (transitions included) keeps ``margin`` inside the lane the camera sees
        (:func:`body_clearance`; bisection on the scale, 8 steps). Where even the
        mid-lane plan does not (a lane narrower than the body and twice the margin, or
        the car too near a border to reach it in time), ``margin_unmet`` counts it and
        the offsets keep what the mid-lane plan keeps."""
        build = self._g2 if self.params.path == "g2" or self._path is None else self._g1

        def attempt(alpha: float) -> tuple[PlannedPath | FitFailure, FloatArray, float]:
            d = alpha * delta
            path = build(state, lane, geo, origin, d, world)
            if isinstance(path, FitFailure):
                return path, d, -math.inf
            return path, d, body_clearance(path, state, lane, self.body)

        best = attempt(0.0)
        self.margin_kept += 1
        floor = self._margin_floor()
        if best[2] < floor:
            self.margin_unmet += 1
            floor = best[2]  # no worse than the mid-lane plan
        best = _largest_scale(attempt, lambda clearance: clearance >= floor, best)
        return best[0], best[1]

    def _current_offsets(
        self, origin: tuple[float, float, float, float], lane: LaneModel, geo: LaneGeometry
    ) -> FloatArray:
        """Every node at the origin's offset from the mid-lane (within the bound): the plan
        that holds the lateral position the car has now."""
        ox, oy = origin[0], origin[1]
        held = (oy - float(poly_eval(lane.mid, ox))) * math.cos(math.atan(lane.mid[1]))
        raw = np.full(geo.x.size, held)
        return self._bounded(raw, replace(lane, oncoming=False), geo)

    def _g1(
        self,
        state: VehicleState,
        lane: LaneModel,
        geo: LaneGeometry,
        origin: tuple[float, float, float, float],
        delta: FloatArray,
        world: tuple[FloatArray, FloatArray],
    ) -> PlannedPath | FitFailure:
        """The paper's path: a chain of G1 clothoids through the offset nodes
        (:meth:`_g1_fits`), sampled (``world`` is not read: it may be NO_NODES)."""
        par = self._g1_fits(
            state.x, state.y, state.yaw, geo.x.tolist(), geo.y.tolist(), geo.heading.tolist(),
            origin, np.asarray(delta, dtype=float).tolist(),
        )  # fmt: skip
        if isinstance(par, FitFailure):
            return par
        return PlannedPath.from_rows(sample_rows(par, self.params.spacing))

    def g1_chain(
        self, x: float, y: float, yaw: float, nodes: FloatArray,
        origin: tuple[float, float, float, float],
    ) -> FloatArray | FitFailure:  # fmt: skip
        """:meth:`plan_path`'s steps from the nodes (:func:`planner.kernels.lane_nodes_py`'s
        rows) to the G1 fits, for the loop's compiled replans (:meth:`compiled_replan`'s
        ``"g1"``; the car at ``x, y, yaw``): the offsets from the offset model within the
        fixed bound, the fits' fields (:meth:`planner.clothoid.G1Fitter.chain_rows`; the
        kernel samples them). In plain floats where numpy's calls would cost more than
        their arithmetic (three nodes): :meth:`_clipped`'s bound as ``min(max(...))``,
        the same numbers (the bound is positive; NaN stays NaN)."""
        gx, gy, gh, _, _ = nodes.tolist()
        if getattr(self.offset_model, "no_offsets", False):
            delta = [0.0] * len(gx)
        else:
            wx, wy = NO_NODES, NO_NODES
            if getattr(self.offset_model, "uses_positions", True):
                wx, wy = to_world(x, y, yaw, nodes[0], nodes[1])
            raw = self.offset_model.offsets(nodes[4], wx, wy)
            limit = self.params.offset_limit
            delta = [min(max(r, -limit), limit) for r in np.asarray(raw, dtype=float).tolist()]
        return self._g1_fits(x, y, yaw, gx, gy, gh, origin, delta)

    def _g1_fits(
        self, sx: float, sy: float, yaw: float, gx: list[float], gy: list[float],
        gh: list[float], origin: tuple[float, float, float, float], delta: list[float],
    ) -> FloatArray | FitFailure:  # fmt: skip
        """The G1 clothoids' fields (:meth:`planner.clothoid.G1Fitter.chain_rows`) from the
        origin through the offset nodes (the nodes ``gx, gy`` and the mid-lane's heading
        ``gh`` there, in the frame of the car at ``sx, sy, yaw``), placed in the world
        frame as :func:`planner.types.to_world` places them (plain floats)."""
        ox, oy, oth, _ = origin
        c, s = math.cos(yaw), math.sin(yaw)
        x0, y0 = sx + c * ox - s * oy, sy + s * ox + c * oy
        xs, ys, headings = [], [], []
        for xv, yv, hv, di in zip(gx, gy, gh, delta, strict=True):
            h = yaw + hv
            headings.append(h)
            xs.append(sx + c * xv - s * yv - math.sin(h) * di)
            ys.append(sy + s * xv + c * yv + math.cos(h) * di)
        return self._fitter.chain_rows(x0, y0, yaw + oth, xs, ys, headings)

    def _g2(
        self,
        state: VehicleState,
        lane: LaneModel,
        geo: LaneGeometry,
        origin: tuple[float, float, float, float],
        delta: FloatArray,
        world: tuple[FloatArray, FloatArray],
    ) -> PlannedPath | FitFailure:
        """A curvature-continuous path (see the module docstring; compiled:
        :func:`planner.kernels.g2_rows`), built in the vehicle frame (``world`` unused)."""
        period = self.params.transition or self.params.period * self.dt
        code, rows = g2_rows(
            geo.x, geo.y, geo.heading, np.asarray(delta, dtype=float), lane.mid,
            np.array(origin, dtype=float), origin[0] + state.v * period, self.params.spacing,
            state.x, state.y, state.yaw,
        )  # fmt: skip
        if code != 0:
            return FitFailure(PLAN_FAILURES[code])
        return PlannedPath.from_rows(rows)

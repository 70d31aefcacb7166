"""One step of the closed loop, for both of its paths: the road check, the record, and
where the loop stands.

The per-step Python path (:meth:`sim.run.loop.Simulation.advance`) and the compiled fast
path (:mod:`sim.run.fast`) share everything here: the end codes and :func:`road_check`
(compiled-callable), the :class:`Record` they write one row a step into, and the
:class:`Cursor` each leaves where the other can pick it up. The control laws live in
:mod:`controllers.laws`, the models' steps in :mod:`sim.world.vehicle`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

from planner.types import PlannedPath

FloatArray = NDArray[np.float64]

STOP_CHECK_EVERY = 20  # [steps] between checks of the station against the road
#: [m] a station this far behind the last check's: the car drives back along its route
#: (it turned round, or loops in a junction), ``wrong_way``
BACK_TOLERANCE = 1.0
#: [s] beyond the road's grip this long without a break (the model's own measure,
#: :func:`sim.world.vehicle.grip_demand` above 1): the car slides, stop. A shorter excess
#: is counted (``beyond_grip_ratio``), not ended on: a tyre that slips for a moment
#: recovers.
GRIP_LOSS_TIME = 0.5
# the end codes of a step check (FAR: the fast path's road search needs Python: the tree)
RUNNING, STOP, LEFT_ROAD, FAR, BEYOND_GRIP, LEFT_LANE, WRONG_WAY = 0, 1, 2, 3, 4, 5, 6
#: as SimResult.end says them
END_REASONS = {
    STOP: "stop",
    LEFT_ROAD: "left_road",
    BEYOND_GRIP: "beyond_grip",
    LEFT_LANE: "left_lane",
    WRONG_WAY: "wrong_way",
}
#: the endings a check finds on the road (the record is cut at the first step it holds)
OFF_ENDINGS = ("left_lane", "left_road", "wrong_way")


@register_jitable
def road_check(
    s: float, d: float, stop: float, half: float, body: float, left_edge: bool,
    right_edge: bool, s_prev: float,
) -> int:  # fmt: skip
    """The end code of a car whose rear axle is at station ``s`` [m] and offset ``d`` [m]
    from the lane's centre line, where the lane is ``2 half`` wide and the body ``2 body``:

    - :data:`STOP` at or past the stop station;
    - :data:`WRONG_WAY` ``BACK_TOLERANCE`` behind ``s_prev``, the last check's station;
    - the body wholly beyond a border of its lane (``|d| > half + body``): onto the road's
      other lane (:data:`LEFT_LANE`), or where that border is the road's edge
      (``left_edge``, ``right_edge``) off the road (:data:`LEFT_ROAD`);
    - else :data:`RUNNING`."""
    if s >= stop:
        return STOP
    if s < s_prev - BACK_TOLERANCE:
        return WRONG_WAY
    if abs(d) > half + body:
        edge = left_edge if d > 0.0 else right_edge
        return LEFT_ROAD if edge else LEFT_LANE
    return RUNNING


@register_jitable
def lane_at(s: float, ds: float, lane: FloatArray) -> tuple[float, bool]:
    """The lane's half width [m] at station ``s`` and whether its right border is the
    road's edge: rows ``lane[0]``, ``lane[1]`` sampled every ``ds`` from station 0 (the
    road's centre-line stations; beyond its ends, the end's)."""
    n = lane.shape[1]
    j = int(s / ds + 0.5) if s > 0.0 else 0
    if j > n - 1:
        j = n - 1
    return lane[0, j], lane[1, j] > 0.5


@register_jitable
def interp(x: float, xp: FloatArray, fp: FloatArray) -> float:
    """``np.interp(x, xp, fp)`` of one ``x`` (ascending ``xp``), numpy's formula and edge
    rules to the bit: ``fp[0]`` left of ``xp``, ``fp[-1]`` at and right of its end. The
    compiled path's own: numba's ``np.interp`` cost the first run 2.6 s of compiling."""
    return interp_at(bracket(x, xp), x, xp, fp)


@register_jitable
def interp_pair(x: float, xp: FloatArray, fa: FloatArray, fb: FloatArray) -> tuple[float, float]:
    """:func:`interp` of two tables on one grid, the grid searched once."""
    j = bracket(x, xp)
    return interp_at(j, x, xp, fa), interp_at(j, x, xp, fb)


@register_jitable
def bracket(x: float, xp: FloatArray) -> int:
    """Where :func:`interp` takes ``x`` from: ``-1`` NaN (left as it is), ``-2`` the first
    value (left of ``xp``, or a grid of one), ``-3`` the last (at and right of its end),
    else ``lo`` with ``xp[lo] <= x < xp[lo + 1]``."""
    n = xp.size
    if n == 1:
        return -2
    if math.isnan(x):
        return -1
    if x < xp[0]:
        return -2
    if x >= xp[n - 1]:
        return -3
    lo, hi = 0, n - 1  # xp[lo] <= x < xp[hi]
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@register_jitable
def interp_at(lo: int, x: float, xp: FloatArray, fp: FloatArray) -> float:
    """:func:`interp`'s value at ``x`` of :func:`bracket` ``lo``."""
    if lo == -1:
        return x
    if lo == -2:
        return float(fp[0])
    if lo == -3:
        return float(fp[xp.size - 1])
    if xp[lo] == x:
        return float(fp[lo])
    slope = (fp[lo + 1] - fp[lo]) / (xp[lo + 1] - xp[lo])
    out = slope * (x - xp[lo]) + fp[lo]
    if math.isnan(out):
        out = slope * (x - xp[lo + 1]) + fp[lo + 1]
        if math.isnan(out) and fp[lo] == fp[lo + 1]:
            out = fp[lo]
    return float(out)


@register_jitable
def sliding(demand: float, steps: int) -> int:
    """The steps beyond grip without a break, counting this one (``demand``: the model's
    :func:`sim.world.vehicle.grip_demand`; ``steps``: the count before it)."""
    return steps + 1 if demand > 1.0 else 0


def grip_steps(dt: float) -> int:
    """:data:`GRIP_LOSS_TIME` in steps of ``dt`` (at least one)."""
    return max(1, round(GRIP_LOSS_TIME / dt))


@dataclass
class Cursor:
    """Where a run stands: the next step ``k``, the model's state at it, the path held,
    the loop's search hint on it, the dead-reckoned station [m], the steps it has been
    beyond grip (:func:`sliding`) and the farthest station the road checks found."""

    k: int
    state: tuple[float, ...]
    path: PlannedPath | None
    hint: int
    s_est: float
    slide: int = 0
    s_prev: float = -math.inf  # the farthest station a check has found (wrong_way)


class Record:
    """The per-step record of a run, one row a step: the state at the start of the step
    (``X``), which path it followed (``path_no``), where on it (``seg``, ``frac``), the
    signed distance from it (``err`` [m]), whether the path was new (``new``) and what the
    step asked of the road's grip (``grip``, :func:`sim.world.vehicle.grip_demand`).

    Preallocated and grown by doubling (:meth:`reserve`): amortised O(1) a step.
    """

    def __init__(self, n_state: int, n: int) -> None:
        self.X: FloatArray = np.empty((0, n_state))
        self.path_no = np.empty(0, dtype=np.int64)
        self.seg = np.empty(0, dtype=np.int64)
        self.frac: FloatArray = np.empty(0)
        self.err: FloatArray = np.empty(0)
        self.new = np.empty(0, dtype=bool)
        self.grip: FloatArray = np.empty(0)
        # the point of the path followed where the step's search found the car (x, y,
        # heading, curvature): written by the compiled steps (sim.run.held) only
        self.at: FloatArray = np.empty((0, 4))
        self.reserve(n)

    @property
    def size(self) -> int:
        """Rows allocated."""
        return int(self.seg.size)

    def arrays(self) -> tuple[Any, ...]:
        """``X, seg, frac, err, path_no, new, grip, at``: the order the fast path's kernel
        takes them in (:func:`sim.run.held.held_kernel`); new arrays after each
        :meth:`reserve`."""
        return self.X, self.seg, self.frac, self.err, self.path_no, self.new, self.grip, self.at

    def reserve(self, n: int) -> None:
        """Room for ``n`` steps."""
        have = self.seg.size
        if n <= have:
            return
        size = max(n, 2 * have)
        for name in ("X", "path_no", "seg", "frac", "err", "new", "grip", "at"):
            old = getattr(self, name)
            grown = np.empty((size, *old.shape[1:]), dtype=old.dtype)
            grown[:have] = old
            setattr(self, name, grown)

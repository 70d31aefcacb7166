"""One step of the closed loop, for both of its paths: the road check, the record, and
where the loop stands.

The per-step Python path (:meth:`sim.run.loop.Simulation.advance`) and the compiled fast
path (:mod:`sim.run.fast`) share everything here: the end codes and :func:`road_check`
(compiled-callable), the :class:`Record` they write one row a step into, and the
:class:`Cursor` each leaves where the other can pick it up. The control laws live in
:mod:`controllers.laws`, the models' steps in :mod:`sim.world.vehicle`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

from planner.types import PlannedPath

FloatArray = NDArray[np.float64]

STOP_CHECK_EVERY = 20  # [steps] between checks of the station against the road
OFF_ROAD = 3.0  # [lane widths] from the lane centre: the car has left the road, stop
# the end codes of a step check (FAR: the fast path's road search needs Python: the tree)
RUNNING, STOP, LEFT_ROAD, FAR = 0, 1, 2, 3
END_REASONS = {STOP: "stop", LEFT_ROAD: "left_road"}  # as SimResult.end says them


@register_jitable
def road_check(s: float, d: float, stop: float, off_road: float) -> int:
    """The end code of a car at station ``s`` [m] and offset ``d`` [m] from the centre line:
    :data:`STOP` at or past the stop station, :data:`LEFT_ROAD` beyond ``off_road``, else
    :data:`RUNNING`."""
    if s >= stop:
        return STOP
    if abs(d) > off_road:
        return LEFT_ROAD
    return RUNNING


@dataclass
class Cursor:
    """Where a run stands: the next step ``k``, the model's state at it, the path held,
    the loop's search hint on it and the dead-reckoned station [m]."""

    k: int
    state: tuple[float, ...]
    path: PlannedPath | None
    hint: int
    s_est: float


class Record:
    """The per-step record of a run, one row a step: the state at the start of the step
    (``X``), which path it followed (``path_no``), where on it (``seg``, ``frac``), the
    signed distance from it (``err`` [m]) and whether the path was new (``new``).

    Preallocated and grown by doubling (:meth:`reserve`): amortised O(1) a step.
    """

    def __init__(self, n_state: int, n: int) -> None:
        self.X: FloatArray = np.empty((0, n_state))
        self.path_no = np.empty(0, dtype=np.int64)
        self.seg = np.empty(0, dtype=np.int64)
        self.frac: FloatArray = np.empty(0)
        self.err: FloatArray = np.empty(0)
        self.new = np.empty(0, dtype=bool)
        self.reserve(n)

    @property
    def size(self) -> int:
        """Rows allocated."""
        return int(self.seg.size)

    def reserve(self, n: int) -> None:
        """Room for ``n`` steps."""
        have = self.seg.size
        if n <= have:
            return
        size = max(n, 2 * have)
        for name in ("X", "path_no", "seg", "frac", "err", "new"):
            old = getattr(self, name)
            grown = np.empty((size, *old.shape[1:]), dtype=old.dtype)
            grown[:have] = old
            setattr(self, name, grown)

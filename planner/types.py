"""The types the planners share with the world: lane model, vehicle state, planned path.

Frames and signs, once for the whole project:

- **Vehicle frame**: origin at the centre of the rear axle, x forward, y left.
- **World frame**: the map's plane; heading counter-clockwise from +x.
- Curvature is positive in left curves; lateral offsets are positive to the left.

Lane polynomials. Each lane line seen by the camera is ``y(x) = c0 + c1*x + c2*x**2 +
c3*x**3`` in the vehicle frame, coefficients stored **lowest order first**
``(c0, c1, c2, c3)``. ``c0`` is the lateral offset of the line at the rear axle, ``c1``
the tangent of its heading relative to the car, ``2*c2`` its curvature at ``x = 0`` and
``6*c3`` the rate of that curvature. (The paper's Eq. 2 prints ``c0 + c1 x + 2 c2 x +
6 c3 x``, a typo of this: ``2 c2`` and ``6 c3`` are the curvature and its rate, the
derivatives, not the polynomial's terms.)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def poly_eval(c: FloatArray, x: ArrayLike) -> FloatArray:
    """``c0 + c1 x + c2 x^2 + c3 x^3`` for coefficients ``c`` lowest order first."""
    xa = np.asarray(x, dtype=float)
    return np.asarray(c[0] + xa * (c[1] + xa * (c[2] + xa * c[3])), dtype=float)


def poly_curvature(c: FloatArray, x: ArrayLike) -> FloatArray:
    """Curvature of the graph ``y(x)`` of the cubic at ``x`` [1/m]: ``y'' / (1 + y'^2)^1.5``."""
    xa = np.asarray(x, dtype=float)
    d1 = c[1] + xa * (2.0 * c[2] + 3.0 * c[3] * xa)
    d2 = 2.0 * c[2] + 6.0 * c[3] * xa
    return np.asarray(d2 / (1.0 + d1 * d1) ** 1.5, dtype=float)


class SpeedAhead:
    """The speed [m/s] the car will have ahead of it: what its longitudinal controller
    plans (the set-point profile and the speed law from the speed it has), as an ADAS
    horizon gives it to a planner. Computed on first use (:meth:`at`), once."""

    def __init__(self, forecast: Callable[[], tuple[FloatArray, FloatArray]]) -> None:
        self._forecast = forecast
        self._table: tuple[FloatArray, FloatArray] | None = None

    def table(self) -> tuple[FloatArray, FloatArray]:
        """(distance ahead of the car [m], ascending from 0; speed there [m/s])."""
        if self._table is None:
            self._table = self._forecast()
        return self._table

    def at(self, distance: ArrayLike) -> FloatArray:
        """The speed at ``distance`` metres ahead (held beyond the forecast's end)."""
        d, v = self.table()
        at = np.asarray(distance, dtype=np.float64)
        return np.asarray(np.interp(at, d, v), dtype=np.float64)


@dataclass(frozen=True)
class LaneModel:
    """One lane measurement: three cubic lines in the vehicle frame at step ``k``."""

    mid: FloatArray  # (4,) mid-lane c0..c3
    left: FloatArray  # (4,) left border c0..c3
    right: FloatArray  # (4,) right border c0..c3
    view_range: float  # [m] longest x the fit is valid for
    residual: FloatArray  # (3,) [m] RMS fit residual of mid, left, right
    k: int  # step of the measurement
    held: bool = False  # a dropout: the previous measurement repeated
    oncoming: bool = False  # an oncoming vehicle is near (from the car's other sensors)
    # curvature [1/m] of the lane ahead every metre from the car's station, from a
    # curvature map (the road's, or one the camera made on an earlier pass); None: none
    preview: FloatArray | None = None
    # the speed the car will have ahead (its longitudinal controller's); None: unknown
    speed_ahead: SpeedAhead | None = None

    @classmethod
    def measured(
        cls, mid: FloatArray, left: FloatArray, right: FloatArray, view_range: float,
        residual: FloatArray, k: int, preview: FloatArray | None,
        speed_ahead: SpeedAhead | None,
    ) -> LaneModel:  # fmt: skip
        """A fresh measurement (not held, no oncoming vehicle), its fields set at once (not
        through the frozen class's ``__init__``: the camera makes one every replan)."""
        model = object.__new__(cls)
        model.__dict__.update(
            mid=mid, left=left, right=right, view_range=view_range, residual=residual, k=k,
            held=False, oncoming=False, preview=preview, speed_ahead=speed_ahead,
        )  # fmt: skip
        return model

    @property
    def width(self) -> float:
        """Lane width at the rear axle [m]."""
        return float(self.left[0] - self.right[0])


class VehicleState(NamedTuple):
    """Pose and motion of the car; position is the centre of the rear axle.

    A named tuple: it is made every step, and this is the cheapest immutable record.
    """

    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]
    v: float  # [m/s] longitudinal speed
    steer: float  # [rad] road-wheel angle
    vy: float = 0.0  # [m/s] lateral speed at the rear axle (dynamic model)
    yaw_rate: float = 0.0  # [rad/s]


def _spacing(s: FloatArray) -> float:
    """The mean sample spacing [m] of a path's stations ``s``."""
    n = s.size
    return max(float(s[n - 1]) / max(n - 1, 1), 1e-9)


@dataclass(frozen=True)
class PlannedPath:
    """A path in the world frame, sampled along its arc length."""

    s: FloatArray  # [m] from the path start
    x: FloatArray  # [m]
    y: FloatArray  # [m]
    heading: FloatArray  # [rad]
    curvature: FloatArray  # [1/m]
    # The search memo: the last locate() query and answer, (has one, x, y, t, d), and its
    # segment. The loop and the controller ask the same point; the compiled laws
    # (controllers.laws) and the fast path read and write it in place.
    memo: FloatArray = field(init=False, repr=False, compare=False)
    memo_segment: NDArray[np.int64] = field(init=False, repr=False, compare=False)
    spacing: float = field(init=False, repr=False, compare=False)  # [m] mean sample spacing
    _rows: FloatArray | None = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        self.__dict__.update(
            memo=np.zeros(5), memo_segment=np.zeros(1, dtype=np.int64), spacing=_spacing(self.s)
        )

    @classmethod
    def from_rows(
        cls, rows: FloatArray, memo: FloatArray | None = None,
        memo_segment: NDArray[np.int64] | None = None, spacing: float | None = None,
    ) -> PlannedPath:  # fmt: skip
        """A path from one ``(5, n)`` array of rows ``s, x, y, heading, curvature`` (its
        fields set at once, not through the frozen class's ``__init__``: a path a
        replan); its search memo a new one, or the one a kernel kept for it; its mean
        spacing (:func:`_spacing`) where a kernel worked it out already."""
        path = object.__new__(cls)
        s = rows[0]
        if memo is None or memo_segment is None:
            memo, memo_segment = np.zeros(5), np.zeros(1, dtype=np.int64)
        path.__dict__.update(
            s=s, x=rows[1], y=rows[2], heading=rows[3], curvature=rows[4], _rows=rows,
            memo=memo, memo_segment=memo_segment,
            spacing=_spacing(s) if spacing is None else spacing,
        )  # fmt: skip
        return path

    @property
    def rows(self) -> FloatArray:
        """The path as one ``(5, n)`` array (``s, x, y, heading, curvature``)."""
        rows = self._rows
        if rows is None:
            rows = np.stack([self.s, self.x, self.y, self.heading, self.curvature])
            object.__setattr__(self, "_rows", rows)
        return rows

    @classmethod
    def from_points(
        cls, x: FloatArray, y: FloatArray, heading: FloatArray, curvature: FloatArray
    ) -> PlannedPath:
        """A path through points, arc length from the chords."""
        s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))))
        return cls(s, x, y, heading, curvature)

    @property
    def length(self) -> float:
        """Arc length [m]."""
        return float(self.s[-1])

    def locate(self, px: float, py: float, hint: int = 0) -> tuple[int, float, float]:
        """Nearest point of the path to ``(px, py)``, searched from segment ``hint``.

        Returns the segment index ``i``, the fraction ``t`` in ``[0, 1]`` along it and the
        signed lateral offset of the point from the path (left positive). The same point
        as the last query gives the last answer; ``hint <= 0`` starts where it ended
        (compiled: :func:`planner.kernels.locate_py`).
        """
        i, t, d = _kernels().locate(self.x, self.y, px, py, hint, self.memo, self.memo_segment)
        return int(i), float(t), float(d)

    def point_at_distance(
        self, px: float, py: float, start: int, distance: float
    ) -> tuple[float, float]:
        """First point of the path, from segment ``start`` on, ``distance`` from ``(px, py)``.

        Past the end of the path the line is extended along its last segment (compiled:
        :func:`planner.kernels.point_at_distance_py`).
        """
        k = _kernels()
        x, y = k.point_at_distance(self.x, self.y, self.spacing, px, py, start, distance)
        return float(x), float(y)


def _kernels() -> Any:
    """:mod:`planner.kernels` (numba), imported on first use: this module stays light."""
    global _KERNELS
    if _KERNELS is None:
        from planner import kernels

        _KERNELS = kernels
    return _KERNELS


_KERNELS: Any = None


@dataclass(frozen=True)
class KernelSpec:
    """What the loop's compiled fast path (:mod:`sim.run.fast`) needs of a controller or a
    vehicle model: which of its compiled functions to run and their parameters.

    A controller gives one from ``kernel()`` (``kind`` one of :mod:`controllers.laws`'
    numbers), a vehicle model from ``VehicleModel.kernel`` (``kind`` one of
    :mod:`sim.world.vehicle`'s). The same numbers and parameters drive the part's own
    per-step Python method, so the two paths run one piece of arithmetic.
    """

    kind: int
    params: tuple[float, ...]

    @property
    def array(self) -> FloatArray:
        """``params`` as a float64 array (the kernel's argument)."""
        return np.array(self.params, dtype=float)


class PlanStep(NamedTuple):
    """What a planner returns each step: the path to follow and whether it is new."""

    path: PlannedPath
    replanned: bool


class Planner(Protocol):
    """A local path planner.

    ``plan`` is called every step. It calls ``measure()`` only when it needs a lane
    measurement (on a replan, or to test an event trigger), so the sensor runs when the
    planner needs it and not otherwise.

    Optional: ``held_until(k) -> int``, the first step from ``k`` on at which ``plan`` may
    do more than return the path it holds. A planner that has it (defined in the class
    that defines ``plan``) is asked only on those steps and the loop runs the steps between
    compiled (:mod:`sim.run.fast`); without it, ``plan`` is called every step.
    """

    def reset(self) -> None:
        """Forget the current path and counters before a new run."""

    def replan_now(self) -> None:
        """Replan at the next call of ``plan``, whatever the cycle (an agent's choice)."""

    def plan(self, k: int, state: VehicleState, measure: Callable[[], LaneModel]) -> PlanStep:
        """The path to follow at step ``k``."""
        ...


def to_world(x0: Any, y0: Any, yaw: float, xv: Any, yv: Any) -> tuple[Any, Any]:
    """Points of a frame placed at ``(x0, y0)`` and turned by ``yaw`` in the world frame.

    The frame is usually the vehicle frame (origin at the rear axle, x forward, y left);
    scalars or arrays. The inverse is :func:`to_frame`.

    A point 3 m ahead of a car at (1, 2) heading north is at (1, 5):

    >>> x, y = to_world(1.0, 2.0, math.pi / 2, 3.0, 0.0)
    >>> round(x, 12), round(y, 12)
    (1.0, 5.0)
    """
    c, s = math.cos(yaw), math.sin(yaw)
    return x0 + c * xv - s * yv, y0 + s * xv + c * yv


def to_frame(x0: Any, y0: Any, yaw: float, wx: Any, wy: Any) -> tuple[Any, Any]:
    """World points in the frame placed at ``(x0, y0)`` and turned by ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = wx - x0, wy - y0
    return c * dx + s * dy, c * dy - s * dx

"""A synthetic lane-detection camera.

At the vehicle pose the sensor samples the mid-lane and both lane borders over the view
range ahead (arc length along the lane, 150 m by default), expresses the points in the
vehicle frame (origin at the rear-axle centre, x forward, y left; see
:mod:`planner.types`) and fits ``y(x) = c0 + c1 x + c2 x^2 + c3 x^3`` to each line by
weighted least squares. Points near the car weigh more, as a camera's accuracy falls
with range: ``w = 1 / (1 + r / fit_weight_range)^2`` at range ``r`` along the lane.

Options, all off in reference scenarios:

- ``noise_std`` + ``noise_growth * x``: Gaussian lateral noise on every sampled point,
  its standard deviation growing with range (from the injected generator);
- ``view_range`` shorter than 150 m;
- ``latency_steps``: the model describes the road as seen from the pose that many steps
  ago (it is delivered late, in that old frame);
- ``dropout_probability``: per measurement, the previous model is delivered again
  (``held=True``), hold-last.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from planner.jit import kernel
from planner.types import LaneModel, SpeedAhead, VehicleState
from sim.config.errors import RoadError
from sim.config.world import SensorParams
from sim.world.polyline import locate_near_py
from sim.world.road import Road

MIN_FIT_RANGE = 20.0  # [m] the shortest range a lane model is fitted over
#: the methods a kernel's measurement stands for (LaneSensor.compiled_camera)
OWN = ("measure", "fit", "_delivered")


class CameraSpec(NamedTuple):
    """:func:`camera_py`'s fixed arguments for one sensor (:meth:`LaneSensor.
    compiled_camera`): the road's centre line, the view's stations and weights, the range
    and the latency [steps]."""

    x: np.ndarray
    y: np.ndarray
    nx: np.ndarray
    ny: np.ndarray
    ds: float
    halves: np.ndarray
    points: int
    stride: int
    weights: np.ndarray
    view: float
    max_fit_error: float  # [m] a worse fit is shortened (Python's); inf: none
    latency: int


class LaneSensor:
    """Measures :class:`planner.types.LaneModel` s on a :class:`sim.world.road.Road`."""

    def __init__(
        self,
        road: Road,
        params: SensorParams,
        rng: np.random.Generator,
        oncoming: Callable[[], bool] | None = None,
        curvature_map: np.ndarray | None = None,
    ) -> None:
        """``oncoming()``: whether an oncoming vehicle is near (the traffic bridge's);
        ``curvature_map``: a curvature [1/m] per road station (1 m) whose stretch ahead of
        the car each lane model carries as its ``preview``."""
        if road.length < params.view_range + 2.0 * params.spacing:
            raise RoadError(
                f"{road.source}: the route is {road.length:.0f} m long; the camera's view range "
                f"({params.view_range:g} m) needs a longer road (or a shorter sensor.view_range)"
            )
        self.road = road
        self.params = params
        self.rng = rng
        # Points sit on the road's own stations (every `_stride` vertices): no
        # interpolation in the per-measurement work.
        self._stride = max(1, round(params.spacing / road.centre.ds))
        self._count = int(params.view_range / (self._stride * road.centre.ds)) + 1
        ahead = np.arange(self._count) * self._stride * road.centre.ds
        self._halves = road.halves
        self._weights = 1.0 / (1.0 + ahead / params.fit_weight_range) ** 2
        self._weights_row = self._weights.reshape(1, -1)  # as the compiled fit takes them
        self._noisy = params.noise_std > 0.0 or params.noise_growth > 0.0
        self._last: LaneModel | None = None
        self._s_hint = 0.0
        self.oncoming = oncoming
        self.curvature_map = curvature_map
        #: ``(station, speed) -> (distances, speeds)`` ahead: the loop's speed forecast
        #: (:meth:`sim.run.loop.Simulation.speed_forecast`), given to each lane model
        self.speed_forecast: Callable[[float, float], tuple[np.ndarray, np.ndarray]] | None = None
        self._preview_count = int(params.view_range / road.centre.ds) + 1
        self.measurements = 0
        self.dropouts = 0
        self.short_fits = 0

    def reset(self, s_hint: float = 0.0) -> None:
        """Forget the held model before a new run."""
        self._last = None
        self._s_hint = s_hint
        self.measurements = 0
        self.dropouts = 0
        self.short_fits = 0

    @property
    def station_hint(self) -> float:
        """The station [m] the next measurement's search starts from (the last one's)."""
        return self._s_hint

    def measure(self, k: int, state_at: Callable[[int], VehicleState]) -> LaneModel:
        """The lane model delivered at step ``k``; ``state_at(j)`` is the pose at step j."""
        p = self.params
        if (
            p.dropout_probability > 0.0
            and self._last is not None
            and self.rng.random() < p.dropout_probability
        ):
            self.dropouts += 1
            last = self._last
            return LaneModel(
                last.mid,
                last.left,
                last.right,
                last.view_range,
                last.residual,
                last.k,
                held=True,
                preview=last.preview,
                speed_ahead=last.speed_ahead,
            )
        seen = state_at(max(k - p.latency_steps, 0))
        model = self.fit(seen, k)
        if self.oncoming is not None and self.oncoming():
            model = LaneModel(
                model.mid,
                model.left,
                model.right,
                model.view_range,
                model.residual,
                model.k,
                oncoming=True,
                preview=model.preview,
                speed_ahead=model.speed_ahead,
            )
        self._last = model
        self.measurements += 1
        return model

    def fit(self, state: VehicleState, k: int) -> LaneModel:
        """Fit the three lane lines seen from ``state`` (no latency, no dropout)."""
        p = self.params
        line = self.road.centre
        view = p.view_range

        # where the car is on the road and the cubics of the mid, left and right line points
        # in the vehicle frame, in one compiled call
        found, s0, i0, coef, rms, worst = _camera(
            line.x, line.y, line.nx, line.ny, line.ds, self._halves, self._s_hint, self._count,
            self._stride, state.x, state.y, state.yaw, self._weights_row, view,
        )  # fmt: skip
        if not found:  # far from the hint: the road's tree search, then again from there
            hint = line.locate_near(state.x, state.y, self._s_hint)[0]
            found, s0, i0, coef, rms, worst = _camera(
                line.x, line.y, line.nx, line.ny, line.ds, self._halves, hint, self._count,
                self._stride, state.x, state.y, state.yaw, self._weights_row, view,
            )  # fmt: skip
        self._s_hint = s0
        shorten = p.max_fit_error is not None and worst > p.max_fit_error
        if shorten or self._noisy:  # the points themselves (the fit had them, not kept)
            xv, yv = _view_kernel(
                line.x, line.y, line.nx, line.ny, self._halves, i0, self._count, self._stride,
                state.x, state.y, state.yaw,
            )  # fmt: skip
            n = xv.shape[1]
            weights = self._weights[:n]
        if shorten:
            n, view, coef, rms = self._shortened(xv, yv, weights)
            self.short_fits += 1
        if self._noisy:  # the same draws whatever the range: runs stay comparable
            sigma = p.noise_std + p.noise_growth * np.maximum(xv, 0.0)
            yv = yv + sigma * self.rng.standard_normal(yv.shape)
            coef, rms, _ = fit_cubics(xv[:, :n], yv[:, :n], weights[:n], view)
        preview = None
        if self.curvature_map is not None:
            j = min(round(s0 / line.ds), self.curvature_map.size - 2)
            preview = self.curvature_map[j : j + self._preview_count]
            preview.flags.writeable = False
        return self._delivered(coef, rms, view, k, preview, s0, state.v)

    def _delivered(
        self, coef: np.ndarray, rms: np.ndarray, view: float, k: int,
        preview: np.ndarray | None, s0: float, v: float,
    ) -> LaneModel:  # fmt: skip
        """The lane model of the cubics ``coef`` (fitted over ``view`` metres at step ``k``,
        from a pose at station ``s0`` and speed ``v``), read-only: a planner (anyone's)
        cannot change the measurement under the run."""
        coef.flags.writeable = False
        rms.flags.writeable = False
        ahead = None
        if self.speed_forecast is not None:
            ahead = SpeedAhead(partial(self.speed_forecast, s0, v))
        return LaneModel.measured(coef[0], coef[1], coef[2], view, rms, k, preview, ahead)

    def compiled_camera(self) -> CameraSpec | None:
        """What :func:`camera_py` needs to measure in a kernel as :meth:`measure` does
        (the loop's compiled replans, :mod:`sim.run.replans`), or None where a measurement
        needs Python: noise, dropouts, an oncoming check, a preview, a sensor class of
        one's own (a fit to be shortened is Python's too, one at a time)."""
        p = self.params
        own = all(getattr(type(self), n) is getattr(LaneSensor, n) for n in OWN)
        if (
            not own
            or self._noisy
            or p.dropout_probability > 0.0
            or self.oncoming is not None
            or self.curvature_map is not None
        ):
            return None
        line = self.road.centre
        return CameraSpec(
            line.x, line.y, line.nx, line.ny, float(line.ds), self._halves, self._count,
            self._stride, self._weights_row, float(p.view_range),
            math.inf if p.max_fit_error is None else float(p.max_fit_error),
            int(p.latency_steps),
        )  # fmt: skip

    def adopt(
        self, count: int, s_hint: float, coef: np.ndarray, rms: np.ndarray, k: int, v: float
    ) -> None:
        """Take over ``count`` measurements a kernel made as :meth:`measure` would (the
        last at step ``k`` from a pose of speed ``v``, station ``s_hint``, cubics
        ``coef``)."""
        self._s_hint = s_hint
        self.measurements += count
        self._last = self._delivered(coef, rms, self.params.view_range, k, None, s_hint, v)

    def _shortened(
        self, xv: np.ndarray, yv: np.ndarray, weights: np.ndarray
    ) -> tuple[int, float, np.ndarray, np.ndarray]:
        """The longest range (points, metres) whose cubics fit within ``max_fit_error``.

        Bisection on the number of points between ``MIN_FIT_RANGE`` and the full view; the
        fit error is judged on the lane's true shape (the camera's model against the road,
        not its noise). Below ``MIN_FIT_RANGE`` the shortest fit is delivered as it is.
        """
        limit = self.params.max_fit_error
        assert limit is not None
        step = self._stride * self.road.centre.ds
        lo, hi = min(int(MIN_FIT_RANGE / step) + 1, xv.shape[1] - 1), xv.shape[1]

        def attempt(n: int) -> tuple[tuple[int, float, np.ndarray, np.ndarray], float]:
            view = (n - 1) * step
            coef, rms, worst = fit_cubics(xv[:, :n], yv[:, :n], weights[:n], view)
            return (n, view, coef, rms), worst

        best, worst = attempt(lo)
        if worst > limit:
            return best  # even the shortest range misfits
        while hi - lo > 1:  # lo fits, hi does not
            mid = (lo + hi) // 2
            trial, worst = attempt(mid)
            if worst <= limit:
                lo, best = mid, trial
            else:
                hi = mid
        return best


def fit_cubics(
    x: np.ndarray, y: np.ndarray, weights: np.ndarray, scale: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """Weighted least-squares cubics ``y = c0 + c1 x + c2 x^2 + c3 x^3``, one per row.

    ``x`` and ``y`` are ``(m, n)``, ``weights`` ``(n,)`` or ``(m, n)``; returns the
    coefficients ``(m, 4)`` lowest order first, the unweighted RMS residual of each row
    and the largest absolute residual of all. ``x`` is divided by ``scale`` inside, so
    the normal equations stay well conditioned. Compiled (:func:`_fit_cubics`).
    """
    w = np.ascontiguousarray(weights, dtype=float).reshape(-1, x.shape[-1])
    xa = np.ascontiguousarray(x, dtype=float)
    ya = np.ascontiguousarray(y, dtype=float)
    coef, rms, worst = _fit_cubics_kernel(xa, ya, w, float(scale))
    return coef, rms, float(worst)


@register_jitable  # also called from the loop's compiled replans (sim.run.replans)
def camera_py(
    lx: np.ndarray,
    ly: np.ndarray,
    nx: np.ndarray,
    ny: np.ndarray,
    ds: float,
    halves: np.ndarray,
    s_hint: float,
    count: int,
    stride: int,
    x0: float,
    y0: float,
    yaw: float,
    weights: np.ndarray,
    view: float,
) -> tuple[bool, float, int, np.ndarray, np.ndarray, float]:
    # LaneSensor.fit's near search, view and fit in one call (found False: the search from
    # the hint did not converge, nothing else done); the view's first road point i0 is
    # returned, not its points (boxing them cost a replan 0.6 us; _view_kernel remakes them)
    s0, _, found = locate_near_py(lx, ly, nx, ny, ds, x0, y0, s_hint)
    if not found:
        return False, s0, 0, np.empty((3, 4)), np.empty(3), 0.0
    i0 = min(math.ceil(s0 / ds), lx.size - 4 * stride)
    xv, yv = _view(lx, ly, nx, ny, halves, i0, count, stride, x0, y0, yaw)
    coef, rms, worst = _fit_cubics(xv, yv, weights[:, : xv.shape[1]], view)
    return True, s0, i0, coef, rms, worst


#: compiled :func:`camera_py`
_camera = kernel(camera_py)


@register_jitable
def _view(
    lx: np.ndarray,
    ly: np.ndarray,
    nx: np.ndarray,
    ny: np.ndarray,
    halves: np.ndarray,
    i0: int,
    count: int,
    stride: int,
    x0: float,
    y0: float,
    yaw: float,
) -> tuple[np.ndarray, np.ndarray]:
    # the road's points i0, i0 + stride, ... (at most `count`) on the mid-lane and at
    # +- the half width, in the frame of the car (planner.types.to_frame's arithmetic)
    n = len(range(i0, min(i0 + count * stride, lx.size), stride))
    xv, yv = np.empty((3, n)), np.empty((3, n))
    c, s = math.cos(yaw), math.sin(yaw)
    for j in range(n):
        i = i0 + j * stride
        h = halves[i]
        for r in range(3):
            d = 0.0 if r == 0 else h if r == 1 else -h
            dx = (lx[i] + d * nx[i]) - x0
            dy = (ly[i] + d * ny[i]) - y0
            xv[r, j] = c * dx + s * dy
            yv[r, j] = c * dy - s * dx
    return xv, yv


@register_jitable
def solve4(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a`` (4,) of ``A a = b[:, 0]``, a 4 x 4 system: Gaussian elimination with partial
    pivoting, on copies (a singular ``A`` gives inf or NaN, as the fit's callers check).
    Plain loops: LAPACK through ``np.linalg.solve`` cost the first run 5 s of compiling
    for 16 numbers."""
    M = A.copy()
    a = np.empty(4)
    for q in range(4):
        a[q] = b[q, 0]
    for c in range(4):
        p = c
        for r in range(c + 1, 4):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        if p != c:
            for q in range(4):
                M[c, q], M[p, q] = M[p, q], M[c, q]
            a[c], a[p] = a[p], a[c]
        for r in range(c + 1, 4):
            f = M[r, c] / M[c, c]
            for q in range(c, 4):
                M[r, q] -= f * M[c, q]
            a[r] -= f * a[c]
    for c in range(3, -1, -1):
        acc = a[c]
        for q in range(c + 1, 4):
            acc -= M[c, q] * a[q]
        a[c] = acc / M[c, c]
    return a


@register_jitable
def _fit_cubics(
    x: np.ndarray, y: np.ndarray, w: np.ndarray, scale: float
) -> tuple[np.ndarray, np.ndarray, float]:
    # the 4 x 4 normal equations per row (solve4), their ten moments and four right-hand
    # sides summed in one pass over the points: each sum runs over the points in order, as
    # one loop a sum would (the same numbers to the bit), and the fourteen sums, which do
    # not wait on each other, overlap (fourteen passes cost the camera 2 us of its 4)
    m, n = x.shape
    inv = 1.0 / scale
    coef, rms, worst = np.empty((m, 4)), np.empty(m), 0.0
    A, b = np.empty((4, 4)), np.empty((4, 1))
    for r in range(m):
        wr = w[r if w.shape[0] > 1 else 0]
        a00 = a01 = a02 = a03 = a11 = a12 = a13 = a22 = a23 = a33 = 0.0
        b0 = b1 = b2 = b3 = 0.0
        for j in range(n):
            u = x[r, j] * inv
            u2 = u * u
            u3 = u2 * u
            wj, yj = wr[j], y[r, j]
            a00 += wj * 1.0 * 1.0
            a01 += wj * 1.0 * u
            a02 += wj * 1.0 * u2
            a03 += wj * 1.0 * u3
            a11 += wj * u * u
            a12 += wj * u * u2
            a13 += wj * u * u3
            a22 += wj * u2 * u2
            a23 += wj * u2 * u3
            a33 += wj * u3 * u3
            b0 += wj * 1.0 * yj
            b1 += wj * u * yj
            b2 += wj * u2 * yj
            b3 += wj * u3 * yj
        A[0, 0], A[0, 1], A[0, 2], A[0, 3] = a00, a01, a02, a03
        A[1, 0], A[1, 1], A[1, 2], A[1, 3] = a01, a11, a12, a13
        A[2, 0], A[2, 1], A[2, 2], A[2, 3] = a02, a12, a22, a23
        A[3, 0], A[3, 1], A[3, 2], A[3, 3] = a03, a13, a23, a33
        b[0, 0], b[1, 0], b[2, 0], b[3, 0] = b0, b1, b2, b3
        a = solve4(A, b)
        ss = 0.0
        for j in range(n):
            u = x[r, j] * inv
            u2 = u * u
            res = 1.0 * a[0] + u * a[1] + u2 * a[2] + (u2 * u) * a[3]
            res -= y[r, j]
            ss += res * res
            worst = max(worst, abs(res))
        rms[r] = math.sqrt(ss / n)
        coef[r, 0], coef[r, 1] = a[0], a[1] / scale
        coef[r, 2], coef[r, 3] = a[2] / (scale * scale), a[3] / (scale * scale * scale)
    return coef, rms, worst


_fit_cubics_kernel = kernel(_fit_cubics)
_view_kernel = kernel(_view)


AUTHORS_SMOOTHING = 125.0  # [m] the authors' 100-sample moving mean at 20 Hz and 25 m/s


def corridor_curvature(
    road: Road, params: SensorParams, every: float = 5.0, window: float = AUTHORS_SMOOTHING
) -> np.ndarray:
    """The curvature map the camera makes on a pass along the lane centre (the authors'
    input): its mid-lane curvature at ``x = 0``, ``2 c2 / (1 + c1^2)^1.5``, every ``every``
    metres, interpolated to the road's stations and smoothed by a centred moving mean over
    ``window`` metres. What the planner knows ahead in closed loop is this map, made
    before the run: not the road's exact geometry."""
    from planner.types import VehicleState

    cam = LaneSensor(road, params, np.random.default_rng(0))
    stations = np.arange(0.0, max(road.length - params.view_range - 1.0, every), every)
    kappa = []
    x, y = road.to_xy(stations, 0.0)
    heading = road.heading_at(stations)
    for s0, xi, yi, hi in zip(stations, x, y, heading, strict=True):
        cam.reset(float(s0))
        lane = cam.fit(VehicleState(float(xi), float(yi), float(hi), 25.0, 0.0), 0)
        c1, c2 = float(lane.mid[1]), float(lane.mid[2])
        kappa.append(2.0 * c2 / (1.0 + c1 * c1) ** 1.5)
    k = np.interp(road.s, stations, np.array(kappa))
    n = max(1, round(window / road.centre.ds))
    pad = np.pad(k, (n // 2, n - 1 - n // 2), mode="edge")
    return np.asarray(np.convolve(pad, np.ones(n) / n, mode="valid"), dtype=float)

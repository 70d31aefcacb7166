"""A uniformly resampled polyline with a continuous Frenet frame.

The curve is stored at stations ``s_k = k * ds``. Between two stations the point moves
linearly and the normal is the normalised linear blend of the two station normals, so
``to_xy(s, d) = p(s) + d * n(s)`` is continuous in ``s`` and ``to_frenet`` inverts it
exactly (a quadratic per segment). Normals point left of the direction of travel.
"""

from __future__ import annotations

import math
from dataclasses import InitVar, dataclass, field
from typing import Any

import numpy as np
from numba.extending import register_jitable
from numpy.typing import ArrayLike, NDArray

from planner.jit import kernel
from planner.kernels import hypot, square

FloatArray = NDArray[np.float64]


def resample(x: ArrayLike, y: ArrayLike, spacing: float) -> tuple[FloatArray, FloatArray, float]:
    """Resample a polyline at equal arc-length spacing (about ``spacing``, ends kept).

    Returns the new ``x``, ``y`` and the exact spacing used.
    """
    xa, ya = np.asarray(x, float), np.asarray(y, float)
    seg = np.hypot(np.diff(xa), np.diff(ya))
    keep = np.concatenate(([True], seg > 1e-9))
    xa, ya = xa[keep], ya[keep]
    s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(xa), np.diff(ya)))))
    n = max(1, round(float(s[-1]) / spacing))
    grid = np.linspace(0.0, s[-1], n + 1)
    return np.interp(grid, s, xa), np.interp(grid, s, ya), float(s[-1] / n)


CLEARANCE_WINDOW = 8.0  # [m] along the line: see Polyline.to_frenet_track


@dataclass(frozen=True)
class Polyline:
    """Centre line at uniform stations with interpolated unit normals."""

    x: FloatArray  # [m]
    y: FloatArray  # [m]
    ds: float  # [m] station spacing
    nx: FloatArray = field(init=False, repr=False)
    ny: FloatArray = field(init=False, repr=False)
    _tree_built: Any = field(init=False, repr=False, default=None)  # scipy's cKDTree
    _clearance: FloatArray | None = field(init=False, repr=False, default=None)
    clearance_known: InitVar[FloatArray | None] = None  # a cached clearance()

    def __post_init__(self, clearance_known: FloatArray | None) -> None:
        if clearance_known is not None and clearance_known.shape == self.x.shape:
            object.__setattr__(self, "_clearance", np.ascontiguousarray(clearance_known))
        # Station tangents: the bisector of the two adjoining segments.
        seg_x, seg_y = np.diff(self.x), np.diff(self.y)
        seg_n = np.hypot(seg_x, seg_y)
        ux, uy = seg_x / seg_n, seg_y / seg_n
        tx = np.concatenate(([ux[0]], ux[:-1] + ux[1:], [ux[-1]]))
        ty = np.concatenate(([uy[0]], uy[:-1] + uy[1:], [uy[-1]]))
        norm = np.hypot(tx, ty)
        object.__setattr__(self, "nx", -ty / norm)
        object.__setattr__(self, "ny", tx / norm)

    @property
    def _tree(self) -> Any:
        """A KD-tree of the vertices (scipy), built on the first search that needs it."""
        if self._tree_built is None:
            from scipy.spatial import cKDTree  # imported when first needed: it is heavy

            object.__setattr__(self, "_tree_built", cKDTree(np.column_stack([self.x, self.y])))
        return self._tree_built

    @property
    def length(self) -> float:
        """Arc length of the polyline [m]."""
        return self.ds * (self.x.size - 1)

    @property
    def s(self) -> FloatArray:
        """Stations of the vertices [m]."""
        return np.arange(self.x.size, dtype=float) * self.ds

    def _segment(self, s: FloatArray) -> tuple[NDArray[np.intp], FloatArray]:
        u = np.clip(s / self.ds, 0.0, self.x.size - 1)
        i = np.minimum(u.astype(np.intp), self.x.size - 2)
        return i, u - i

    def to_xy(self, s: ArrayLike, d: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """World position of the Frenet point ``(s, d)``; ``s`` is clipped to the line."""
        s_a, d_a = np.broadcast_arrays(np.asarray(s, float), np.asarray(d, float))
        i, t = self._segment(s_a)
        nx = self.nx[i] + t * (self.nx[i + 1] - self.nx[i])
        ny = self.ny[i] + t * (self.ny[i + 1] - self.ny[i])
        nn = np.hypot(nx, ny)
        px = self.x[i] + t * (self.x[i + 1] - self.x[i])
        py = self.y[i] + t * (self.y[i + 1] - self.y[i])
        return px + d_a * nx / nn, py + d_a * ny / nn

    def to_frenet(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Station and signed lateral offset (left positive) of world points."""
        xa, ya = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        shape = xa.shape
        xa, ya = xa.ravel(), ya.ravel()
        _, j = self._tree.query(np.column_stack([xa, ya]))
        j = np.asarray(j, dtype=np.intp)
        best_s = np.full(xa.shape, np.nan)
        best_d = np.full(xa.shape, np.inf)
        last = self.x.size - 2
        for i in (np.clip(j - 1, 0, last), np.clip(j, 0, last)):
            t, d = self._solve_segment(i, xa, ya)
            inside = (t >= -1e-9) & (t <= 1.0 + 1e-9)
            # Past either end of the line: extend the end segment.
            at_end = ((i == 0) & (t < 0.0)) | ((i == last) & (t > 1.0))
            ok = (inside | at_end) & (np.abs(d) < np.abs(best_d))
            best_s = np.where(ok, (i + t) * self.ds, best_s)
            best_d = np.where(ok, d, best_d)
        return best_s.reshape(shape), best_d.reshape(shape)

    def to_frenet_track(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """:meth:`to_frenet` of points along a track (each near the one before, as the
        steps of a run), the same answer in a compiled walk instead of the tree search.

        The walk goes from the last point's nearest vertex down to the nearest one of this
        point. It is the tree's answer whenever the point is nearer to that vertex than
        half the vertex's *clearance* (its distance to every vertex more than
        ``CLEARANCE_WINDOW`` metres along the line): then no vertex farther along can be
        nearer. Points that fail the test (a road that comes back near itself, a jump)
        go through :meth:`to_frenet`.
        """
        xa = np.ascontiguousarray(np.asarray(x, float).ravel())
        ya = np.ascontiguousarray(np.asarray(y, float).ravel())
        if xa.size == 0:
            return xa.copy(), ya.copy()
        j0 = _nearest_vertex(self.x, self.y, xa[0], ya[0])  # the tree's answer, no tree
        s, d, ok = _track(
            xa, ya, self.x, self.y, self.nx, self.ny, self.ds, self.clearance(), int(j0)
        )
        if not ok.all():
            bad = ~ok
            s[bad], d[bad] = self.to_frenet(xa[bad], ya[bad])
        return s, d

    def clearance(self) -> FloatArray:
        """Per vertex, a lower bound of its distance to every vertex more than
        ``CLEARANCE_WINDOW`` metres along the line (computed once, from the tree)."""
        if self._clearance is None:
            w = math.ceil(CLEARANCE_WINDOW / self.ds)
            k = min(2 * w + 4, self.x.size)
            pts = np.column_stack([self.x, self.y])
            dist, idx = self._tree.query(pts, k=k)
            far = np.abs(idx - np.arange(self.x.size)[:, None]) > w
            first = np.where(far.any(axis=1), np.argmax(far, axis=1), k - 1)
            bound = dist[np.arange(self.x.size), first]
            if k == self.x.size:  # every vertex seen: no far vertex is no bound at all
                bound = np.where(far.any(axis=1), bound, np.inf)
            # inside the window the walk trusts the distance to fall to one minimum: true
            # where the line turns by less than a right angle either way; where it turns
            # more (a hairpin of a few metres) the tree answers
            turn = np.concatenate(([0.0], np.cumsum(np.abs(np.diff(self.heading())))))
            ahead = turn[np.minimum(np.arange(turn.size) + w, turn.size - 1)] - turn
            behind = turn - turn[np.maximum(np.arange(turn.size) - w, 0)]
            bound = np.where(np.maximum(ahead, behind) < 0.5 * math.pi, bound, 0.0)
            object.__setattr__(self, "_clearance", np.ascontiguousarray(bound))
        assert self._clearance is not None
        return self._clearance

    def _solve_segment(
        self, i: NDArray[np.intp], x: FloatArray, y: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        # (p - P_i - t e) x (n_i + t m) = 0, a quadratic in t.
        ex, ey = self.x[i + 1] - self.x[i], self.y[i + 1] - self.y[i]
        n0x, n0y = self.nx[i], self.ny[i]
        mx, my = self.nx[i + 1] - n0x, self.ny[i + 1] - n0y
        qx, qy = x - self.x[i], y - self.y[i]
        a = -(ex * my - ey * mx)
        b = (qx * my - qy * mx) - (ex * n0y - ey * n0x)
        c = qx * n0y - qy * n0x
        lin = -c / np.where(b == 0.0, 1e-300, b)
        disc = np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))
        # The numerically stable root nearest the linear solution.
        q = -0.5 * (b + np.copysign(disc, b))
        with np.errstate(divide="ignore", invalid="ignore"):
            r1 = np.where(np.abs(a) > 1e-14 * np.abs(b), q / a, lin)
            r2 = np.where(q != 0.0, c / q, lin)
        t = np.where(np.abs(r1 - lin) < np.abs(r2 - lin), r1, r2)
        nx = n0x + t * mx
        ny = n0y + t * my
        nn = np.hypot(nx, ny)
        d = ((qx - t * ex) * nx + (qy - t * ey) * ny) / nn
        return t, d

    def locate_near(self, x: float, y: float, s_hint: float) -> tuple[float, float]:
        """``to_frenet`` of one point whose station is near ``s_hint`` (scalar, fast).

        Walks the segments from the hint's (compiled: :func:`locate_near_py`); for a point
        within a few metres of its hint this is exact and many times faster than the tree
        search, which answers for a point the walk does not reach.
        """
        s, d, found = _locate_near(self.x, self.y, self.nx, self.ny, self.ds, x, y, s_hint)
        if found:
            return float(s), float(d)
        s_far, d_far = self.to_frenet(x, y)  # far from the hint
        return float(s_far), float(d_far)

    def heading(self) -> FloatArray:
        """Unwrapped heading of the normals' tangent at each vertex [rad]."""
        return np.unwrap(np.arctan2(-self.nx, self.ny))


@kernel
def _track(
    px: FloatArray,
    py: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    nx: FloatArray,
    ny: FloatArray,
    ds: float,
    clearance: FloatArray,
    j: int,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    # Polyline.to_frenet point by point, the tree's nearest vertex found by walking
    n, last_v, last = px.size, cx.size - 1, cx.size - 2
    s_out, d_out, ok = np.empty(n), np.empty(n), np.ones(n, dtype=np.bool_)
    for p in range(n):
        x, y = px[p], py[p]
        dj = square(cx[j] - x) + square(cy[j] - y)
        while j < last_v and square(cx[j + 1] - x) + square(cy[j + 1] - y) < dj:
            j += 1
            dj = square(cx[j] - x) + square(cy[j] - y)
        while j > 0 and square(cx[j - 1] - x) + square(cy[j - 1] - y) < dj:
            j -= 1
            dj = square(cx[j] - x) + square(cy[j] - y)
        if not 2.0 * math.sqrt(dj) < clearance[j]:
            ok[p] = False
            s_out[p], d_out[p] = math.nan, math.nan
            continue
        best_s, best_d = math.nan, math.inf
        for i in (min(max(j - 1, 0), last), min(max(j, 0), last)):
            # Polyline._solve_segment, one point
            ex, ey = cx[i + 1] - cx[i], cy[i + 1] - cy[i]
            n0x, n0y = nx[i], ny[i]
            mx, my = nx[i + 1] - n0x, ny[i + 1] - n0y
            qx, qy = x - cx[i], y - cy[i]
            a = -(ex * my - ey * mx)
            b = (qx * my - qy * mx) - (ex * n0y - ey * n0x)
            c = qx * n0y - qy * n0x
            lin = -c / (b if b != 0.0 else 1e-300)
            disc = math.sqrt(max(b * b - 4.0 * a * c, 0.0))
            q = -0.5 * (b + math.copysign(disc, b))
            r1 = q / a if abs(a) > 1e-14 * abs(b) else lin
            r2 = c / q if q != 0.0 else lin
            t = r1 if abs(r1 - lin) < abs(r2 - lin) else r2
            inside = t >= -1e-9 and t <= 1.0 + 1e-9
            at_end = (i == 0 and t < 0.0) or (i == last and t > 1.0)
            if not (inside or at_end):  # not this segment's point: its d is not needed
                continue
            ux, uy = n0x + t * mx, n0y + t * my
            d = ((qx - t * ex) * ux + (qy - t * ey) * uy) / hypot(ux, uy)
            if abs(d) < abs(best_d):
                best_s, best_d = (i + t) * ds, d
        s_out[p], d_out[p] = best_s, best_d
    return s_out, d_out, ok


@register_jitable
def _solve_one(
    cx: FloatArray, cy: FloatArray, nx: FloatArray, ny: FloatArray, i: int, x: float, y: float
) -> tuple[float, float]:
    """:meth:`Polyline._solve_segment` of one point, in plain floats."""
    x0, y0 = cx[i], cy[i]
    ex, ey = cx[i + 1] - x0, cy[i + 1] - y0
    n0x, n0y = nx[i], ny[i]
    mx, my = nx[i + 1] - n0x, ny[i + 1] - n0y
    qx, qy = x - x0, y - y0
    a = -(ex * my - ey * mx)
    b = (qx * my - qy * mx) - (ex * n0y - ey * n0x)
    c = qx * n0y - qy * n0x
    t = -c / b if b != 0.0 else 0.0
    if abs(a) > 1e-14 * abs(b):
        disc = math.sqrt(max(b * b - 4.0 * a * c, 0.0))
        q = -0.5 * (b + math.copysign(disc, b))
        r0 = q / a
        best = r0
        if q != 0.0:
            r1 = c / q
            if abs(r1 - t) < abs(r0 - t):
                best = r1
        t = best
    ux, uy = n0x + t * mx, n0y + t * my
    return t, ((qx - t * ex) * ux + (qy - t * ey) * uy) / hypot(ux, uy)


@register_jitable  # also called from the loop's compiled fast path (sim.run.fast)
def locate_near_py(
    cx: FloatArray,
    cy: FloatArray,
    nx: FloatArray,
    ny: FloatArray,
    ds: float,
    x: float,
    y: float,
    s_hint: float,
) -> tuple[float, float, bool]:
    """:meth:`Polyline.locate_near` on the line ``cx, cy`` (normals ``nx, ny``, spacing
    ``ds``) without its far fallback (``False``: not found from the hint)."""
    last = cx.size - 2
    i = min(max(int(s_hint / ds), 0), last)
    for _ in range(16):
        t, d = _solve_one(cx, cy, nx, ny, i, x, y)
        if t > 1.0 and i < last:
            i = min(i + int(t), last)
        elif t < 0.0 and i > 0:
            i = max(i + math.floor(t), 0)
        else:
            return (i + t) * ds, d, True
    return 0.0, 0.0, False


_locate_near = kernel(locate_near_py)


@kernel
def _nearest_vertex(cx: FloatArray, cy: FloatArray, x: float, y: float) -> int:
    # the first vertex of least squared distance to (x, y), as the tree's query gives it
    best, j = math.inf, 0
    for i in range(cx.size):
        d = square(cx[i] - x) + square(cy[i] - y)
        if d < best:
            best, j = d, i
    return j

"""Compiled (numba) kernels for the per-replan work of the planners.

Each kernel has a plain-Python twin with the same arithmetic (``*_py``); the tests check
the compiled kernels against them and against the numpy clothoid sampler. Kernels take
and return float64 arrays only. ``cache=True`` keeps the compiled code in
``__pycache__`` so only the first run on a machine pays the compilation.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba.extending import overload, register_jitable
from numpy.typing import NDArray

from planner.jit import kernel

FloatArray = NDArray[np.float64]

# three-point Gauss-Legendre on [0, 1]: exact to 1e-10 m per metre for |kappa| <= 0.2 1/m
_U = np.array([0.5 - 0.5 * math.sqrt(0.6), 0.5, 0.5 + 0.5 * math.sqrt(0.6)])
_W = np.array([5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0])


def hypot(a: float, b: float) -> float:
    """``sqrt(a^2 + b^2)`` as the C library rounds it: numba's ``math.hypot`` is the C
    library's, CPython's own ``math.hypot`` rounds differently (in the last bit, about one
    call in 200), so the kernels call this and their two tiers agree (:mod:`planner.jit`)."""
    return float(np.hypot(a, b))


@overload(hypot)
def _hypot_compiled(a: float, b: float) -> Callable[[float, float], float]:
    def impl(a: float, b: float) -> float:  # numba's math.hypot: the C library's
        return math.hypot(a, b)

    return impl


@register_jitable
def square(a: float) -> float:
    """``a ** 2`` as numba computes it (``a * a``; Python's ``**`` calls ``pow``)."""
    return a * a


@register_jitable
def wrap(angle: float) -> float:
    """An angle in ``[-pi, pi)`` [rad]: the project's one angle-wrapping rule.

    >>> round(wrap(3.0 * math.pi / 2.0), 12)
    -1.570796326795
    """
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def sample_chain_py(par: FloatArray, spacing: float) -> FloatArray:
    """Sample clothoids ``par[j] = (x0, y0, theta0, kappa0, dkappa, length)`` end to end.

    Returns an array ``(5, n)``: ``s``, ``x``, ``y``, ``theta``, ``kappa`` at about
    ``spacing`` metres, each segment integrated from its own start point.
    """
    m = par.shape[0]
    counts = np.empty(m, dtype=np.int64)
    total = 1
    for j in range(m):
        c = math.ceil(par[j, 5] / spacing)
        counts[j] = c if c > 0 else 1
        total += counts[j]
    out = np.empty((5, total))
    out[0, 0] = 0.0
    out[1, 0] = par[0, 0]
    out[2, 0] = par[0, 1]
    out[3, 0] = par[0, 2]
    out[4, 0] = par[0, 3]
    k = 1
    s_base = 0.0
    for j in range(m):
        x, y = par[j, 0], par[j, 1]
        th0, k0, dk, length = par[j, 2], par[j, 3], par[j, 4], par[j, 5]
        n = counts[j]
        h = length / n
        for i in range(n):
            a = i * h
            sx = 0.0
            sy = 0.0
            for q in range(3):
                t = a + h * _U[q]
                th = th0 + t * (k0 + 0.5 * dk * t)
                sx += _W[q] * math.cos(th)
                sy += _W[q] * math.sin(th)
            x += h * sx
            y += h * sy
            b = a + h
            out[0, k] = s_base + b
            out[1, k] = x
            out[2, k] = y
            out[3, k] = th0 + b * (k0 + 0.5 * dk * b)
            out[4, k] = k0 + dk * b
            k += 1
        s_base += length
    return out


@register_jitable  # also called from the compiled midlane_plan
def lane_nodes_py(c: FloatArray, ox: float, oy: float, distances: FloatArray) -> FloatArray:
    """Points on the cubic ``y = c0 + c1 x + c2 x^2 + c3 x^3`` at straight-line distances.

    For each distance ``d`` the first ``x > ox`` with ``|(x, y(x)) - (ox, oy)| = d`` (Newton
    from ``x = ox + d``). Returns ``(5, N)``: ``x``, ``y``, heading ``atan(y')``, the arc
    length of the cubic from ``x = ox`` (five-point Gauss-Legendre per subsection) and the
    mean curvature of each subsection (heading change over arc length).
    """
    n = distances.shape[0]
    out = np.empty((5, n))
    x_prev = ox
    arc = 0.0
    heading_prev = math.atan(c[1] + ox * (2.0 * c[2] + 3.0 * c[3] * ox))
    g5u = np.array(
        [0.04691007703066800, 0.23076534494715845, 0.5, 0.76923465505284155, 0.95308992296933200]
    )
    g5w = np.array(
        [
            0.11846344252809454,
            0.23931433524968324,
            0.28444444444444444,
            0.23931433524968324,
            0.11846344252809454,
        ]
    )
    for i in range(n):
        d = distances[i]
        x = ox + d
        for _ in range(30):
            y = c[0] + x * (c[1] + x * (c[2] + x * c[3]))
            dy = c[1] + x * (2.0 * c[2] + 3.0 * c[3] * x)
            f = (x - ox) * (x - ox) + (y - oy) * (y - oy) - d * d
            df = 2.0 * (x - ox) + 2.0 * (y - oy) * dy
            step = f / df
            x -= step
            if abs(step) < 1e-10:
                break
        y = c[0] + x * (c[1] + x * (c[2] + x * c[3]))
        dy = c[1] + x * (2.0 * c[2] + 3.0 * c[3] * x)
        seg = 0.0
        for q in range(5):
            u = x_prev + (x - x_prev) * g5u[q]
            du = c[1] + u * (2.0 * c[2] + 3.0 * c[3] * u)
            seg += g5w[q] * math.sqrt(1.0 + du * du)
        seg *= x - x_prev
        arc += seg
        heading = math.atan(dy)
        out[0, i] = x
        out[1, i] = y
        out[2, i] = heading
        out[3, i] = arc
        out[4, i] = (heading - heading_prev) / seg
        x_prev = x
        heading_prev = heading
    return out


@register_jitable
def _arc_lengths(rows: FloatArray) -> None:
    """Row 0 of a path's rows: the arc length along the chords of rows 1, 2 (x, y)."""
    rows[0, 0] = 0.0
    for i in range(1, rows.shape[1]):
        step = hypot(rows[1, i] - rows[1, i - 1], rows[2, i] - rows[2, i - 1])
        rows[0, i] = rows[0, i - 1] + step


def midlane_rows_py(
    c: FloatArray, view: float, spacing: float, x0: float, y0: float, yaw: float
) -> FloatArray:
    """The cubic ``c`` from the rear axle to ``view`` every ``spacing`` as a world-frame
    path placed at ``(x0, y0, yaw)``: rows ``s, x, y, heading, curvature`` (the arithmetic
    of :func:`planner.midlane.midlane_path`, point by point)."""
    n = math.ceil((view + 0.5 * spacing) / spacing)
    out = np.empty((5, n))
    cs, sn = math.cos(yaw), math.sin(yaw)
    c0, c1, c2, c3 = c[0], c[1], c[2], c[3]
    for i in range(n):
        xv = i * spacing
        yv = c0 + xv * (c1 + xv * (c2 + xv * c3))
        d1 = c1 + xv * (2.0 * c2 + 3.0 * c3 * xv)
        d2 = 2.0 * c2 + 6.0 * c3 * xv
        out[1, i] = x0 + cs * xv - sn * yv
        out[2, i] = y0 + sn * xv + cs * yv
        out[3, i] = yaw + math.atan(d1)
        out[4, i] = d2 / (1.0 + d1 * d1) ** 1.5
    _arc_lengths(out)
    return out


@register_jitable  # also called from the compiled g2_rows
def quintic_rows_py(
    knots: FloatArray, spacing: float, x0: float, y0: float, yaw: float
) -> FloatArray:
    """The piecewise quintic through ``knots`` (rows ``x, y, slope, second``) sampled
    every ``spacing`` metres of x (each knot once) and placed at ``(x0, y0, yaw)``: rows
    ``s, x, y, heading, curvature`` of a world-frame path.

    The LDM's ``g2`` path is the graph ``y(x)`` of this piecewise quintic in the vehicle
    frame: on each piece the quintic that matches value, slope and second derivative at
    both ends (Hermite interpolation of order two; the lateral quintic of Werling et al.,
    ICRA 2010, piece by piece), so ``y``, its heading ``atan(y')`` and its curvature
    ``y'' / (1 + y'^2)^1.5`` are continuous everywhere. Why quintics and not a G2 clothoid
    spline: a quintic Hermite piece is closed-form (no iteration, no failure), and its
    three end conditions are exactly the ones a G2 join needs. Domain: a graph cannot turn
    through 90 degrees; nor can the camera's cubic it follows.
    """
    m = knots.shape[0]
    counts = np.empty(m - 1, dtype=np.int64)
    total = 1
    for i in range(m - 1):
        counts[i] = max(1, math.ceil((knots[i + 1, 0] - knots[i, 0]) / spacing))
        total += counts[i]
    out = np.empty((5, total))
    cs, sn = math.cos(yaw), math.sin(yaw)
    j = 0
    for i in range(m - 1):
        ax, ay, a1, a2 = knots[i, 0], knots[i, 1], knots[i, 2], knots[i, 3]
        bx, by, b1, b2 = knots[i + 1, 0], knots[i + 1, 1], knots[i + 1, 2], knots[i + 1, 3]
        h = bx - ax
        c0, c1, c2 = ay, h * a1, 0.5 * h * h * a2
        p = by - (c0 + c1 + c2)
        v = h * b1 - (c1 + 2.0 * c2)
        acc = h * h * b2 - 2.0 * c2
        c3 = 10.0 * p - 4.0 * v + 0.5 * acc
        c4 = -15.0 * p + 7.0 * v - acc
        c5 = 6.0 * p - 3.0 * v + 0.5 * acc
        n = counts[i]
        step = h / n
        for q in range(0 if i == 0 else 1, n + 1):
            x = bx if q == n else ax + q * step
            u = (x - ax) / h
            y = c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5))))
            dy = (c1 + u * (2.0 * c2 + u * (3.0 * c3 + u * (4.0 * c4 + u * 5.0 * c5)))) / h
            d2y = (2.0 * c2 + u * (6.0 * c3 + u * (12.0 * c4 + u * 20.0 * c5))) / (h * h)
            out[1, j] = x0 + cs * x - sn * y
            out[2, j] = y0 + sn * x + cs * y
            out[3, j] = yaw + math.atan(dy)
            out[4, j] = d2y / (1.0 + dy * dy) ** 1.5
            j += 1
    _arc_lengths(out)
    return out


@register_jitable
def _knot(x: float, y: float, heading: float, curvature: float, out: FloatArray) -> None:
    """The knot of a point with a heading [rad, from +x] and a curvature [1/m, left +]
    into ``out = (x, y, slope, second)``."""
    slope = math.tan(heading)
    out[0], out[1], out[2] = x, y, slope
    out[3] = curvature * (1.0 + slope * slope) ** 1.5


@register_jitable  # also called from the compiled midlane_plan
def g2_rows_py(
    gx: FloatArray,
    gy: FloatArray,
    gh: FloatArray,
    delta: FloatArray,
    mid: FloatArray,
    origin: FloatArray,
    reach: float,
    spacing: float,
    x0: float,
    y0: float,
    yaw: float,
) -> tuple[int, FloatArray]:
    """The LDM's g2 path (:meth:`planner.ldm.LDMPlanner._g2`, its arithmetic) through the
    nodes ``gx, gy, gh`` (vehicle frame, on the mid-lane ``mid``) offset by ``delta``,
    from ``origin = (x, y, heading, curvature)``, reaching the plan at ``x = reach``.

    Returns ``(0, rows)`` (:func:`quintic_rows_py`'s) or a failure code with empty rows:
    1 the offset nodes do not advance, 2 no finite path of curvature below 0.5 1/m.
    """
    n = gx.size
    ox, oy, oth, okappa = origin[0], origin[1], origin[2], origin[3]
    nodes = np.empty((n, 4))
    prev = ox
    for i in range(n):
        nx = gx[i] - math.sin(gh[i]) * delta[i]
        ny = gy[i] + math.cos(gh[i]) * delta[i]
        if nx - prev <= 0.5:
            return 1, np.empty((5, 0))
        prev = nx
        c1, c2, c3 = mid[1], mid[2], mid[3]
        d1 = c1 + gx[i] * (2.0 * c2 + 3.0 * c3 * gx[i])
        d2 = 2.0 * c2 + 6.0 * c3 * gx[i]
        k_mid = d2 / (1.0 + d1 * d1) ** 1.5
        k_node = k_mid / max(1.0 - k_mid * delta[i], 0.1)  # the offset curve's
        _knot(nx, ny, gh[i], k_node, nodes[i])
    knots = np.empty((n + 2, 4))
    _knot(ox, oy, oth, okappa, knots[0])
    m = 1
    if n == 1 or reach <= nodes[0, 0]:
        for i in range(n):  # the transition ends at the near node: through every node
            for q in range(4):
                knots[m, q] = nodes[i, q]
            m += 1
    else:
        j = -1
        for i in range(1, n):
            if reach < nodes[i, 0] - 1.0:
                j = i
                break
        if j < 0:  # the transition would pass the last node: end on it
            for q in range(4):
                knots[m, q] = nodes[n - 1, q]
            m += 1
        else:  # join the new plan inside its piece from node j - 1 to node j
            a, b = nodes[j - 1], nodes[j]
            h = b[0] - a[0]
            c0, c1, c2 = a[1], h * a[2], 0.5 * h * h * a[3]
            p = b[1] - (c0 + c1 + c2)
            v = h * b[2] - (c1 + 2.0 * c2)
            acc = h * h * b[3] - 2.0 * c2
            c3 = 10.0 * p - 4.0 * v + 0.5 * acc
            c4 = -15.0 * p + 7.0 * v - acc
            c5 = 6.0 * p - 3.0 * v + 0.5 * acc
            u = (reach - a[0]) / h
            knots[m, 0] = reach
            knots[m, 1] = c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5))))
            knots[m, 2] = (c1 + u * (2.0 * c2 + u * (3.0 * c3 + u * (4.0 * c4 + u * 5.0 * c5)))) / h
            knots[m, 3] = (2.0 * c2 + u * (6.0 * c3 + u * (12.0 * c4 + u * 20.0 * c5))) / (h * h)
            m += 1
            for i in range(j, n):
                for q in range(4):
                    knots[m, q] = nodes[i, q]
                m += 1
    rows = quintic_rows_py(knots[:m], spacing, x0, y0, yaw)
    worst = 0.0
    for i in range(rows.shape[1]):
        if not math.isfinite(rows[2, i]):
            return 2, np.empty((5, 0))
        worst = max(worst, abs(rows[4, i]))
    if not worst < 0.5:
        return 2, np.empty((5, 0))
    return 0, rows


@register_jitable
def remainder(x: float, y: float) -> float:
    """``math.remainder(x, y)`` (IEEE 754's: ``x - n y``, ``n`` the integer nearest ``x /
    y``, ties to even), exact as CPython's, where numba has no ``math.remainder``: the same
    steps (``fmod`` of the magnitudes, the half-way case by a second ``fmod``). An infinite
    ``x`` gives NaN, where ``math.remainder`` raises."""
    if not math.isfinite(x) or math.isnan(y) or y == 0.0:
        return math.nan
    if math.isinf(y):
        return x
    absx, absy = abs(x), abs(y)
    m = np.fmod(absx, absy)
    c = absy - m
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:  # half way: the even multiple
        r = m - 2.0 * np.fmod(0.5 * (absx - m), absy)
    return float(math.copysign(1.0, x) * r)


TWO_PI = 2.0 * math.pi
#: the plan's failures by their codes (midlane_plan_py's, g2_rows_py's)
PLAN_FAILURES = {
    1: "g2: offset nodes do not advance along the lane",
    2: "g2: no finite path of curvature below 0.5 1/m",
    3: "the lane model gives no finite curvature at the nodes",
    4: "the last node at x = {x:.1f} m is beyond the lane model's {view:.1f} m",
}
#: the rows, search memo and memo segment midlane_plan is given where there is no path
NO_PATH = (np.zeros((5, 2)), np.zeros(5), np.zeros(1, dtype=np.int64))


@register_jitable  # also called from the loop's compiled replans (sim.run.replans)
def midlane_plan_py(
    rows: FloatArray, has_path: bool, x: float, y: float, yaw: float, v: float,
    yaw_rate: float, hint: int, memo: FloatArray, mi: NDArray[np.int64], mid: FloatArray,
    view: float, distances: FloatArray, reach: float, spacing: float,
) -> tuple[int, FloatArray, FloatArray, float]:  # fmt: skip
    """The LDM's g2 path with zero offsets in one call (:meth:`planner.ldm.LDMPlanner.
    plan_path`'s steps for an offset model that says ``no_offsets``, a cubic curvature
    source and a fixed bound, in its order, through the same functions): the origin on
    the path being followed (``rows``; ``has_path`` False: the car's own motion), the nodes
    at ``distances`` on the mid-lane ``mid``, the path from the origin reaching the plan
    ``reach`` metres of x ahead of it (:func:`g2_rows_py`).

    Returns ``(code, rows, kappa, last)``: the path's rows, or a code of plan_path's
    failures with empty rows (1 and 2: :func:`g2_rows_py`'s; 3 no finite curvature at the
    nodes; 4 the last node beyond the lane model's ``view`` [m]), the subsection
    curvatures and the last node's x."""
    if has_path:
        ox, oy, h0, h1, t, okappa = origin_on_path_py(rows, x, y, yaw, hint, memo, mi)
        heading = h0 + t * remainder(h1 - h0, TWO_PI)
        oth = remainder(heading - yaw, TWO_PI)
    else:
        ox, oy, oth, okappa = 0.0, 0.0, 0.0, yaw_rate / max(v, 0.1)
    g = lane_nodes_py(mid, ox, oy, distances)
    kappa = g[4].copy()
    n = kappa.size
    last = g[0, n - 1]
    for i in range(n):
        if not math.isfinite(kappa[i]):
            return 3, np.empty((5, 0)), kappa, last
    if not last <= view + 1.0:
        return 4, np.empty((5, 0)), kappa, last
    origin = np.empty(4)
    origin[0], origin[1], origin[2], origin[3] = ox, oy, oth, okappa
    code, out = g2_rows_py(g[0], g[1], g[2], np.zeros(n), mid, origin, ox + reach, spacing,
                           x, y, yaw)  # fmt: skip
    return code, out, kappa, last


def lane_bound_py(
    raw: FloatArray,
    left: FloatArray,
    right: FloatArray,
    gx: FloatArray,
    gy: FloatArray,
    gh: FloatArray,
    room: float,
) -> FloatArray:
    """Offsets ``raw`` at the nodes ``gx, gy, gh`` kept inside the lane borders ``left``,
    ``right`` (cubics) less ``room`` across the lane (the LDM's lane bound)."""
    out = np.empty(raw.size)
    for i in range(raw.size):
        x, cos = gx[i], math.cos(gh[i])
        yl = left[0] + x * (left[1] + x * (left[2] + x * left[3]))
        yr = right[0] + x * (right[1] + x * (right[2] + x * right[3]))
        to_left = (yl - gy[i]) * cos - room
        to_right = (gy[i] - yr) * cos - room
        out[i] = min(max(raw[i], -max(to_right, 0.0)), max(to_left, 0.0))
    return out


@register_jitable  # also called from the loop's compiled fast path (sim.run.fast)
def locate_py(
    px: FloatArray,
    py: FloatArray,
    x: float,
    y: float,
    hint: int,
    memo: FloatArray,
    mi: NDArray[np.int64],
) -> tuple[int, float, float]:
    """:meth:`planner.types.PlannedPath.locate`: the nearest point of the polyline
    ``px, py`` to ``(x, y)`` by a walk from segment ``hint`` (``<= 0``: from the last
    query's), as ``(segment, fraction in [0, 1], signed offset)``; ``memo = (has, x, y,
    t, d)`` and ``mi[0]`` (its segment) hold the last query and answer."""
    if memo[0] > 0.5 and memo[1] == x and memo[2] == y:
        return mi[0], memo[3], memo[4]
    if hint <= 0 and memo[0] > 0.5:
        hint = mi[0]
    last = px.size - 2
    i = min(max(hint, 0), last)
    step = 0
    while True:
        x0, y0 = px[i], py[i]
        ex, ey = px[i + 1] - x0, py[i + 1] - y0
        qx, qy = x - x0, y - y0
        ee = ex * ex + ey * ey
        t = (qx * ex + qy * ey) / ee
        if t > 1.0 and i < last and step >= 0:
            i += 1
            step = 1
        elif t < 0.0 and i > 0 and step <= 0:
            i -= 1
            step = -1
        else:
            break
    d = (ex * qy - ey * qx) / math.sqrt(ee)
    tc = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
    memo[0], memo[1], memo[2], memo[3], memo[4] = 1.0, x, y, tc, d
    mi[0] = i
    return i, tc, d


@register_jitable
def origin_on_path_py(
    rows: FloatArray, x: float, y: float, yaw: float, hint: int, memo: FloatArray,
    mi: NDArray[np.int64],
) -> tuple[float, float, float, float, float, float]:  # fmt: skip
    """The point of a path (``rows``: ``s, x, y, heading, curvature``) abreast ``(x, y)``
    (:func:`locate_py` from segment ``hint``) in the frame of the car at ``(x, y, yaw)``
    (:func:`planner.types.to_frame`'s arithmetic), and its curvature, with the headings
    of its segment's ends and the fraction along it: ``(ox, oy, h0, h1, t, kappa)`` (the
    heading between them is the caller's: ``math.remainder`` has no compiled form)."""
    px, py, ph, pk = rows[1], rows[2], rows[3], rows[4]
    i, t, _ = locate_py(px, py, x, y, hint, memo, mi)
    qx = px[i] + t * (px[i + 1] - px[i])
    qy = py[i] + t * (py[i + 1] - py[i])
    kappa = pk[i] + t * (pk[i + 1] - pk[i])
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = qx - x, qy - y
    return c * dx + s * dy, c * dy - s * dx, ph[i], ph[i + 1], t, kappa


@register_jitable
def point_at_distance_py(
    px: FloatArray, py: FloatArray, spacing: float, x: float, y: float, start: int, dist: float
) -> tuple[float, float]:
    """:meth:`planner.types.PlannedPath.point_at_distance`: the first point of the
    polyline from segment ``start`` on at ``dist`` from ``(x, y)`` (the last segment
    extended past the end)."""
    n = px.size - 1
    r2 = dist * dist
    # jump close to the answer (points are about `spacing` apart), then walk
    j = min(max(start, 0) + max(int(dist / spacing) - 1, 1), n)
    while j > start + 1 and square(px[j - 1] - x) + square(py[j - 1] - y) >= r2:
        j -= 1
    while j < n and square(px[j] - x) + square(py[j] - y) < r2:
        j += 1
    # intersect segment (j-1, j) with the circle around (x, y)
    ax, ay = px[j - 1] - x, py[j - 1] - y
    ex, ey = px[j] - px[j - 1], py[j] - py[j - 1]
    a = ex * ex + ey * ey
    b = 2.0 * (ax * ex + ay * ey)
    c = ax * ax + ay * ay - r2
    disc = b * b - 4.0 * a * c
    t = (-b + math.sqrt(disc)) / (2.0 * a) if disc > 0.0 and a > 0.0 else 1.0
    return px[j - 1] + t * ex, py[j - 1] + t * ey


def body_clearance_py(
    px: FloatArray, py: FloatArray, ph: FloatArray, x0: float, y0: float, yaw: float,
    left: FloatArray, right: FloatArray, x_from: float, x_to: float,
    half: float, front: float, back: float,
) -> float:  # fmt: skip
    """The smallest distance [m] of a body (``half`` its width, ``front`` and ``back`` its
    ends about the rear axle) placed on the path points ``px, py`` with heading ``ph``
    (world frame) inside the lane cubics ``left`` and ``right`` (vehicle frame at ``x0, y0,
    yaw``): its left corners against the left line, its right ones against the right, over
    the points with ``x_from <= x <= x_to`` (inf: none; negative: a corner beyond)."""
    c, s = math.cos(yaw), math.sin(yaw)
    best = math.inf
    for i in range(px.size):
        dx, dy = px[i] - x0, py[i] - y0
        x = c * dx + s * dy
        if x < x_from or x > x_to:
            continue
        y = c * dy - s * dx
        h = ph[i] - yaw
        ch, sh = math.cos(h), math.sin(h)
        for lon in (front, back):
            for side in (1.0, -1.0):
                cx = x + ch * lon - sh * side * half
                cy = y + sh * lon + ch * side * half
                line = left if side > 0.0 else right
                border = line[0] + cx * (line[1] + cx * (line[2] + cx * line[3]))
                inside = border - cy if side > 0.0 else cy - border
                best = min(best, inside)
    return best


_jit = kernel  # planner.jit: compiled, or interpreted on a machine not compiled yet
#: compiled :func:`body_clearance_py`
body_clearance_kernel: Callable[..., float] = _jit(body_clearance_py)
#: compiled :func:`locate_py`
locate: Callable[..., tuple[int, float, float]] = _jit(locate_py)
#: compiled :func:`origin_on_path_py`
origin_on_path: Callable[..., tuple[float, ...]] = _jit(origin_on_path_py)
#: compiled :func:`point_at_distance_py`
point_at_distance: Callable[..., tuple[float, float]] = _jit(point_at_distance_py)
#: compiled :func:`lane_bound_py`
lane_bound: Callable[..., FloatArray] = _jit(lane_bound_py)
#: compiled :func:`quintic_rows_py`
quintic_rows: Callable[..., FloatArray] = _jit(quintic_rows_py)
#: compiled :func:`g2_rows_py`
g2_rows: Callable[..., tuple[int, FloatArray]] = _jit(g2_rows_py)
#: compiled :func:`midlane_plan_py`
midlane_plan: Callable[..., tuple[int, FloatArray, FloatArray, float]] = _jit(midlane_plan_py)
#: compiled :func:`midlane_rows_py`
midlane_rows: Callable[..., FloatArray] = _jit(midlane_rows_py)
_sample_chain = _jit(sample_chain_py)
_lane_nodes = _jit(lane_nodes_py)


def sample_chain(par: FloatArray, spacing: float) -> FloatArray:
    """:func:`sample_chain_py` (compiled, or interpreted: :mod:`planner.jit`)."""
    return _sample_chain(par, spacing)


def lane_nodes(c: FloatArray, ox: float, oy: float, distances: FloatArray) -> FloatArray:
    """:func:`lane_nodes_py` (compiled, or interpreted: :mod:`planner.jit`)."""
    return _lane_nodes(c, float(ox), float(oy), distances)

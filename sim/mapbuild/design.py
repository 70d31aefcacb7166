"""Designing an alignment from intersection points (PIs), the classical way.

A road of straights and curves is a polygon of tangent lines; at each vertex (PI)
a clothoid-arc-clothoid curve of radius ``R`` with equal spirals of length ``Ls``
joins the two tangents. Its tangent length ``T`` (PI to the spiral start, and PI
to the spiral end) follows from ``R``, ``Ls`` and the deflection ``delta``::

    tau = Ls / (2 R)                       spiral angle
    p   = y_s - R (1 - cos tau)            shift of the arc
    k   = x_s - R sin tau                  abscissa of the shifted centre
    T   = (R + p) tan(|delta| / 2) + k

with ``(x_s, y_s)`` the end of the spiral in its own frame. Straights are what is
left of each tangent between two curves.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq

from planner import clothoid
from sim.config.errors import DesignError
from sim.world.alignment import Alignment, ElementKind, chain

Point = tuple[float, float]

MIN_ARC_LENGTH = 50.0  # [m] RAL 2012: arcs at least 50 m


def heading_of(a: Point, b: Point) -> float:
    """Heading of the direction from ``a`` to ``b`` [rad]."""
    return math.atan2(b[1] - a[1], b[0] - a[0])


def deflection(h_in: float, h_out: float) -> float:
    """Signed turn from heading ``h_in`` to ``h_out`` in (-pi, pi], positive left."""
    return math.remainder(h_out - h_in, 2.0 * math.pi)


def intersect(p: Point, hp: float, q: Point, hq: float) -> tuple[Point, float, float]:
    """Intersection of the line through ``p`` with heading ``hp`` and the one through ``q``.

    Returns the point and the signed distances from ``p`` and from ``q`` along each line.
    """
    u = (math.cos(hp), math.sin(hp))
    v = (math.cos(hq), math.sin(hq))
    den = u[0] * v[1] - u[1] * v[0]
    if abs(den) < 1e-12:
        raise DesignError("tangent lines are parallel")
    dx, dy = q[0] - p[0], q[1] - p[1]
    t = (dx * v[1] - dy * v[0]) / den
    r = (dx * u[1] - dy * u[0]) / den
    return (p[0] + t * u[0], p[1] + t * u[1]), t, r


def spiral_length_for(radius: float, delta: float) -> float:
    """Spiral length: ``R/3`` (A = R/sqrt 3), shortened so the arc keeps ``MIN_ARC_LENGTH``.

    RAL 2012 asks R/3 <= A <= R, i.e. R/9 <= Ls <= R; below R/9 the spiral is kept at R/9
    and the arc is allowed to be shorter.
    """
    return float(np.clip(radius * abs(delta) - MIN_ARC_LENGTH, radius / 9.0, radius / 3.0))


def tangent_length(radius: float, spiral: float, delta: float) -> float:
    """Tangent length ``T`` of a symmetric clothoid-arc-clothoid curve [m]."""
    tau = spiral / (2.0 * radius)
    if 2.0 * tau > abs(delta):
        raise DesignError(
            f"spirals of {spiral:.1f} m turn more than the deflection {math.degrees(delta):.2f} deg"
        )
    xs, ys, _ = clothoid.end_pose(0.0, 0.0, 0.0, 0.0, 1.0 / (radius * spiral), spiral)
    p = ys - radius * (1.0 - math.cos(tau))
    k = xs - radius * math.sin(tau)
    return (radius + p) * math.tan(abs(delta) / 2.0) + k


def radius_for_tangent(t_max: float, delta: float, r_min: float, r_max: float = 20000.0) -> float:
    """Largest radius in ``[r_min, r_max]`` whose curve fits a tangent length ``t_max``."""

    def excess(r: float) -> float:
        return tangent_length(r, spiral_length_for(r, delta), delta) - t_max

    if excess(r_min) > 0.0:
        raise DesignError(
            f"a curve deflecting {math.degrees(delta):.1f} deg needs a tangent of "
            f"{excess(r_min) + t_max:.0f} m at R = {r_min:.0f} m, only {t_max:.0f} m available"
        )
    if excess(r_max) <= 0.0:
        return r_max
    return float(brentq(excess, r_min, r_max, xtol=1e-6))


@dataclass(frozen=True)
class Curve:
    """A clothoid-arc-clothoid curve at an intersection point."""

    pi: Point  # [m]
    radius: float  # [m]
    spiral: float | None = None  # [m] spiral length; None: spiral_length_for()


def build(
    name: str,
    projection: str,
    start: Point,
    curves: Sequence[Curve],
    end: Point,
    max_abs_curvature: float,
) -> Alignment:
    """The alignment of straights and curves through ``start``, the PIs and ``end``."""
    vertices = [start, *(c.pi for c in curves), end]
    headings = [heading_of(a, b) for a, b in itertools.pairwise(vertices)]
    lengths = [math.dist(a, b) for a, b in itertools.pairwise(vertices)]
    pieces: list[tuple[ElementKind, float, float, float]] = []
    used_before = 0.0  # tangent consumed at the start of the current leg
    for j, c in enumerate(curves):
        delta = deflection(headings[j], headings[j + 1])
        spiral = c.spiral if c.spiral is not None else spiral_length_for(c.radius, delta)
        t = tangent_length(c.radius, spiral, delta)
        straight = lengths[j] - used_before - t
        if straight < -1e-6:
            raise DesignError(
                f"curve {j + 1} (R = {c.radius:.0f} m) overlaps the previous one by "
                f"{-straight:.1f} m"
            )
        if straight > 1e-6:
            pieces.append(("line", straight, 0.0, 0.0))
        k = math.copysign(1.0 / c.radius, delta)
        arc = c.radius * abs(delta) - spiral
        pieces.append(("spiral", spiral, 0.0, k))
        if arc > 1e-6:
            pieces.append(("arc", arc, k, k))
        pieces.append(("spiral", spiral, k, 0.0))
        used_before = t
    last = lengths[-1] - used_before
    if last < -1e-6:
        raise DesignError(f"the last curve overruns the end point by {-last:.1f} m")
    if last > 1e-6:
        pieces.append(("line", last, 0.0, 0.0))
    return chain(name, projection, (start[0], start[1], headings[0]), pieces, max_abs_curvature)


class _Pair(NamedTuple):
    """Geometry of two curves sharing a middle tangent."""

    pi_a: Point  # first PI
    room_in: float  # [m] from the in-tangent's point to the first PI
    room_a: float  # [m] from the first PI to the junction
    pi_b: Point  # second PI
    room_b: float  # [m] from the junction to the second PI
    room_out: float  # [m] from the second PI to the out-tangent's point
    delta_a: float  # [rad] deflection of the first curve
    delta_b: float  # [rad] deflection of the second curve


def solve_pair(
    s_point: Point,
    h_in: float,
    junction: Point,
    e_point: Point,
    h_out: float,
    extension: float,
    r_min: float,
    first_radius: float | None = None,
) -> tuple[Curve, Curve]:
    """Two consecutive curves between an in-tangent and an out-tangent.

    The middle tangent passes through ``junction``. With ``first_radius`` unset its heading
    is chosen so that the smaller of the two radii is as large as possible: each curve may
    use its tangents up to ``junction`` and up to ``extension`` metres short of
    ``s_point`` / ``e_point``. With ``first_radius`` set, the first curve has that radius
    and the two curves reverse exactly at ``junction`` (no straight between them).
    """

    def geometry(thm: float) -> _Pair | None:
        try:
            pa, ta, ra = intersect(s_point, h_in, junction, thm)
            pb, rb, tb = intersect(junction, thm, e_point, h_out)
        except DesignError:
            return None
        g = _Pair(pa, ta, -ra, pb, rb, -tb, deflection(h_in, thm), deflection(thm, h_out))
        ok = g.room_in > extension and g.room_a > 0 and g.room_b > 0 and g.room_out > extension
        return g if ok else None

    def radii(g: _Pair) -> tuple[float, float]:
        ra = radius_for_tangent(min(g.room_in - extension, g.room_a), g.delta_a, r_min)
        rb = radius_for_tangent(min(g.room_b, g.room_out - extension), g.delta_b, r_min)
        return ra, rb

    def min_radius(g: _Pair) -> float:
        try:
            return min(radii(g))
        except DesignError:
            return 0.0

    grid = [math.radians(d) for d in np.arange(-180.0, 180.0, 0.05)]
    candidates = [(t, g) for t in grid if (g := geometry(t)) is not None]
    if not candidates:
        raise DesignError("no middle tangent through the junction joins the two tangents")
    if first_radius is None:
        _, g = max(candidates, key=lambda c: min_radius(c[1]))
        if min_radius(g) <= 0.0:
            raise DesignError(f"no pair of curves with R >= {r_min} m fits")
        ra, rb = radii(g)
        return Curve(g.pi_a, ra), Curve(g.pi_b, rb)
    r1 = first_radius

    def reverse_gap(thm: float) -> float:
        g = geometry(thm)
        assert g is not None
        return g.room_a - tangent_length(r1, spiral_length_for(r1, g.delta_a), g.delta_a)

    step = math.radians(0.06)
    best: tuple[Curve, Curve] | None = None
    for (a, _), (b, _) in itertools.pairwise(candidates):
        if b - a > step or reverse_gap(a) * reverse_gap(b) >= 0.0:
            continue
        g = geometry(float(brentq(reverse_gap, a, b, xtol=1e-12)))
        if g is None or g.room_in - extension < g.room_a or g.room_out - extension < g.room_b:
            continue
        try:
            rb = radius_for_tangent(g.room_b, g.delta_b, r_min)
        except DesignError:
            continue
        if best is None or rb > best[1].radius:
            best = (Curve(g.pi_a, r1), Curve(g.pi_b, rb))
    if best is None:
        raise DesignError(f"no reverse curve of R = {r1} m fits its tangents")
    return best

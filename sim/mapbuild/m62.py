"""The Main Road 62 reconstruction: an alignment designed through the ten evaluation curves.

What is grounded and what is synthetic is stated in ``maps/m62/README.md``. The design,
in short:

1. The twenty start/end points of the evaluation curves (WGS84) are projected into the
   map's transverse Mercator frame (:mod:`sim.world.geo`).
2. The road between two evaluation curves is straight: the tangent line through the end
   of one curve and the start of the next. Curves 2->3 and 4->5 share an end point (to
   within 18 m); their middle tangent passes through the midpoint of the two.
3. Each evaluation segment holds one clothoid-arc-clothoid curve at the intersection of
   its tangents, or, where the two tangents do not meet inside the segment (curves 6
   and 7 bend left then right), two curves joined by a middle tangent through the
   segment's chord midpoint.
4. Each curve is as gentle as its segment allows: its spirals start no earlier than
   ``extension`` metres after the segment start (the authors extended each segment by
   50 m) and end no later than ``extension`` before its end. Spirals are R/3 long
   (A = R / sqrt 3, inside RAL's R/3 <= A <= R).
5. The S-curve of the case study (curves 2 and 3) is the exception: its first curve has
   the radius ``s_curve_radius`` and the second is solved so that the two reverse with
   no straight between them; it is the sharpest curve of the route.
6. The first and last curves (1 and 10) have only one tangent fixed by the data; the
   other is chosen so the curve is symmetric about its segment (the PI is equidistant
   from the segment's two points). Approach straights before curve 1 and after curve 10
   bring the route to ``route_length``.

The evaluation points then lie on the road's centre line (the reference line, between
the two driving directions) wherever they fall on a straight.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from sim.config.errors import DesignError
from sim.mapbuild.design import (
    Curve,
    Point,
    build,
    deflection,
    heading_of,
    intersect,
    radius_for_tangent,
    solve_pair,
)
from sim.world.alignment import Alignment
from sim.world.geo import LocalFrame, tmerc

CONSECUTIVE_GAP = 30.0  # [m] an end and the next start closer than this share a point


@dataclass(frozen=True)
class EvaluationCurve:
    """One evaluation curve: its number and its start and end points."""

    number: int
    start_latlon: tuple[float, float]  # [deg]
    end_latlon: tuple[float, float]  # [deg]


@dataclass(frozen=True)
class M62Design:
    """Inputs of the reconstruction (``[design]`` in ``maps/m62/map.toml``)."""

    origin_lat: float = 47.07  # [deg] centre of the transverse Mercator frame
    origin_lon: float = 18.70  # [deg]
    extension: float = 50.0  # [m] straight kept inside each end of a segment
    min_radius: float = 200.0  # [m] |curvature| <= 0.005 1/m
    s_curve: tuple[int, int] = (2, 3)
    s_curve_radius: float = 440.0  # [m]
    route_length: float = 40000.0  # [m]
    max_abs_curvature: float = 0.005  # [1/m]


def read_evaluation_curves(path: str | Path) -> list[EvaluationCurve]:
    """Read ``evaluation_curves.csv`` (columns curve, start_lat, start_lon, end_lat, end_lon)."""
    p = Path(path)
    out: list[EvaluationCurve] = []
    try:
        with p.open(newline="", encoding="utf-8") as f:
            for row_no, row in enumerate(csv.DictReader(f), start=2):
                try:
                    out.append(
                        EvaluationCurve(
                            int(row["curve"]),
                            (float(row["start_lat"]), float(row["start_lon"])),
                            (float(row["end_lat"]), float(row["end_lon"])),
                        )
                    )
                except (KeyError, TypeError, ValueError) as exc:
                    raise DesignError(f"{p}: row {row_no}: bad or missing value ({exc})") from None
    except FileNotFoundError:
        raise DesignError(f"{p}: evaluation curve file not found") from None
    if [c.number for c in out] != list(range(1, len(out) + 1)):
        raise DesignError(f"{p}: curves must be numbered 1..N in road order")
    return out


def _midpoint(a: Point, b: Point) -> Point:
    return ((a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0)


def design_m62(curves: list[EvaluationCurve], params: M62Design) -> Alignment:
    """Design the reference line of the road through the evaluation curves."""
    frame = LocalFrame(tmerc(params.origin_lat, params.origin_lon))
    starts: list[Point] = []
    ends: list[Point] = []
    for c in curves:
        sx, sy = frame.to_xy(*c.start_latlon)
        ex, ey = frame.to_xy(*c.end_latlon)
        starts.append((float(sx), float(sy)))
        ends.append((float(ex), float(ey)))
    n = len(curves)
    if n < 2:
        raise DesignError("the design needs at least two evaluation curves")
    joined = [math.dist(ends[i], starts[i + 1]) < CONSECUTIVE_GAP for i in range(n - 1)]
    ext, r_min = params.extension, params.min_radius

    # Tangent lines between segments (None where two curves share a point).
    between: list[float | None] = [
        None if joined[i] else heading_of(ends[i], starts[i + 1]) for i in range(n - 1)
    ]

    # First and last curves: symmetric about their segment.
    def symmetric_pi(fixed: Point, h_fixed: float, other: Point, fixed_is_end: bool) -> Point:
        u = (math.cos(h_fixed), math.sin(h_fixed))
        chord = (other[0] - fixed[0], other[1] - fixed[1])
        along = chord[0] * u[0] + chord[1] * u[1]
        if fixed_is_end:
            along = -along
        if along <= 0.0:
            raise DesignError("an end curve turns by 90 degrees or more; no symmetric PI")
        t = (chord[0] ** 2 + chord[1] ** 2) / (2.0 * along)
        sign = -1.0 if fixed_is_end else 1.0
        return (fixed[0] + sign * t * u[0], fixed[1] + sign * t * u[1])

    h_first_out = between[0]
    h_last_in = between[-1]
    if h_first_out is None or h_last_in is None:
        raise DesignError("the first and last evaluation curves cannot share points")
    pi_first = symmetric_pi(ends[0], h_first_out, starts[0], fixed_is_end=True)
    pi_last = symmetric_pi(starts[-1], h_last_in, ends[-1], fixed_is_end=False)
    h_start = heading_of(starts[0], pi_first)
    h_end = heading_of(pi_last, ends[-1])

    def single(i: int, h_in: float, h_out: float) -> list[Curve] | None:
        try:
            pi, t_s, r_e = intersect(starts[i], h_in, ends[i], h_out)
        except DesignError:
            return None
        if t_s <= ext or -r_e <= ext:
            return None
        try:
            r = radius_for_tangent(min(t_s, -r_e) - ext, deflection(h_in, h_out), r_min)
        except DesignError:
            return None
        return [Curve(pi, r)]

    pis: list[Curve] = []
    i = 0
    while i < n:
        h_in = h_start if i == 0 else between[i - 1]
        assert h_in is not None
        if i < n - 1 and joined[i]:
            h_out = h_end if i + 1 == n - 1 else between[i + 1]
            assert h_out is not None
            junction = _midpoint(ends[i], starts[i + 1])
            first_r = params.s_curve_radius if (i + 1, i + 2) == tuple(params.s_curve) else None
            pis += solve_pair(starts[i], h_in, junction, ends[i + 1], h_out, ext, r_min, first_r)
            i += 2
            continue
        h_out = h_end if i == n - 1 else between[i]
        assert h_out is not None
        one = single(i, h_in, h_out)
        if one is None:
            one = list(
                solve_pair(
                    starts[i], h_in, _midpoint(starts[i], ends[i]), ends[i], h_out, ext, r_min
                )
            )
        pis += one
        i += 1

    def with_approaches(l0: float, l1: float) -> Alignment:
        start = (starts[0][0] - l0 * math.cos(h_start), starts[0][1] - l0 * math.sin(h_start))
        end = (ends[-1][0] + l1 * math.cos(h_end), ends[-1][1] + l1 * math.sin(h_end))
        return build("m62", frame.projection, start, pis, end, params.max_abs_curvature)

    core = with_approaches(0.0, 0.0).length
    rest = params.route_length - core
    if rest < 0.0:
        raise DesignError(f"the evaluation curves alone span {core:.0f} m > route_length")
    return with_approaches(rest / 2.0, rest / 2.0)

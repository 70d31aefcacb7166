"""A test of the SBFT CPS tool competition as the competition defines it: its road points
interpolated, checked and made into an ldmsim road (module docstring of
:mod:`sim.ecosystem.sbft`).

The facts (from the competition's public pipeline, written here from its description;
none of its code): the points are interpolated by an interpolating spline (scipy's
``splprep`` with ``s = 0``; degree 1 for two points, 2 for three, 3 otherwise) sampled
every metre of the points' polyline, at least 20 nodes, rounded to 3 decimals. The road
is 8 m wide, two 4 m lanes, right-hand traffic; the car drives the right lane from the
first point to the last. A test is valid with 2 to 500 points, a road that does not
cross itself, lies inside the square map, is longer than 20 m and turns no tighter than
a 47 m radius (the circle through each three consecutive nodes; with nodes 1 m apart
rounded to 1 mm that circle is noisy: a 50 m arc reads as 47 m, a 100 m one as 95 m).

Where the facts leave a choice, ldmsim's (one place):

- the nodes are at equal steps of the spline's parameter (``splprep``'s, the chord
  length), ``max(int(length), 20) + 1`` of them, the polyline's length in metres;
- "inside the map" is every node and both road edges within ``[0, map_size]``;
- "does not cross itself" is the centre line and both road edges each a simple line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

ROAD_WIDTH = 8.0  # [m] two lanes
LANE_WIDTH = 4.0  # [m]
MIN_POINTS, MAX_POINTS = 2, 500
MIN_NODES = 20
NODE_SPACING = 1.0  # [m]
ROUNDING = 3  # decimals of the nodes
MIN_LENGTH = 20.0  # [m] a road must be longer
MIN_RADIUS = 47.0  # [m] no turn tighter
MAX_COORDINATE = 1e6  # [m] a point farther from the origin is no road on a map (1e9: a typo)
RUN_OUT = 200.0  # [m] the straight lane beyond the road's end the camera sees (not driven)


@dataclass(frozen=True)
class Checked:
    """A test's road points checked: valid, or why not (the competition's message)."""

    points: list[tuple[float, float]]
    nodes: FloatArray  # (n, 2) interpolated road nodes [m] (empty where invalid)
    valid: bool
    message: str


def as_points(raw: Any) -> list[tuple[float, float]] | str:
    """The road points as ``(x, y)`` floats, or why they are not: a list of pairs of
    finite real numbers within ``MAX_COORDINATE`` (a point may carry more values, as the
    competition's ``(x, y, z, width)`` tuples: the first two are its position)."""
    if isinstance(raw, (str, bytes)) or not hasattr(raw, "__len__"):
        return f"road points must be a list of (x, y) pairs, got {type(raw).__name__}"
    out: list[tuple[float, float]] = []
    for i, p in enumerate(raw):
        if isinstance(p, (str, bytes)) or not hasattr(p, "__len__") or len(p) < 2:
            return f"road point {i} must be an (x, y) pair, got {p!r:.60}"
        try:
            x, y = (float(v) for v in (p[0], p[1]))
        except (TypeError, ValueError):
            return f"road point {i} = {p!r:.60}: x and y must be numbers"
        if isinstance(p[0], bool) or isinstance(p[1], bool):
            return f"road point {i} = {p!r:.60}: x and y must be numbers"
        if not (math.isfinite(x) and math.isfinite(y)):
            return f"road point {i} = ({x}, {y}): x and y must be finite"
        if max(abs(x), abs(y)) > MAX_COORDINATE:
            return f"road point {i} = ({x:g}, {y:g}): beyond {MAX_COORDINATE:g} m"
        out.append((x, y))
    return out


def interpolate(points: list[tuple[float, float]]) -> FloatArray:
    """The road nodes of ``points`` (module docstring): ``(n, 2)``."""
    from scipy.interpolate import splev, splprep

    xy = np.asarray(points, dtype=float)
    length = float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))
    n = max(int(length / NODE_SPACING), MIN_NODES)
    k = 1 if len(points) == 2 else 2 if len(points) == 3 else 3
    tck, _ = splprep([xy[:, 0], xy[:, 1]], s=0, k=k)
    u = np.linspace(0.0, 1.0, n + 1)
    x, y = splev(u, tck)
    return np.round(np.column_stack([x, y]), ROUNDING)


def edges(nodes: FloatArray, offset: float) -> tuple[FloatArray, FloatArray]:
    """The line ``offset`` [m] left of ``nodes`` (right: negative), by the nodes' normals."""
    d = np.gradient(nodes, axis=0)
    norm = np.hypot(d[:, 0], d[:, 1])
    norm[norm == 0.0] = 1.0
    nx, ny = -d[:, 1] / norm, d[:, 0] / norm
    return nodes[:, 0] + offset * nx, nodes[:, 1] + offset * ny


def min_radius(nodes: FloatArray) -> float:
    """The least radius [m] of the circles through each three consecutive nodes (inf on
    a straight road)."""
    a, b, c = nodes[:-2], nodes[1:-1], nodes[2:]
    ab = np.hypot(*(b - a).T)
    bc = np.hypot(*(c - b).T)
    ca = np.hypot(*(a - c).T)
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        r = ab * bc * ca / (2.0 * cross)
    r = r[np.isfinite(r)]
    return float(r.min()) if r.size else math.inf


def check(raw: Any, map_size: float) -> Checked:
    """A test's points checked as the competition checks them before it runs a test."""
    from shapely.geometry import LineString

    points = as_points(raw)
    if isinstance(points, str):
        return Checked([], np.zeros((0, 2)), False, points)

    def invalid(message: str, nodes: FloatArray | None = None) -> Checked:
        return Checked(points, np.zeros((0, 2)) if nodes is None else nodes, False, message)

    if not MIN_POINTS <= len(points) <= MAX_POINTS:
        return invalid(f"The road has {len(points)} points: {MIN_POINTS} to {MAX_POINTS}")
    xy = np.asarray(points)
    if np.any(np.hypot(*np.diff(xy, axis=0).T) < 1e-6):
        return invalid("Two consecutive road points are the same point")
    try:
        nodes = interpolate(points)
    except (ValueError, TypeError, ArithmeticError) as exc:  # scipy: points it cannot fit
        return invalid(f"The road points cannot be interpolated ({exc})")
    if not np.all(np.isfinite(nodes)):
        return invalid("The road points cannot be interpolated (non-finite nodes)")
    length = float(np.sum(np.hypot(*np.diff(nodes, axis=0).T)))
    if not length > MIN_LENGTH:
        return invalid(f"The road is {length:.1f} m long: it must be longer than "
                       f"{MIN_LENGTH:g} m", nodes)  # fmt: skip
    left = np.column_stack(edges(nodes, 0.5 * ROAD_WIDTH))
    right = np.column_stack(edges(nodes, -0.5 * ROAD_WIDTH))
    for line in (nodes, left, right):
        if np.any(line < 0.0) or np.any(line > map_size):
            return invalid(f"The road is not inside the {map_size:g} m map", nodes)
    for line in (nodes, left, right):
        if not LineString(line).is_simple:
            return invalid("The road self-intersects", nodes)
    radius = min_radius(nodes)
    if radius < MIN_RADIUS:
        return invalid(f"The road is too sharp: a turn of {radius:.1f} m radius (at least "
                       f"{MIN_RADIUS:g} m)", nodes)  # fmt: skip
    return Checked(points, nodes, True, "")


def run_out(nodes: FloatArray) -> FloatArray:
    """The road's centre line with a straight run-out of ``RUN_OUT`` metres past its end
    (the camera looks ahead; the lane goes on there)."""
    step = nodes[-1] - nodes[-2]
    step = step / max(float(np.hypot(*step)), 1e-9)
    tail = nodes[-1] + np.outer(np.arange(1.0, RUN_OUT + 1.0), step)
    return np.vstack([nodes, tail])


def right_lane(nodes: FloatArray) -> Any:
    """The right lane as a shapely polygon (with the run-out): the competition's lane."""
    import shapely

    line = run_out(nodes)
    right = np.column_stack(edges(line, -0.5 * ROAD_WIDTH))
    return shapely.Polygon(np.vstack([line, right[::-1]])).buffer(0)


def lanes(nodes: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The right lane's centre line (the ego's, 2 m right of the road's centre) with the
    run-out, and the left lane's centre line along it (the oncoming lane)."""
    line = run_out(nodes)
    ego = np.column_stack(edges(line, -0.5 * LANE_WIDTH))
    other = np.column_stack(edges(line, 0.5 * LANE_WIDTH))
    return ego, other


def road_length(nodes: FloatArray) -> float:
    """The length [m] of the road's centre line through its nodes."""
    return float(np.sum(np.hypot(*np.diff(nodes, axis=0).T)))

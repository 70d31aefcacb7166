"""Curvature-continuous (G2) paths as piecewise quintic Hermite polynomials ``y(x)``.

The ``g2`` path of the LDM planner (:mod:`planner.ldm`) is the graph ``y(x)`` of a piecewise
quintic in the vehicle frame (x forward, y left, as the lane polynomials): on each piece the
quintic that matches value, slope and second derivative at both ends, so ``y``, its heading
``atan(y')`` and its curvature ``y'' / (1 + y'^2)^1.5`` are continuous everywhere
(Hermite interpolation of order two; the lateral quintic of Werling et al., ICRA 2010,
piece by piece). Why quintics and not a G2 clothoid spline: a quintic Hermite piece is
closed-form (no iteration, no failure), its three end conditions are exactly the ones a
G2 join needs, and it is evaluated for all samples at once with numpy.

Domain: a graph cannot turn through 90 degrees; nor can the camera's cubic it follows.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Knot:
    """A point of the graph with its slope and second derivative."""

    x: float  # [m]
    y: float  # [m]
    slope: float  # [-] dy/dx
    second: float  # [1/m] d2y/dx2


def knot(x: float, y: float, heading: float, curvature: float) -> Knot:
    """The knot of a point with a heading [rad, from +x] and a curvature [1/m, left +]."""
    slope = float(np.tan(heading))
    return Knot(x, y, slope, curvature * (1.0 + slope * slope) ** 1.5)


def _coefficients(a: Knot, b: Knot) -> tuple[float, FloatArray]:
    """``h`` and the coefficients ``c0..c5`` of ``y(u)``, ``u = (x - a.x) / h`` in [0, 1]."""
    h = b.x - a.x
    c0, c1, c2 = a.y, h * a.slope, 0.5 * h * h * a.second
    p = b.y - (c0 + c1 + c2)
    v = h * b.slope - (c1 + 2.0 * c2)
    acc = h * h * b.second - 2.0 * c2
    c3 = 10.0 * p - 4.0 * v + 0.5 * acc
    c4 = -15.0 * p + 7.0 * v - acc
    c5 = 6.0 * p - 3.0 * v + 0.5 * acc
    return h, np.array([c0, c1, c2, c3, c4, c5])


def evaluate(a: Knot, b: Knot, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``y``, ``y'`` and ``y''`` of the quintic piece from ``a`` to ``b`` at ``x``.

    >>> a, b = Knot(0.0, 0.0, 0.0, 0.0), Knot(10.0, 1.0, 0.0, 0.0)
    >>> [round(float(v[0]), 12) for v in evaluate(a, b, np.array([5.0]))]
    [0.5, 0.1875, 0.0]
    """
    h, c = _coefficients(a, b)
    u = (np.asarray(x, float) - a.x) / h
    y = c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * c[5]))))
    dy = c[1] + u * (2.0 * c[2] + u * (3.0 * c[3] + u * (4.0 * c[4] + u * 5.0 * c[5])))
    d2y = 2.0 * c[2] + u * (6.0 * c[3] + u * (12.0 * c[4] + u * 20.0 * c[5]))
    return y, dy / h, d2y / (h * h)


def at(a: Knot, b: Knot, x: float) -> Knot:
    """The knot of the piece from ``a`` to ``b`` at ``x``."""
    y, dy, d2y = evaluate(a, b, np.array([x]))
    return Knot(x, float(y[0]), float(dy[0]), float(d2y[0]))


def sample(
    knots: list[Knot], spacing: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``x``, ``y``, heading [rad] and curvature [1/m] of the piecewise quintic every
    ``spacing`` metres of ``x`` from the first knot to the last (knots included)."""
    xs, ys, d1, d2 = [], [], [], []
    for i, (a, b) in enumerate(itertools.pairwise(knots)):
        n = max(1, int(np.ceil((b.x - a.x) / spacing)))
        x = np.linspace(a.x, b.x, n + 1)
        if i:
            x = x[1:]  # the join once
        y, dy, d2y = evaluate(a, b, x)
        xs.append(x)
        ys.append(y)
        d1.append(dy)
        d2.append(d2y)
    x, y, dy, d2y = (np.concatenate(v) for v in (xs, ys, d1, d2))
    return x, y, np.arctan(dy), d2y / (1.0 + dy * dy) ** 1.5

"""Euler curves (clothoids) sampled with numpy.

A clothoid is the curve whose curvature is linear in arc length::

    kappa(s) = kappa0 + dkappa * s
    theta(s) = theta0 + kappa0 * s + dkappa * s**2 / 2
    x(s) = x0 + integral_0^s cos(theta(t)) dt,   y(s) = y0 + integral_0^s sin(theta(t)) dt

Signs: heading counter-clockwise from the x axis, curvature positive to the left.
Lines (``kappa0 = dkappa = 0``) and circular arcs (``dkappa = 0``) are special cases.

Positions come from Gauss-Legendre quadrature of the heading between consecutive
samples. The heading is a quadratic polynomial, so eight nodes per interval are
exact to rounding for any interval whose heading change is below about one radian;
longer intervals are split before integrating.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)
_MAX_INTERVAL_TURN = 0.5  # [rad] heading change per quadrature interval


@dataclass(frozen=True)
class ClothoidSamples:
    """Aligned arrays along a clothoid: arc length, position, heading, curvature."""

    s: FloatArray  # [m]
    x: FloatArray  # [m]
    y: FloatArray  # [m]
    theta: FloatArray  # [rad]
    kappa: FloatArray  # [1/m]


def heading(theta0: float, kappa0: float, dkappa: float, s: ArrayLike) -> FloatArray:
    """Heading along the clothoid at arc lengths ``s``."""
    s_arr = np.asarray(s, dtype=float)
    return np.asarray(theta0 + s_arr * (kappa0 + 0.5 * dkappa * s_arr), dtype=float)


def sample(
    x0: float,
    y0: float,
    theta0: float,
    kappa0: float,
    dkappa: float,
    s: ArrayLike,
) -> ClothoidSamples:
    """Sample a clothoid at the arc lengths ``s`` (non-decreasing, ``s >= 0``).

    Parameters
    ----------
    x0, y0, theta0 : float
        Start pose [m, m, rad].
    kappa0, dkappa : float
        Start curvature [1/m] and its rate along the curve [1/m^2].
    s : array_like
        Non-decreasing arc lengths from the start [m].

    Returns
    -------
    ClothoidSamples
        Position, heading and curvature at each ``s``.

    Examples
    --------
    A quarter circle of radius 10 m turning left ends at (10, 10):

    >>> r = sample(0.0, 0.0, 0.0, 0.1, 0.0, [0.0, 5 * np.pi])
    >>> bool(np.allclose([r.x[-1], r.y[-1]], [10.0, 10.0]))
    True
    """
    s_arr = np.atleast_1d(np.asarray(s, dtype=float))
    if s_arr.size and (s_arr[0] < 0.0 or np.any(np.diff(s_arr) < 0.0)):
        raise ValueError("clothoid sample stations must be non-decreasing and >= 0")
    knots = np.concatenate(([0.0], s_arr))
    # Split long intervals so that the quadrature stays exact.
    kappa_max = max(abs(kappa0), abs(kappa0 + dkappa * float(knots[-1])))
    h = np.diff(knots)
    n_sub = np.maximum(1, np.ceil(h * kappa_max / _MAX_INTERVAL_TURN)).astype(int)
    if np.any(n_sub > 1):
        fine = np.concatenate(
            [[0.0]]
            + [
                np.linspace(a, b, n + 1)[1:]
                for a, b, n in zip(knots[:-1], knots[1:], n_sub, strict=True)
            ]
        )
        keep = np.cumsum(n_sub)  # index in `fine` of each requested sample
    else:
        fine = knots
        keep = np.arange(1, knots.size)
    a, b = fine[:-1], fine[1:]
    half = 0.5 * (b - a)
    t = (0.5 * (a + b))[:, None] + half[:, None] * _GL_NODES[None, :]
    th = heading(theta0, kappa0, dkappa, t)
    dx = half * (np.cos(th) @ _GL_WEIGHTS)
    dy = half * (np.sin(th) @ _GL_WEIGHTS)
    x = x0 + np.concatenate(([0.0], np.cumsum(dx)))[keep]
    y = y0 + np.concatenate(([0.0], np.cumsum(dy)))[keep]
    return ClothoidSamples(
        s=s_arr,
        x=x,
        y=y,
        theta=heading(theta0, kappa0, dkappa, s_arr),
        kappa=kappa0 + dkappa * s_arr,
    )


def end_pose(
    x0: float, y0: float, theta0: float, kappa0: float, dkappa: float, length: float
) -> tuple[float, float, float]:
    """Pose ``(x, y, theta)`` at the end of a clothoid of the given length."""
    r = sample(x0, y0, theta0, kappa0, dkappa, [length])
    return float(r.x[0]), float(r.y[0]), float(r.theta[0])

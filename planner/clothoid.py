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

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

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


def end_poses(par: ArrayLike) -> FloatArray:
    """End poses of many clothoids at once: ``par[j] = (x0, y0, theta0, kappa0, dkappa,
    length)`` gives row ``j`` of an ``(m, 3)`` array ``(x, y, theta)``.

    The same quadrature as :func:`end_pose` (intervals split to at most 0.5 rad of turn),
    summed in one pass over all the intervals instead of one call per clothoid.

    >>> quarter = (0.0, 0.0, 0.0, 0.1, 0.0, 5 * np.pi)
    >>> bool(np.allclose(end_poses([quarter])[0], end_pose(*quarter)))
    True
    """
    p = np.asarray(par, dtype=float).reshape(-1, 6)
    if p.shape[0] == 0:
        return np.empty((0, 3))
    x0, y0, th0, k0, dk, length = p.T
    turn = np.maximum(np.abs(k0), np.abs(k0 + dk * length)) * length
    n_sub = np.maximum(1, np.ceil(turn / _MAX_INTERVAL_TURN)).astype(np.intp)
    owner = np.repeat(np.arange(p.shape[0]), n_sub)
    first = np.concatenate(([0], np.cumsum(n_sub)[:-1]))
    h = (length / n_sub)[owner]
    a = (np.arange(owner.size) - first[owner]) * h
    t = (a + 0.5 * h)[:, None] + (0.5 * h)[:, None] * _GL_NODES[None, :]
    th = th0[owner, None] + t * (k0[owner, None] + 0.5 * dk[owner, None] * t)
    dx = np.add.reduceat(0.5 * h * (np.cos(th) @ _GL_WEIGHTS), first)
    dy = np.add.reduceat(0.5 * h * (np.sin(th) @ _GL_WEIGHTS), first)
    return np.column_stack((x0 + dx, y0 + dy, th0 + length * (k0 + 0.5 * dk * length)))


# -- G1 Hermite fits (pyclothoids) and chains of clothoids ---------------------------------


class Segment(NamedTuple):
    """One clothoid by its start pose, start curvature, curvature rate and length."""

    x0: float  # [m]
    y0: float  # [m]
    theta0: float  # [rad]
    kappa0: float  # [1/m]
    dkappa: float  # [1/m^2]
    length: float  # [m]

    def end_pose(self) -> tuple[float, float, float]:
        """``(x, y, theta)`` at the end, integrated with numpy (not the C++ library)."""
        return end_pose(self.x0, self.y0, self.theta0, self.kappa0, self.dkappa, self.length)


@dataclass(frozen=True)
class FitFailure:
    """A G1 fit that could not be made; ``reason`` says why."""

    reason: str


_G1_TOLERANCE = 1e-10


class G1Fitter:
    """G1 Hermite interpolation: the clothoid from one pose to another (pyclothoids).

    The Clothoids C++ library solves the problem (``build_G1``); this class only guards it:
    coincident points, and solutions that loop or turn too sharply for a road path
    (length beyond ``max_stretch`` times the chord, or ``|curvature| > max_curvature``)
    come back as a :class:`FitFailure`, never as an exception.
    """

    def __init__(self, max_curvature: float = 0.2, max_stretch: float = 1.5) -> None:
        from pyclothoids._clothoids_cpp import ClothoidCurve

        self._curve = ClothoidCurve()
        self.max_curvature = max_curvature  # [1/m]
        self.max_stretch = max_stretch  # [-]

    def fit(
        self, x0: float, y0: float, theta0: float, x1: float, y1: float, theta1: float
    ) -> Segment | FitFailure:
        """The clothoid from ``(x0, y0, theta0)`` to ``(x1, y1, theta1)``."""
        out = self._solve(x0, y0, theta0, x1, y1, theta1)
        if isinstance(out, str):
            return FitFailure(out)
        return Segment(x0, y0, theta0, *out)

    def _solve(
        self, x0: float, y0: float, theta0: float, x1: float, y1: float, theta1: float
    ) -> tuple[float, float, float] | str:
        """``(kappa0, dkappa, length)`` of the guarded G1 fit, or why there is none."""
        chord = math.hypot(x1 - x0, y1 - y0)
        if not chord > 1e-6:
            return f"coincident points ({chord:.2e} m apart)"
        c = self._curve
        try:
            c.build_G1(x0, y0, theta0, x1, y1, theta1, _G1_TOLERANCE)
        except RuntimeError as exc:
            return f"no G1 clothoid: {str(exc).splitlines()[-1].strip()}"
        k0, dk, length = c.KappaStart(), c.dk(), c.length()
        if not (length > 0.0 and math.isfinite(k0) and math.isfinite(dk)):
            return "no finite G1 clothoid"
        if length > self.max_stretch * chord:
            return (
                f"headings impossible for a road path: clothoid {length:.1f} m for a "
                f"{chord:.1f} m chord"
            )
        k_max = max(abs(k0), abs(k0 + dk * length))
        if k_max > self.max_curvature:
            return f"|curvature| {k_max:.3f} 1/m beyond {self.max_curvature} 1/m"
        return k0, dk, length

    def fit_chain(
        self,
        x0: float,
        y0: float,
        theta0: float,
        xs: Sequence[float],
        ys: Sequence[float],
        headings: Sequence[float],
    ) -> list[Segment] | FitFailure:
        """G1 clothoids from the start pose through the poses ``(xs[i], ys[i], headings[i])``.

        The first segment that cannot be fitted ends the chain: its failure comes back,
        naming the segment (1 = start to first pose).
        """
        rows = self.chain_rows(x0, y0, theta0, xs, ys, headings)
        if isinstance(rows, FitFailure):
            return rows
        return [Segment(*row) for row in rows.tolist()]

    def chain_rows(
        self,
        x0: float,
        y0: float,
        theta0: float,
        xs: Sequence[float],
        ys: Sequence[float],
        headings: Sequence[float],
    ) -> np.ndarray | FitFailure:
        """:meth:`fit_chain` as one ``(n, 6)`` array of its segments' fields (the sampler's
        input, :func:`sample_chain`; no segment objects made: a replan makes three)."""
        flat: list[float] = []
        for i, (x1, y1, h1) in enumerate(zip(xs, ys, headings, strict=True)):
            out = self._solve(x0, y0, theta0, x1, y1, h1)
            if isinstance(out, str):
                return FitFailure(f"segment {i + 1}: {out}")
            flat += (x0, y0, theta0, *out)
            x0, y0, theta0 = x1, y1, h1
        return np.array(flat, dtype=float).reshape(-1, 6)


def sample_chain(segments: list[Segment], spacing: float) -> ClothoidSamples:
    """Sample consecutive clothoids at about ``spacing`` metres, joins included once.

    Each segment is integrated from its own start point (compiled kernel
    :func:`planner.kernels.sample_chain`), so a join is as exact as the fit that made it.
    """
    from planner.kernels import sample_chain as kernel

    out = kernel(np.array(segments, dtype=float), spacing)
    return ClothoidSamples(s=out[0], x=out[1], y=out[2], theta=out[3], kappa=out[4])

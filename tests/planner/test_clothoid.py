"""Clothoid sampling against closed forms: circles and Fresnel integrals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import fresnel

from planner import clothoid


def test_line_moves_along_its_heading() -> None:
    r = clothoid.sample(1.0, 2.0, math.radians(30.0), 0.0, 0.0, [0.0, 10.0])
    assert r.x[-1] == pytest.approx(1.0 + 10.0 * math.cos(math.radians(30.0)), abs=1e-12)
    assert r.y[-1] == pytest.approx(2.0 + 5.0, abs=1e-12)


@pytest.mark.parametrize("radius", [10.0, 250.0, 2000.0])
def test_arc_stays_on_its_circle(radius: float) -> None:
    s = np.linspace(0.0, 1.5 * math.pi * radius, 777)
    r = clothoid.sample(0.0, 0.0, 0.0, 1.0 / radius, 0.0, s)
    # Centre of a left-turning circle from (0, 0) heading +x is (0, R).
    assert np.abs(np.hypot(r.x, r.y - radius) - radius).max() < 1e-9 * radius
    np.testing.assert_allclose(r.kappa, 1.0 / radius)


def test_spiral_matches_fresnel_integrals() -> None:
    dk = 1.0 / (300.0 * 100.0)  # R = 300 m reached after 100 m
    s = np.linspace(0.0, 100.0, 11)
    r = clothoid.sample(0.0, 0.0, 0.0, 0.0, dk, s)
    fs, fc = fresnel(s * math.sqrt(dk / math.pi))
    scale = math.sqrt(math.pi / dk)
    np.testing.assert_allclose(r.x, scale * fc, atol=1e-9)
    np.testing.assert_allclose(r.y, scale * fs, atol=1e-9)
    np.testing.assert_allclose(r.theta, 0.5 * dk * s**2, atol=1e-15)


def test_long_interval_is_split_and_stays_exact() -> None:
    # One sample 3 turns around a circle: the quadrature must subdivide.
    radius = 20.0
    r = clothoid.sample(0.0, 0.0, 0.0, 1.0 / radius, 0.0, [6.0 * math.pi * radius])
    assert r.x[0] == pytest.approx(0.0, abs=1e-9)
    assert r.y[0] == pytest.approx(0.0, abs=1e-9)


def test_decreasing_stations_are_rejected() -> None:
    with pytest.raises(ValueError, match="non-decreasing"):
        clothoid.sample(0.0, 0.0, 0.0, 0.0, 0.0, [2.0, 1.0])


def test_end_poses_of_many_are_each_ones_and_fresnels() -> None:
    """The batched end poses (alignment validation) are the one-at-a-time ones to 1e-9 m
    (lines, arcs, spirals, several turns, a reversing curvature), and a spiral's is the
    Fresnel integrals'."""
    rng = np.random.default_rng(3)
    m = 200
    par = np.column_stack([
        rng.normal(0.0, 1e3, m), rng.normal(0.0, 1e3, m), rng.uniform(-math.pi, math.pi, m),
        rng.choice([0.0, 1.0], m) * rng.uniform(-0.1, 0.1, m),
        rng.choice([0.0, 1.0], m) * rng.uniform(-1e-3, 1e-3, m), rng.uniform(0.01, 400.0, m),
    ])  # fmt: skip
    got = clothoid.end_poses(par)
    want = np.array([clothoid.end_pose(*row) for row in par])
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-9)
    dk = 1.0 / (300.0 * 100.0)
    fs, fc = fresnel(100.0 * math.sqrt(dk / math.pi))
    scale = math.sqrt(math.pi / dk)
    np.testing.assert_allclose(
        clothoid.end_poses([(0.0, 0.0, 0.0, 0.0, dk, 100.0)])[0],
        [scale * fc, scale * fs, 0.5 * dk * 100.0**2], atol=1e-9,
    )  # fmt: skip
    assert clothoid.end_poses(np.empty((0, 6))).shape == (0, 3)

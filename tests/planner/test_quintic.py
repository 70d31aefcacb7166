"""The g2 path's piecewise quintic (planner.kernels.quintic_rows_py, the one
implementation): end conditions, joins, known answers."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.kernels import quintic_rows, quintic_rows_py

VALUE = st.floats(-3.0, 3.0)
SLOPE = st.floats(-0.5, 0.5)
SECOND = st.floats(-0.02, 0.02)


def _curvature(slope: float, second: float) -> float:
    return second / (1.0 + slope * slope) ** 1.5


@settings(max_examples=80, deadline=None, derandomize=True)
@given(VALUE, SLOPE, SECOND, st.floats(2.0, 150.0), VALUE, SLOPE, SECOND)
def test_a_piece_matches_value_slope_and_second_derivative_at_both_ends(
    y0, m0, c0, h, y1, m1, c1
) -> None:  # type: ignore[no-untyped-def]
    knots = np.array([[5.0, y0, m0, c0], [5.0 + h, y1, m1, c1]])
    rows = quintic_rows_py(knots, 1.0, 0.0, 0.0, 0.0)  # in the frame itself
    assert rows[1, 0] == 5.0 and rows[1, -1] == 5.0 + h
    np.testing.assert_allclose(rows[2, [0, -1]], [y0, y1], atol=1e-9)
    np.testing.assert_allclose(rows[3, [0, -1]], [math.atan(m0), math.atan(m1)], atol=1e-9)
    expected = [_curvature(m0, c0), _curvature(m1, c1)]
    np.testing.assert_allclose(rows[4, [0, -1]], expected, atol=1e-9)
    compiled = quintic_rows(knots, 1.0, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(compiled, rows, rtol=1e-14, atol=1e-14)


def test_samples_join_pieces_once_and_keep_curvature_continuous() -> None:
    knots = np.array([[0.0, 0.0, 0.0, 0.0], [10.0, 0.3, 0.02, 1e-3], [40.0, 0.5, -0.01, -2e-3]])
    rows = quintic_rows_py(knots, 1.0, 0.0, 0.0, 0.0)
    x, y, kappa = rows[1], rows[2], rows[4]
    assert x[0] == 0.0 and x[-1] == 40.0 and np.all(np.diff(x) > 0)
    assert np.sum(np.isclose(x, 10.0)) == 1 and x.size == 41
    i = int(np.flatnonzero(np.isclose(x, 10.0))[0])
    assert abs(y[i] - 0.3) < 1e-12
    assert abs(kappa[i] - _curvature(0.02, 1e-3)) < 1e-12
    # no jump at the join: 1 mm either side the curvature moves by its rate (at most
    # 0.012 1/m^2 here) times 1 mm, within 2e-5 1/m
    fine = quintic_rows_py(knots, 0.001, 0.0, 0.0, 0.0)
    j = int(np.flatnonzero(np.isclose(fine[1], 10.0, atol=1e-9))[0])
    assert abs(fine[4, j - 1] - fine[4, j]) < 2e-5 and abs(fine[4, j + 1] - fine[4, j]) < 2e-5
    # arc length along the chords
    np.testing.assert_allclose(np.diff(rows[0]), np.hypot(np.diff(x), np.diff(y)), rtol=1e-14)


def test_a_straight_lane_change_is_the_minimum_jerk_profile() -> None:
    """From rest to rest over 10 m by 1 m: y = 10 u^3 - 15 u^4 + 6 u^5."""
    rows = quintic_rows_py(np.array([[0.0, 0.0, 0.0, 0.0], [10.0, 1.0, 0.0, 0.0]]), 1.0, 0, 0, 0)
    u = rows[1] / 10.0
    np.testing.assert_allclose(u, np.linspace(0.0, 1.0, 11), atol=1e-15)
    np.testing.assert_allclose(rows[2], 10 * u**3 - 15 * u**4 + 6 * u**5, atol=1e-12)


def test_placed_in_the_world_by_the_frame() -> None:
    """The same quintic placed at (3, 4) heading north: x and y swap, the heading turns."""
    knots = np.array([[0.0, 0.0, 0.0, 0.0], [10.0, 1.0, 0.0, 0.0]])
    local = quintic_rows_py(knots, 1.0, 0.0, 0.0, 0.0)
    world = quintic_rows_py(knots, 1.0, 3.0, 4.0, math.pi / 2.0)
    np.testing.assert_allclose(world[1], 3.0 - local[2], atol=1e-12)
    np.testing.assert_allclose(world[2], 4.0 + local[1], atol=1e-12)
    np.testing.assert_allclose(world[3], local[3] + math.pi / 2.0, atol=1e-12)
    np.testing.assert_allclose(world[4], local[4], atol=1e-15)

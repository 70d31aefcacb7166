"""Quintic Hermite pieces: end conditions, joins, known answers."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import quintic

VALUE = st.floats(-3.0, 3.0)
SLOPE = st.floats(-0.5, 0.5)
SECOND = st.floats(-0.02, 0.02)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(VALUE, SLOPE, SECOND, st.floats(2.0, 150.0), VALUE, SLOPE, SECOND)
def test_a_piece_matches_value_slope_and_second_derivative_at_both_ends(
    y0, m0, c0, h, y1, m1, c1
) -> None:  # type: ignore[no-untyped-def]
    a, b = quintic.Knot(5.0, y0, m0, c0), quintic.Knot(5.0 + h, y1, m1, c1)
    y, dy, d2y = quintic.evaluate(a, b, np.array([a.x, b.x]))
    np.testing.assert_allclose(y, [y0, y1], atol=1e-9)
    np.testing.assert_allclose(dy, [m0, m1], atol=1e-9)
    np.testing.assert_allclose(d2y, [c0, c1], atol=1e-9)


def test_samples_join_pieces_once_and_keep_curvature_continuous() -> None:
    knots = [
        quintic.knot(0.0, 0.0, 0.0, 0.0),
        quintic.knot(10.0, 0.3, 0.02, 1e-3),
        quintic.knot(40.0, 0.5, -0.01, -2e-3),
    ]
    x, y, _, kappa = quintic.sample(knots, 1.0)
    assert x[0] == 0.0 and x[-1] == 40.0 and np.all(np.diff(x) > 0)
    assert np.sum(np.isclose(x, 10.0)) == 1
    i = int(np.flatnonzero(np.isclose(x, 10.0))[0])
    assert abs(y[i] - 0.3) < 1e-12
    assert abs(kappa[i] - 1e-3) < 1e-12
    # both pieces agree at the join: value, slope and second derivative
    left = quintic.evaluate(knots[0], knots[1], np.array([10.0]))
    right = quintic.evaluate(knots[1], knots[2], np.array([10.0]))
    np.testing.assert_allclose(np.ravel(left), np.ravel(right), atol=1e-12)


def test_a_straight_lane_change_is_the_minimum_jerk_profile() -> None:
    """From rest to rest over 10 m by 1 m: y = 10 u^3 - 15 u^4 + 6 u^5."""
    a, b = quintic.Knot(0.0, 0.0, 0.0, 0.0), quintic.Knot(10.0, 1.0, 0.0, 0.0)
    u = np.linspace(0.0, 1.0, 11)
    y, _, _ = quintic.evaluate(a, b, 10.0 * u)
    np.testing.assert_allclose(y, 10 * u**3 - 15 * u**4 + 6 * u**5, atol=1e-12)

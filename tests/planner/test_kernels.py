"""The compiled kernels against their plain-Python twins and the numpy clothoid sampler."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import clothoid
from planner.kernels import lane_nodes, lane_nodes_py, sample_chain, sample_chain_py

SEGMENT = st.tuples(
    st.floats(-0.02, 0.02),  # kappa0 [1/m]
    st.floats(-1e-4, 1e-4),  # dkappa [1/m^2]
    st.floats(1.0, 150.0),  # length [m]
)


def _chain(x0: float, y0: float, th0: float, segs: list[tuple[float, float, float]]) -> np.ndarray:
    """Segment rows end to end (each starts where the previous ends)."""
    rows = []
    for k0, dk, length in segs:
        rows.append((x0, y0, th0, k0, dk, length))
        x0, y0, th0 = clothoid.end_pose(x0, y0, th0, k0, dk, length)
    return np.array(rows, dtype=float)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    st.floats(-1e3, 1e3),
    st.floats(-1e3, 1e3),
    st.floats(-math.pi, math.pi),
    st.lists(SEGMENT, min_size=1, max_size=4),
    st.sampled_from([0.5, 1.0, 2.5]),
)
def test_sample_chain_compiled_equals_python_and_numpy(x0, y0, th0, segs, spacing) -> None:  # type: ignore[no-untyped-def]
    par = _chain(x0, y0, th0, segs)
    fast, slow = sample_chain(par, spacing), sample_chain_py(par, spacing)
    np.testing.assert_allclose(fast, slow, rtol=0.0, atol=1e-9)
    # each segment's samples lie on the numpy sampler's clothoid (exact quadrature)
    s_base = 0.0
    for row in par:
        on = (fast[0] >= s_base - 1e-9) & (fast[0] <= s_base + row[5] + 1e-9)
        ref = clothoid.sample(*row[:5], np.maximum(fast[0][on] - s_base, 0.0))
        np.testing.assert_allclose(fast[1][on], ref.x, atol=1e-6)
        np.testing.assert_allclose(fast[2][on], ref.y, atol=1e-6)
        s_base += row[5]
    assert math.isclose(fast[0][-1], float(np.sum(par[:, 5])), rel_tol=1e-12)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    st.floats(-2.0, 2.0),
    st.floats(-0.05, 0.05),
    st.floats(-2e-3, 2e-3),
    st.floats(-5e-6, 5e-6),
    st.floats(0.0, 5.0),
)
def test_lane_nodes_compiled_equals_python(c0, c1, c2, c3, ox) -> None:  # type: ignore[no-untyped-def]
    c = np.array([c0, c1, c2, c3])
    oy = float(c0 + ox * (c1 + ox * (c2 + ox * c3)))
    d = np.array([10.0, 39.0, 137.0])
    fast, slow = lane_nodes(c, ox, oy, d), lane_nodes_py(c, ox, oy, d)
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)
    # the nodes are at the asked straight-line distances from the origin
    np.testing.assert_allclose(np.hypot(fast[0] - ox, fast[1] - oy), d, atol=1e-8)

"""The compiled kernels against their plain-Python twins and the numpy clothoid sampler."""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import pytest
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


# Every other *_py twin against its compiled kernel. numba may round a transcendental in
# the last bit differently from CPython's libm, so "the same" is 1e-12 (relative) here;
# the loop's record is compared bit for bit elsewhere (tests/sim/run/test_fast.py).
CUBIC = st.tuples(
    st.floats(-2.0, 2.0), st.floats(-0.05, 0.05), st.floats(-2e-3, 2e-3), st.floats(-5e-6, 5e-6)
)
POSE = st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-math.pi, math.pi))


def _close(a: object, b: object) -> None:
    np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float),
                               rtol=1e-12, atol=1e-9)  # fmt: skip


@settings(max_examples=50, deadline=None, derandomize=True)
@given(CUBIC, st.floats(20.0, 150.0), st.sampled_from([0.5, 1.0, 2.0]), POSE)
def test_midlane_rows_compiled_equals_python(c, view, spacing, pose) -> None:  # type: ignore[no-untyped-def]
    from planner.kernels import midlane_rows, midlane_rows_py

    c = np.array(c)
    slow = midlane_rows_py(c, view, spacing, *pose)
    _close(midlane_rows(c, view, spacing, *pose), slow)
    assert slow[0, -1] >= view - spacing  # reaches the view range


@settings(max_examples=50, deadline=None, derandomize=True)
@given(
    CUBIC,
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.floats(-0.3, 0.3),
    st.floats(0.0, 60.0),
    POSE,
)
def test_g2_rows_compiled_equals_python(c, delta, y0, reach, pose) -> None:  # type: ignore[no-untyped-def]
    from planner.kernels import g2_rows, g2_rows_py

    mid = np.array(c)
    gx = np.array([10.0, 39.0, 137.0])
    gy = mid[0] + gx * (mid[1] + gx * (mid[2] + gx * mid[3]))
    gh = np.arctan(mid[1] + gx * (2.0 * mid[2] + 3.0 * mid[3] * gx))
    args = (gx, gy, gh, np.array(delta), mid, np.array([0.0, y0, 0.0, 0.0]), reach, 1.0, *pose)
    code_fast, fast = g2_rows(*args)
    code_slow, slow = g2_rows_py(*args)
    assert code_fast == code_slow
    _close(fast, slow)
    if code_slow == 0:
        assert np.all(np.abs(slow[4]) < 0.5)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(
    st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
    st.floats(2.5, 4.5),
    st.floats(0.0, 1.0),
    CUBIC,
)
def test_lane_bound_compiled_equals_python_and_stays_in_the_lane(raw, width, room, c) -> None:  # type: ignore[no-untyped-def]
    from planner.kernels import lane_bound, lane_bound_py

    mid = np.array(c)
    shift = np.array([0.5 * width, 0.0, 0.0, 0.0])
    left, right = mid + shift, mid - shift
    gx = np.array([10.0, 39.0, 137.0])
    gy = mid[0] + gx * (mid[1] + gx * (mid[2] + gx * mid[3]))
    gh = np.arctan(mid[1] + gx * (2.0 * mid[2] + 3.0 * mid[3] * gx))
    raw = np.array(raw)
    slow = lane_bound_py(raw, left, right, gx, gy, gh, room)
    _close(lane_bound(raw, left, right, gx, gy, gh, room), slow)
    # offsets across the lane (along the node's normal): within half the lane less room
    limit = np.maximum((0.5 * width) * np.cos(gh) - room, 0.0)
    assert np.all(np.abs(slow) <= limit + 1e-9)
    inside = np.abs(raw) <= limit - 1e-9
    np.testing.assert_array_equal(slow[inside], raw[inside])  # untouched where inside


def _wiggly(n: int, amp: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    x = np.linspace(0.0, 0.5 * n, n)
    return x, amp * np.sin(x / (5.0 + seed))


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    st.integers(20, 400),
    st.floats(0.0, 3.0),
    st.integers(0, 9),
    st.floats(-20.0, 220.0),
    st.floats(-5.0, 5.0),
    st.integers(-5, 500),
)
def test_locate_compiled_equals_python(n, amp, seed, qx, qy, hint) -> None:  # type: ignore[no-untyped-def]
    from planner.kernels import locate, locate_py

    px, py = _wiggly(n, amp, seed)
    m1, i1 = np.zeros(5), np.zeros(1, dtype=np.int64)
    m2, i2 = np.zeros(5), np.zeros(1, dtype=np.int64)
    fast, slow = locate(px, py, qx, qy, hint, m1, i1), locate_py(px, py, qx, qy, hint, m2, i2)
    assert fast[0] == slow[0]
    _close(fast[1:], slow[1:])
    np.testing.assert_array_equal(i1, i2)
    assert 0.0 <= slow[1] <= 1.0
    # the same query again: the memo's answer
    assert locate_py(px, py, qx, qy, 0, m2, i2) == slow


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    st.integers(20, 400),
    st.floats(0.0, 3.0),
    st.integers(0, 9),
    st.floats(0.0, 150.0),
    st.floats(-2.0, 2.0),
    st.floats(0.5, 40.0),
)
def test_point_at_distance_compiled_equals_python(n, amp, seed, qx, qy, dist) -> None:  # type: ignore[no-untyped-def]
    from planner.kernels import locate_py, point_at_distance, point_at_distance_py

    px, py = _wiggly(n, amp, seed)
    spacing = float(np.mean(np.hypot(np.diff(px), np.diff(py))))
    start, _, _ = locate_py(px, py, qx, qy, 0, np.zeros(5), np.zeros(1, dtype=np.int64))
    slow = point_at_distance_py(px, py, spacing, qx, qy, start, dist)
    _close(point_at_distance(px, py, spacing, qx, qy, start, dist), slow)
    reached = math.hypot(slow[0] - qx, slow[1] - qy)
    if reached < dist - 1e-6:  # short only past the end, where the line is extended
        assert slow[0] >= px[-1] - 1e-9 or math.isclose(reached, dist, rel_tol=1e-9)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    st.integers(20, 400),
    st.floats(0.0, 3.0),
    st.integers(0, 9),
    st.floats(0.0, 150.0),
    st.floats(-2.0, 2.0),
    st.floats(-math.pi, math.pi),
)
def test_origin_on_path_is_the_point_abreast_in_the_car_frame(n, amp, seed, qx, qy, yaw) -> None:  # type: ignore[no-untyped-def]
    """The planner's origin: the path point the search finds, interpolated on its segment,
    in the car's frame (to_frame of it), the same compiled and interpreted."""
    from planner.kernels import locate_py, origin_on_path, origin_on_path_py
    from planner.types import PlannedPath, to_frame

    px, py = _wiggly(n, amp, seed)
    path = PlannedPath.from_points(px, py, np.zeros(n), np.linspace(-0.01, 0.01, n))
    i, t, _ = locate_py(px, py, qx, qy, 0, np.zeros(5), np.zeros(1, dtype=np.int64))
    want_x = px[i] + t * (px[i + 1] - px[i])
    want_y = py[i] + t * (py[i + 1] - py[i])
    slow = origin_on_path_py(path.rows, qx, qy, yaw, 0, np.zeros(5), np.zeros(1, dtype=np.int64))
    fast = origin_on_path(path.rows, qx, qy, yaw, 0, np.zeros(5), np.zeros(1, dtype=np.int64))
    assert fast == slow
    assert slow[:2] == to_frame(qx, qy, yaw, want_x, want_y)
    assert slow[4] == t
    kappa = path.curvature[i] + t * (path.curvature[i + 1] - path.curvature[i])
    assert slow[5] == pytest.approx(kappa, rel=1e-12, abs=1e-15)


@functools.cache
def _compiled_remainder() -> Any:
    import numba

    from planner.kernels import remainder

    return numba.njit(cache=False)(remainder)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    st.one_of(
        st.floats(allow_nan=False, allow_infinity=False),
        st.floats(-50.0, 50.0),
        st.integers(-40, 40).map(lambda n: n * math.pi),  # half-way cases of 2 pi and near
    ),
    st.sampled_from([2.0 * math.pi, 1.0, 0.75, 3.0]),
)
def test_remainder_is_pythons(x: float, y: float) -> None:
    """The compiled kernels' remainder is math.remainder to the bit, sign of zero included,
    compiled and interpreted."""
    from planner.kernels import remainder

    want = math.remainder(x, y)
    for got in (remainder(x, y), _compiled_remainder()(x, y)):
        assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want), (x, y)

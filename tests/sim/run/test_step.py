"""The step rules both loop paths share (sim/run/step.py): the road check, the record."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.run.step import (
    BACK_TOLERANCE,
    LEFT_LANE,
    LEFT_ROAD,
    RUNNING,
    STOP,
    WRONG_WAY,
    Record,
    lane_at,
    road_check,
)

HALF, BODY = 1.75, 0.9  # [m] a 3.5 m lane, a 1.8 m body: wholly out beyond 2.65 m


def check(s: float, d: float, left_edge: bool = False, right_edge: bool = True) -> int:
    return road_check(s, d, 500.0, HALF, BODY, left_edge, right_edge, 100.0)


def test_road_check_known_answers() -> None:
    assert check(100.0, 0.0) == RUNNING
    assert check(100.0, 2.65) == RUNNING  # the body's side on the centre line: still in
    assert check(100.0, 2.66) == LEFT_LANE  # wholly in the oncoming lane
    assert check(100.0, 2.66, left_edge=True) == LEFT_ROAD  # a one-way road: off it
    assert check(100.0, -2.66) == LEFT_ROAD  # wholly beyond the road's edge
    assert check(100.0, -2.66, right_edge=False) == LEFT_LANE  # in the lane on its right
    assert check(100.0 - BACK_TOLERANCE, 0.0) == RUNNING  # a check 1 m back: jitter
    assert check(98.9, 0.0) == WRONG_WAY  # it drives back along its route
    assert check(500.0, 0.0) == STOP  # at the stop station
    assert check(600.0, 20.0) == STOP  # the stop wins


@given(s=st.floats(-1e4, 1e5), d=st.floats(-100.0, 100.0), prev=st.floats(-1e4, 1e5))
def test_road_check_is_the_stop_then_the_way_then_the_lane(s: float, d: float, prev: float) -> None:
    code = road_check(s, d, 1000.0, HALF, BODY, False, True, prev)
    out = abs(d) > HALF + BODY
    expected = (
        STOP if s >= 1000.0
        else WRONG_WAY if s < prev - BACK_TOLERANCE
        else (LEFT_LANE if d > 0 else LEFT_ROAD) if out
        else RUNNING
    )  # fmt: skip
    assert code == expected


def test_the_lane_is_looked_up_at_the_nearest_station() -> None:
    lane = np.array([[1.5, 1.6, 2.0, 3.0], [1.0, 1.0, 0.0, 0.0]])
    assert lane_at(0.0, 1.0, lane) == (1.5, True)
    assert lane_at(-5.0, 1.0, lane) == (1.5, True)  # before the start: the first station's
    assert lane_at(1.4, 1.0, lane) == (1.6, True)
    assert lane_at(1.6, 1.0, lane) == (2.0, False)  # a lane beyond the right border
    assert lane_at(99.0, 1.0, lane) == (3.0, False)  # past the end: the last station's


def test_record_grows_by_doubling_and_keeps_its_rows() -> None:
    rec = Record(5, 4)
    rec.X[:4] = np.arange(20.0).reshape(4, 5)
    rec.seg[:4] = [1, 2, 3, 4]
    rec.reserve(5)
    assert rec.size == 8  # doubled, not 5
    assert rec.X.shape == (8, 5)
    np.testing.assert_array_equal(rec.X[:4], np.arange(20.0).reshape(4, 5))
    np.testing.assert_array_equal(rec.seg[:4], [1, 2, 3, 4])
    rec.reserve(3)  # already room: nothing moves
    assert rec.size == 8
    rec.reserve(100)
    assert rec.size == 100 and rec.new.dtype == bool


@pytest.mark.parametrize("n_state", [5, 7])
def test_record_layout_follows_the_model(n_state: int) -> None:
    assert Record(n_state, 10).X.shape == (10, n_state)


@given(
    xp=st.lists(st.floats(-1e4, 1e4), min_size=1, max_size=30, unique=True).map(sorted),
    fp=st.lists(st.floats(-1e3, 1e3), min_size=30, max_size=30),
    x=st.one_of(st.floats(-2e4, 2e4), st.just(float("nan"))),
    at_node=st.booleans(),
)
def test_interp_is_numpys_to_the_bit(
    xp: list[float], fp: list[float], x: float, at_node: bool
) -> None:
    from sim.run.step import interp

    a, b = np.array(xp), np.array(fp[: len(xp)])
    if at_node:
        x = xp[len(xp) // 2]
    want = float(np.interp(x, a, b))
    got = interp(x, a, b)
    assert got == want or (np.isnan(got) and np.isnan(want))


def test_interp_compiled_is_numpys_to_the_bit() -> None:
    """The kernel's (LLVM's) arithmetic, not only the Python one."""
    import numba

    from sim.run.step import interp

    compiled = numba.njit(lambda x, xp, fp: interp(x, xp, fp))
    rng = np.random.default_rng(5)
    xp = np.cumsum(rng.uniform(0.1, 3.0, 500))
    fp = rng.uniform(5.0, 30.0, 500)
    for x in np.concatenate([rng.uniform(-10.0, xp[-1] + 10.0, 2000), xp[::7]]):
        assert compiled(x, xp, fp) == np.interp(x, xp, fp)


@given(
    xp=st.lists(st.floats(-1e4, 1e4), min_size=1, max_size=30, unique=True).map(sorted),
    fa=st.lists(st.floats(-1e3, 1e3), min_size=30, max_size=30),
    fb=st.lists(st.floats(-1e3, 1e3), min_size=30, max_size=30),
    x=st.one_of(st.floats(-2e4, 2e4), st.just(float("nan"))),
    at_node=st.booleans(),
)
def test_interp_pair_is_two_interps_to_the_bit(
    xp: list[float], fa: list[float], fb: list[float], x: float, at_node: bool
) -> None:
    """The held kernel's speed envelope: one search of the grid for both tables, each
    value numpy's (interpreted here, compiled in every fast run of an envelope)."""
    from sim.run.step import interp_pair

    a, n = np.array(xp), len(xp)
    if at_node:
        x = xp[n // 2]
    got = interp_pair(x, a, np.array(fa[:n]), np.array(fb[:n]))
    want = (float(np.interp(x, a, np.array(fa[:n]))), float(np.interp(x, a, np.array(fb[:n]))))
    assert all(g == w or (np.isnan(g) and np.isnan(w)) for g, w in zip(got, want, strict=True))

"""The step rules both loop paths share (sim/run/step.py): the road check, the record."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.run.step import LEFT_ROAD, RUNNING, STOP, Record, road_check


def test_road_check_known_answers() -> None:
    # a 3.5 m lane: the car has left the road 3 lane widths (10.5 m) from the centre
    assert road_check(100.0, 0.0, 500.0, 10.5) == RUNNING
    assert road_check(100.0, 10.5, 500.0, 10.5) == RUNNING  # on the limit: still on
    assert road_check(100.0, -10.6, 500.0, 10.5) == LEFT_ROAD
    assert road_check(500.0, 0.0, 500.0, 10.5) == STOP  # at the stop station
    assert road_check(600.0, 20.0, 500.0, 10.5) == STOP  # the stop wins


@given(s=st.floats(-1e4, 1e5), d=st.floats(-100.0, 100.0))
def test_road_check_is_the_stop_then_the_border(s: float, d: float) -> None:
    code = road_check(s, d, 1000.0, 10.0)
    assert code == (STOP if s >= 1000.0 else LEFT_ROAD if abs(d) > 10.0 else RUNNING)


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

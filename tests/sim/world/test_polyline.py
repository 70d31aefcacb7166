"""The compiled track projection gives the tree search's answer, bit for bit, on roads
that wind, come back near themselves and double back in hairpins, for tracks that wander
across them and jump."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.world.polyline import Polyline, _track, resample


def _road(seed: int, hairpin: bool, radius: float = 3.2) -> Polyline:
    """A winding line at 1 m spacing; with ``hairpin``, one that turns back on itself
    (a half turn of ``radius``: the way back ``2 radius`` off; the case the clearance
    test must catch)."""
    rng = np.random.default_rng(seed)
    kappa = np.repeat(rng.uniform(-0.02, 0.02, 20), 50)
    if hairpin:
        n = round(np.pi * radius)
        kappa[400 : 400 + n] = np.pi / n
    heading = np.cumsum(kappa)
    x = np.concatenate(([0.0], np.cumsum(np.cos(heading))))
    y = np.concatenate(([0.0], np.cumsum(np.sin(heading))))
    rx, ry, ds = resample(x, y, 1.0)
    return Polyline(rx, ry, ds)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(
    st.integers(0, 2**31 - 1),
    st.booleans(),
    st.floats(0.0, 8.0),
    st.floats(0.1, 5.0),
    st.sampled_from([1.5, 2.0, 2.4, 3.2, 6.0]),
)
def test_track_projection_is_the_tree_search(
    seed: int, hairpin: bool, spread: float, step: float, radius: float
) -> None:
    line = _road(seed, hairpin, radius)
    rng = np.random.default_rng(seed)
    s = np.cumsum(rng.uniform(0.0, step, 400)) % line.length
    if seed % 3 == 0:
        s[200:] = s[200:][::-1]  # a jump, then the track runs backwards
    d = rng.uniform(-spread, spread, s.size)
    x, y = line.to_xy(s, d)
    x = x + rng.normal(0.0, 0.1, x.size)  # off the normals too
    tree = line.to_frenet(x, y)
    track = line.to_frenet_track(x, y)
    np.testing.assert_array_equal(track[0], tree[0])
    np.testing.assert_array_equal(track[1], tree[1])


def test_a_point_the_walk_cannot_vouch_for_is_left_to_the_tree() -> None:
    line = _road(1, hairpin=True)
    c = line.clearance()
    assert c.min() == 0.0 < 8.0 < np.median(c)  # no clearance where the line turns back
    # in the hairpin, a jump back along the road (the walk from the hairpin would stop on
    # the wrong leg), then a gentle stretch far from it: the tree answers the first three
    x, y = line.to_xy(np.array([405.0, 405.0, 300.0, 600.0]), np.array([0.0, 3.0, 0.5, 0.0]))
    j0 = int(line._tree.query([x[0], y[0]])[1])
    ok = _track(x, y, line.x, line.y, line.nx, line.ny, line.ds, c, j0)[2]
    assert ok.tolist() == [False, False, False, True]
    for got, want in zip(line.to_frenet_track(x, y), line.to_frenet(x, y), strict=True):
        np.testing.assert_array_equal(got, want)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    st.integers(0, 2**31 - 1),
    st.floats(0.0, 1.0),
    st.floats(-4.0, 4.0),
    st.floats(-12.0, 12.0),
)
def test_locate_near_compiled_equals_python_and_the_tree(
    seed: int, where: float, d: float, hint_off: float
) -> None:
    """The near walk (sim.world.polyline.locate_near_py) against its compiled twin, and
    against the tree search wherever it says it found the point."""
    from sim.world.polyline import _locate_near, locate_near_py

    line = _road(seed, False)
    s0 = where * line.length
    x, y = line.to_xy(np.array([s0]), np.array([d]))
    args = (line.x, line.y, line.nx, line.ny, line.ds, float(x[0]), float(y[0]))
    hint = min(max(s0 + hint_off, 0.0), line.length)
    slow, fast = locate_near_py(*args, hint), _locate_near(*args, hint)
    assert slow[2] == fast[2]
    np.testing.assert_allclose(fast[:2], slow[:2], rtol=1e-12, atol=1e-9)
    if slow[2]:
        s_tree, d_tree = line.to_frenet(x, y)
        assert slow[0] == pytest.approx(float(s_tree[0]), abs=1e-6)
        assert slow[1] == pytest.approx(float(d_tree[0]), abs=1e-6)

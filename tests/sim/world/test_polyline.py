"""The compiled track projection gives the tree search's answer, bit for bit, on roads
that wind, come back near themselves and double back in hairpins, for tracks that wander
across them and jump."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.world.polyline import Polyline, _track, resample


def _road(seed: int, hairpin: bool) -> Polyline:
    """A winding line at 1 m spacing; with ``hairpin``, one that turns back on itself
    within a few metres (the case the clearance test must catch)."""
    rng = np.random.default_rng(seed)
    kappa = np.repeat(rng.uniform(-0.02, 0.02, 20), 50)
    if hairpin:
        kappa[400:410] = np.pi / 10.0  # a half turn of 3.2 m radius: the way back 6.4 m off
    heading = np.cumsum(kappa)
    x = np.concatenate(([0.0], np.cumsum(np.cos(heading))))
    y = np.concatenate(([0.0], np.cumsum(np.sin(heading))))
    rx, ry, ds = resample(x, y, 1.0)
    return Polyline(rx, ry, ds)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    st.integers(0, 2**31 - 1),
    st.booleans(),
    st.floats(0.0, 8.0),
    st.floats(0.1, 5.0),
)
def test_track_projection_is_the_tree_search(
    seed: int, hairpin: bool, spread: float, step: float
) -> None:
    line = _road(seed, hairpin)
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
    assert c.min() < 8.0 < np.median(c)  # the hairpin's legs are near each other
    # in the hairpin, then a jump back along the road: the walk from the hairpin stops
    # on the wrong leg, the clearance test sees it, the tree answers
    x, y = line.to_xy(np.array([405.0, 405.0, 300.0]), np.array([0.0, 3.0, 0.5]))
    _, j0 = line._tree.query([x[0], y[0]])
    ok = _track(x, y, line.x, line.y, line.nx, line.ny, line.ds, c, int(j0))[2]
    assert ok.tolist() == [True, True, False]
    for got, want in zip(line.to_frenet_track(x, y), line.to_frenet(x, y), strict=True):
        np.testing.assert_array_equal(got, want)

"""Road geometry read from SUMO nets: curvature, Frenet frame, borders, bad input."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from sim.world import alignment as alignment_io
from sim.world.alignment import reference_polyline
from sim.world.road import Road, RoadError
from tests.conftest import M62_NET, S_CURVE_NET

HALF = 3.7 / 2.0


@pytest.mark.parametrize("direction", ["forward", "backward"])
def test_frenet_round_trip_below_1cm_along_the_whole_route(direction: str) -> None:
    road = Road.from_net(M62_NET, direction)
    rng = np.random.default_rng(7)
    s = np.linspace(0.0, road.length, 40_001)
    d = rng.uniform(-4.0, 4.0, s.size)
    x, y = road.to_xy(s, d)
    s2, d2 = road.to_frenet(x, y)
    assert np.abs(s2 - s).max() < 0.01
    assert np.abs(d2 - d).max() < 0.01


def test_arc_curvature_from_alignment_and_from_vertices(make_map: Callable[..., Path]) -> None:
    radius = 250.0
    net = make_map(
        [("line", 300.0, 0, 0), ("arc", 400.0, 1 / radius, 1 / radius), ("line", 300.0, 0, 0)]
    )
    road = Road.from_net(net, cache=False)
    assert road.curvature_source == "alignment"
    # the forward lane is right of the reference line: in a left curve its radius is R + w/2
    in_arc = (road.s > 330.0) & (road.s < 670.0)
    assert np.abs(road.curvature[in_arc] - 1.0 / (radius + HALF)).max() < 1e-4
    # without the alignment beside it, curvature comes from the net's vertices
    (net.parent / "alignment.toml").unlink()
    bare = Road.from_net(net, cache=False)
    assert bare.curvature_source == "vertices"
    assert np.abs(bare.curvature[in_arc] - 1.0 / (radius + HALF)).max() < 1e-4
    backward = Road.from_net(net, "backward", cache=False)
    in_arc_b = (backward.s > 330.0) & (backward.s < 670.0)
    # driven the other way it is a right curve of radius R - w/2
    assert np.abs(backward.curvature[in_arc_b] + 1.0 / (radius - HALF)).max() < 1e-4


def test_lane_width_borders_and_opposite_lane() -> None:
    road = Road.from_net(S_CURVE_NET)
    assert road.lane_width == pytest.approx(3.7)
    lx, ly = road.left_border()
    rx, ry = road.right_border()
    _, dl = road.to_frenet(lx, ly)
    _, dr = road.to_frenet(rx, ry)
    np.testing.assert_allclose(dl, HALF, atol=1e-6)
    np.testing.assert_allclose(dr, -HALF, atol=1e-6)
    # the oncoming lane's centre is one lane width to the left, all along
    _, do = road.to_frenet(road.opposite_x, road.opposite_y)
    assert np.abs(do - 3.7).max() < 0.01
    # and its points run in this road's direction of travel
    so, _ = road.to_frenet(road.opposite_x, road.opposite_y)
    assert np.all(np.diff(so) > 0.0)


def test_heading_is_the_alignment_heading_in_the_direction_of_travel() -> None:
    align = alignment_io.load(S_CURVE_NET.parent / "alignment.toml")
    ref = reference_polyline(align)
    for direction, turn in (("forward", 0.0), ("backward", np.pi)):
        road = Road.from_net(S_CURVE_NET, direction)
        s = np.arange(1.0, road.length - 1.0, 3.7)
        s_ref, _ = ref.to_frenet(*road.to_xy(s, 0.0))
        exact = np.array([align.pose_at(float(v))[2] for v in s_ref]) + turn
        err = np.angle(np.exp(1j * (road.heading_at(s) - exact)))
        # The net holds the lane as 2 m chords; a chord's direction is off the exact heading
        # by up to kappa * 2 m / 2 = 2.3e-3 rad at its ends (R = 440 m). Resampled every
        # metre, the stored heading stays well inside that bound.
        assert np.abs(err).max() < 1e-3


def test_cache_gives_the_same_road() -> None:
    a = Road.from_net(S_CURVE_NET, cache=False)
    Road.from_net(S_CURVE_NET)  # fill
    b = Road.from_net(S_CURVE_NET)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.curvature, b.curvature)
    assert a.curves == b.curves


def test_missing_and_corrupt_nets_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(RoadError, match=r"nope.net.xml: net file not found"):
        Road.from_net(tmp_path / "nope.net.xml")
    bad = tmp_path / "bad.net.xml"
    bad.write_text("<net><edge id='a'")
    with pytest.raises(RoadError, match=r"bad.net.xml: not a readable SUMO net"):
        Road.from_net(bad, cache=False)
    with pytest.raises(RoadError, match=r"direction 'sideways' is not one of"):
        Road.from_net(S_CURVE_NET, "sideways")


def test_net_without_the_expected_edges(tmp_path: Path) -> None:
    folder = tmp_path / "s_curve"
    shutil.copytree(S_CURVE_NET.parent, folder)
    meta_file = folder / "s_curve.map.json"
    meta = json.loads(meta_file.read_text())
    meta["routes"]["forward"].append("-r99")
    meta_file.write_text(json.dumps(meta))
    expected = r"has no edge '-r99' \(the map metadata's routes.forward\)"
    with pytest.raises(RoadError, match=expected):
        Road.from_net(folder / "s_curve.net.xml", cache=False)


def test_edge_chains_without_metadata_are_found_from_the_connections(
    make_map: Callable[..., Path],
) -> None:
    radius = 300.0
    net = make_map(
        [("line", 600.0, 0, 0), ("arc", 500.0, 1 / radius, 1 / radius), ("line", 600.0, 0, 0)]
    )
    with_meta = {d: Road.from_net(net, d, cache=False) for d in ("forward", "backward")}
    net.with_name(net.name.replace(".net.xml", ".map.json")).unlink()
    bare = {d: Road.from_net(net, d, cache=False) for d in ("forward", "backward")}
    for d in ("forward", "backward"):
        assert bare[d].edges == with_meta[d].edges
        assert bare[d].opposite_edges == with_meta[d].opposite_edges
        assert bare[d].length == pytest.approx(with_meta[d].length, abs=1e-6)
        assert bare[d].curvature_source == "vertices"
    # forward and backward are the two directions of one road
    assert bare["forward"].edges == bare["backward"].opposite_edges
    fx, fy = bare["forward"].x, bare["forward"].y
    bx, by = bare["backward"].x, bare["backward"].y
    assert np.hypot(fx[0] - bx[-1], fy[0] - by[-1]) == pytest.approx(3.7, abs=0.05)
    # in the arc, the vertex estimate of the forward (left-curve, outer) lane's curvature
    mid = bare["forward"].curvature_at(0.5 * bare["forward"].length)
    assert float(mid) == pytest.approx(1.0 / (radius + HALF), rel=0.01)


def test_a_road_read_again_is_the_same_object_until_a_file_of_its_map_changes(
    tmp_path: Path,
) -> None:
    folder = tmp_path / "map"
    shutil.copytree(S_CURVE_NET.parent, folder)
    net = folder / S_CURVE_NET.name
    first = Road.from_net(net)
    assert Road.from_net(net) is first  # kept in the process
    with pytest.raises(ValueError, match="read-only"):  # shared: no run may write into it
        first.centre.x[0] = 0.0
    text = net.read_text()
    net.write_text(text.replace('width="3.700000"', 'width="3.500000"'))
    changed = Road.from_net(net)
    assert changed is not first and changed.lane_width == pytest.approx(3.5, abs=1e-6)
    meta = folder / "s_curve.map.json"
    meta.write_text(meta.read_text() + " ")  # the metadata beside it counts too
    assert Road.from_net(net) is not changed

"""Roads from any SUMO net: plain netconvert output, OSM, several lanes, named routes."""

from __future__ import annotations

import re
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from sim.cli import main
from sim.config.errors import RoadError
from sim.mapbuild.build import import_net, netconvert_binary
from sim.run.metrics import corridor
from sim.world.netroute import RouteSpec
from sim.world.road import Road
from tests.conftest import winding_pieces

OSM = """<?xml version="1.0" encoding="UTF-8"?>
<osm version="0.6" generator="ldmsim-test">
  <bounds minlat="47.00" minlon="18.60" maxlat="47.20" maxlon="18.64"/>
  <node id="1" lat="47.0000" lon="18.6000"/><node id="2" lat="47.0030" lon="18.6050"/>
  <node id="3" lat="47.0050" lon="18.6120"/><node id="4" lat="47.0055" lon="18.6200"/>
  <node id="5" lat="47.0080" lon="18.6280"/><node id="6" lat="47.0120" lon="18.6330"/>
  <way id="100"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="5"/><nd ref="6"/>
    <tag k="highway" v="secondary"/><tag k="lanes" v="2"/><tag k="maxspeed" v="90"/></way>
</osm>
"""


def _plain(xodr: Path, out: Path, *extra: str) -> Path:
    """netconvert with its defaults (turnarounds, internal edges): no ldmsim options."""
    subprocess.run(
        [netconvert_binary(), "--opendrive-files", str(xodr), "-o", str(out), *extra],
        check=True,
        capture_output=True,
    )
    return out


@pytest.fixture
def winding(make_map: Callable[..., Path]) -> Path:
    return make_map(winding_pieces(300.0), "winding", lane_width=3.5, max_curvature=0.01)


def test_a_plain_netconvert_net_with_turnarounds_is_one_road_both_ways(
    winding: Path, tmp_path: Path
) -> None:
    plain = _plain(winding.with_suffix("").with_suffix(".xodr"), tmp_path / "plain.net.xml")
    for direction in ("forward", "backward"):
        ours = Road.from_net(winding, direction, cache=False)
        theirs = Road.from_net(plain, direction, cache=False)
        assert theirs.edges == ours.edges
        assert theirs.length == pytest.approx(ours.length, abs=0.5)
        assert theirs.left_kind == "oncoming"
        _, d = ours.to_frenet(theirs.x, theirs.y)
        assert np.abs(d).max() < 0.05  # the same lane


def test_an_osm_road_imports_and_drives_both_ways(tmp_path: Path) -> None:
    (tmp_path / "road.osm").write_text(OSM)
    assert main(["map", "import", str(tmp_path / "road.osm"), "-o", str(tmp_path / "m")]) == 0
    net = tmp_path / "m" / "road.net.xml"
    forward = Road.from_net(net, "forward", cache=False)
    backward = Road.from_net(net, "backward", cache=False)
    assert forward.length == pytest.approx(backward.length, rel=1e-3)
    assert 2800.0 < forward.length < 3100.0  # the way's nodes are about 2.95 km apart
    assert forward.lane_width == pytest.approx(3.2)  # SUMO's default width
    assert forward.edges == backward.opposite_edges


def test_lanes_of_a_two_lane_road_and_their_left_neighbours(tmp_path: Path) -> None:
    from sim.mapbuild.build import generate
    from sim.mapbuild.recipe import Recipe

    net = generate(tmp_path / "two", Recipe(seed=5, lanes_per_direction=2, length=1500.0))
    right = Road.from_net(net, route=RouteSpec(lane=0), cache=False)
    left = Road.from_net(net, route=RouteSpec(lane=1), cache=False)
    assert right.left_kind == "same_direction" and left.left_kind == "oncoming"
    _, d = right.to_frenet(left.x[50:-50], left.y[50:-50])
    np.testing.assert_allclose(d, right.lane_width, atol=0.02)
    assert Road.from_net(net, cache=False).lanes == right.lanes  # default: the rightmost
    with pytest.raises(RoadError, match=r"route.lane = 2, but edge .* has 2 lane\(s\)"):
        Road.from_net(net, route=RouteSpec(lane=2), cache=False)


def test_named_routes_and_their_errors(winding: Path) -> None:
    full = Road.from_net(winding, cache=False)
    part = Road.from_net(winding, route=RouteSpec(edges=full.edges[1:3]), cache=False)
    assert part.edges == full.edges[1:3]
    assert part.length == pytest.approx(sum(full.edge_lengths[1:3]), abs=1.0)
    found = Road.from_net(
        winding, route=RouteSpec(from_edge=full.edges[0], to_edge=full.edges[-1]), cache=False
    )
    assert found.edges == full.edges
    with pytest.raises(RoadError, match="not connected"):
        Road.from_net(winding, route=RouteSpec(edges=(full.edges[0], full.edges[2])), cache=False)
    with pytest.raises(RoadError, match="has no edge 'nope'"):
        Road.from_net(winding, route=RouteSpec(edges=("nope",)), cache=False)
    with pytest.raises(RoadError, match=r"give both route\.from_edge and route\.to_edge"):
        Road.from_net(winding, route=RouteSpec(from_edge=full.edges[0]), cache=False)
    with pytest.raises(RoadError, match="no path from edge"):
        Road.from_net(
            winding, route=RouteSpec(from_edge=full.edges[-1], to_edge=full.edges[0]), cache=False
        )


def test_lane_width_varies_along_the_route_and_the_corridor_follows(
    winding: Path, tmp_path: Path
) -> None:
    xodr = winding.with_suffix("").with_suffix(".xodr").read_text()
    # the second OpenDRIVE road narrows to 3.0 m lanes
    roads = xodr.split("<road ")
    roads[2] = roads[2].replace('a="3.5"', 'a="3"')
    (tmp_path / "narrow.xodr").write_text("<road ".join(roads))
    net = _plain(tmp_path / "narrow.xodr", tmp_path / "narrow.net.xml", "--no-turnarounds")
    road = Road.from_net(net, cache=False)
    assert road.halves.max() == pytest.approx(1.75) and road.halves.min() == pytest.approx(1.5)
    # a car 0.7 m left of the lane centre: inside where the lane is 3.5 m, over where 3.0 m
    from tests.sim.run.test_metrics import _parked_along

    cor = corridor(_parked_along(road, 0.7), road)
    s = np.arange(10.0, road.length - 10.0, 1.0)
    # where the whole body (1 m behind the rear axle to 4 m ahead) is in one part
    back, front = road.half_width_at(s - 1.0), road.half_width_at(s + 4.0)
    narrow, wide = (back < 1.6) & (front < 1.6), (back > 1.6) & (front > 1.6)
    assert narrow.sum() > 100 and wide.sum() > 100
    assert (cor.left_margin[narrow] < 0).all() and (cor.left_margin[wide] > 0).all()


def test_one_way_and_ambiguous_nets(winding: Path, tmp_path: Path) -> None:
    xodr = winding.with_suffix("").with_suffix(".xodr").read_text()
    one_way = re.sub(r"<left>.*?</left>", "", xodr, flags=re.S)
    (tmp_path / "one.xodr").write_text(one_way)
    net = _plain(tmp_path / "one.xodr", tmp_path / "one.net.xml")
    road = Road.from_net(net, cache=False)
    assert road.left_kind == "none" and road.opposite_edges == ()
    with pytest.raises(RoadError, match="one-way road"):
        Road.from_net(net, "backward", cache=False)
    # two separate roads in one net (OSM: every node before the ways): name the route
    nodes = "".join(
        f'<node id="{k * 10 + i}" lat="{47.0 + 0.1 * k + 0.002 * i}" lon="{18.6 + 0.006 * i}"/>'
        for k in (1, 2)
        for i in range(6)
    )
    ways = "".join(
        f'<way id="{k}">'
        + "".join(f'<nd ref="{k * 10 + i}"/>' for i in range(6))
        + '<tag k="highway" v="secondary"/><tag k="lanes" v="2"/></way>'
        for k in (1, 2)
    )
    (tmp_path / "two.osm").write_text(
        f'<?xml version="1.0"?><osm version="0.6">{nodes}{ways}</osm>'
    )
    both = import_net(tmp_path / "two.osm", tmp_path / "both")
    with pytest.raises(RoadError, match=r"name the route with route.edges"):
        Road.from_net(both, cache=False)


def test_import_rejects_what_it_cannot_read(tmp_path: Path) -> None:
    from sim.config.errors import MapError

    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(MapError, match=r"not an .xodr or .osm file"):
        import_net(tmp_path / "x.txt", tmp_path / "o")
    (tmp_path / "bad.osm").write_text("<osm>")
    with pytest.raises(MapError, match="netconvert could not read"):
        import_net(tmp_path / "bad.osm", tmp_path / "o")

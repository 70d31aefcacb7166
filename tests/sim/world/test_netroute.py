"""Roads from any SUMO net: plain netconvert output, OSM, several lanes, named routes."""

from __future__ import annotations

import json
import re
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import sumolib

from sim.cli import main
from sim.config.errors import RoadError
from sim.mapbuild.netconvert import import_net, netconvert_binary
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


def test_an_import_into_a_folder_with_that_net_needs_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`map import road.osm -o FOLDER` replaced FOLDER/road.net.xml, someone's net or a
    map's own, without a word: it needs --force now, and a failed conversion leaves the net
    there as it was (netconvert writes beside it)."""
    (tmp_path / "road.osm").write_text(OSM)
    folder = tmp_path / "m"
    folder.mkdir()
    net = folder / "road.net.xml"
    net.write_text("<net>someone's</net>")
    argv = ["map", "import", str(tmp_path / "road.osm"), "-o", str(folder)]
    assert main(argv) == 2
    assert "give --force to replace it" in capsys.readouterr().err
    assert net.read_text() == "<net>someone's</net>"
    (tmp_path / "bad.osm").write_text("<osm>not a road")
    (folder / "bad.net.xml").write_text("kept")
    assert main(["map", "import", str(tmp_path / "bad.osm"), "-o", str(folder), "--force"]) == 2
    assert (folder / "bad.net.xml").read_text() == "kept"
    assert not list(folder.glob(".*.part"))
    assert main([*argv, "--force"]) == 0
    assert Road.from_net(net, "forward", cache=False).length > 2800.0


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
    first = r"route.lane = 2, but the route's first edge .* has 2 lane\(s\)"
    with pytest.raises(RoadError, match=first):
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
    # the command writes it and says how to drive it: a net of several roads is a net
    assert main(["map", "import", str(tmp_path / "two.osm"), "-o", str(tmp_path / "b2")]) == 0
    assert (tmp_path / "b2" / "two.net.xml").is_file()


def test_import_rejects_what_it_cannot_read(tmp_path: Path) -> None:
    from sim.config.errors import MapError

    (tmp_path / "x.txt").write_text("hello")
    said = r"map import reads OpenDRIVE \(.xodr\), OpenStreetMap \(.osm\) and CommonRoad"
    with pytest.raises(MapError, match=said):
        import_net(tmp_path / "x.txt", tmp_path / "o")
    (tmp_path / "bad.osm").write_text("<osm>")
    with pytest.raises(MapError, match="netconvert could not read"):
        import_net(tmp_path / "bad.osm", tmp_path / "o")


# -- lanes that begin and end --------------------------------------------------------------

SUITE = Path(__file__).resolve().parents[3] / "maps" / "suite"


def test_lane_patterns_known_answers() -> None:
    from sim.mapbuild.xodr import lane_counts

    assert lane_counts("none", 1, 4) == [(1, 1)] * 4
    assert lane_counts("2+1", 1, 6) == [(1, 1), (2, 1), (1, 2), (2, 1), (1, 2), (1, 1)]
    assert lane_counts("climbing", 1, 6) == [(1, 1), (1, 1), (2, 1), (2, 1), (1, 1), (1, 1)]
    assert lane_counts("drop", 2, 4) == [(3, 2), (3, 2), (2, 2), (2, 2)]
    with pytest.raises(ValueError, match="lane_pattern 'zipper'"):
        lane_counts("zipper", 1, 3)


def _never_folds(road: Road) -> None:
    step = np.stack([np.diff(road.x), np.diff(road.y)])
    assert (np.sum(step[:, 1:] * step[:, :-1], axis=0) > 0.0).all()
    assert np.abs(np.diff(road.heading)).max() < 0.05  # [rad] per metre


@pytest.mark.parametrize(
    ("name", "changes"),
    [("r200_500_w300_350_2p1", 0), ("r200_500_w300_350_climb", 0), ("r100_250_w300_350_drop", 1)],
)
def test_the_lane_is_followed_where_lanes_begin_and_end(name: str, changes: int) -> None:
    """The suite's 2+1 road, climbing lane and lane drop: the route's line never folds and
    stays one lane wide from the centre line (the extra lane beside it, not under it); on
    the drop, the rightmost lane ends and the route changes into the one left of it."""
    net = SUITE / name / f"{name}.net.xml"
    road = Road.from_net(net, cache=False)
    _never_folds(road)
    assert len(road.lane_changes) == changes
    if changes:
        c = road.lane_changes[0]
        assert (c.from_lane, c.to_lane) == (0, 1)
        # as long as a driver takes it at the lane's speed (the road's 90 km/h, 3 m lanes:
        # 1 m/s^2 and 2 m/s^3 at most), on an edge long enough for it
        from sim.world.netroute import change_length

        sumo = sumolib.net.readNet(str(net))
        lane = sumo.getEdge(c.edge).getLanes()[c.from_lane]
        assert c.needed == pytest.approx(change_length(lane.getWidth(), lane.getSpeed()), rel=0.1)
        assert c.s_end - c.s_start == pytest.approx(c.needed, abs=3.0)
        # before the change the lane is the outer one (a lane width further right)
        before = road.to_xy(c.s_start - 50.0, 0.0)
        after = road.to_xy(c.s_end + 50.0, 0.0)
        ref = Road.from_net(net, route=RouteSpec(lane=1), cache=False)
        assert ref.to_frenet(*before)[1] == pytest.approx(-road.lane_width, abs=0.05)
        assert abs(ref.to_frenet(*after)[1]) < 0.05
    # the extra lanes of 2+1 and climbing never pull the route in: one lane from the centre
    elif "2p1" in name or "climb" in name:
        assert road.lanes != tuple([0] * len(road.lanes))  # SUMO's index moves with them
        opposite = np.stack([road.opposite_x, road.opposite_y])
        _, d = road.to_frenet(opposite[0][20:-20], opposite[1][20:-20])
        np.testing.assert_allclose(d, road.lane_width, atol=0.05)


def test_a_run_starting_in_the_extra_lane_merges_and_counts_it() -> None:
    """The 2+1 road from its second piece (two lanes) in the outer lane: where that lane
    ends, the route merges into the other; the mid-lane car follows, in lane, and the run's
    metrics count the transition."""
    from sim.config import scenario as scenario_io
    from sim.run.runner import run_scenario

    name = "r200_500_w300_350_2p1"
    net = SUITE / name / f"{name}.net.xml"
    full = Road.from_net(net, cache=False)
    edges = full.edges[1:4]
    sc = scenario_io.from_dict(
        {
            "name": "merge",
            "route": {"map": str(net), "edges": list(edges), "lane": 0},
            "speed": {"value": 25.0, "curve_lateral_accel": 2.0},
            "planner": {"kind": "midlane"},
            "controller": {"kind": "pure_pursuit"},
        }
    )
    out = run_scenario(sc)
    m = out.metrics
    assert m["lane_transitions"] == 1
    assert m["lane_changes"][0]["edge"] == edges[0]
    assert m["end_reason"] == "completed"
    assert m["border_violation_ratio"] == 0.0
    assert m["max_lateral_accel_mps2"] < 2.5


def _plain_net(tmp_path: Path, bus_only_left: bool) -> Path:
    """Two straight edges: a (2 lanes) -> b (1 lane), lane 1 of a the only one connected."""
    (tmp_path / "n.nod.xml").write_text(
        '<nodes><node id="A" x="0" y="0"/><node id="B" x="400" y="0"/>'
        '<node id="C" x="800" y="0"/></nodes>'
    )
    allow = ' allow="bus"' if bus_only_left else ""
    (tmp_path / "n.edg.xml").write_text(
        '<edges><edge id="a" from="A" to="B" numLanes="2" speed="25">'
        f'<lane index="1"{allow}/></edge>'
        '<edge id="b" from="B" to="C" numLanes="1" speed="25"/></edges>'
    )
    (tmp_path / "n.con.xml").write_text(
        '<connections><connection from="a" to="b" fromLane="1" toLane="0"/></connections>'
    )
    net = tmp_path / "n.net.xml"
    subprocess.run(
        [
            netconvert_binary(), "-n", str(tmp_path / "n.nod.xml"), "-e",
            str(tmp_path / "n.edg.xml"), "-x", str(tmp_path / "n.con.xml"), "-o", str(net),
            "--no-turnarounds",
        ],
        check=True, capture_output=True,
    )  # fmt: skip
    return net


def test_a_lane_that_ends_merges_or_says_where_the_route_stops(tmp_path: Path) -> None:
    merging = _plain_net(tmp_path / "m", False) if (tmp_path / "m").mkdir() is None else None
    assert merging is not None
    road = Road.from_net(merging, route=RouteSpec(edges=("a", "b"), lane=0), cache=False)
    assert [(c.edge, c.from_lane, c.to_lane) for c in road.lane_changes] == [("a", 0, 1)]
    _never_folds(road)
    (tmp_path / "d").mkdir()
    dead = _plain_net(tmp_path / "d", True)
    with pytest.raises(RoadError, match=r"lane 0 of edge 'a' ends before edge 'b' and no lane "
                       r"of 'a' goes on: the route stops at edge 'a'"):  # fmt: skip
        Road.from_net(dead, route=RouteSpec(edges=("a", "b"), lane=0), cache=False)


def test_plot_and_render_draw_a_run_on_a_one_way_road(winding: Path, tmp_path: Path) -> None:
    """``render`` drew both directions of the map, ignoring the run's route: a one-way net
    that ``run`` and ``plot`` handle was refused."""
    xodr = winding.with_suffix("").with_suffix(".xodr").read_text()
    (tmp_path / "one.xodr").write_text(re.sub(r"<left>.*?</left>", "", xodr, flags=re.S))
    net = _plain(tmp_path / "one.xodr", tmp_path / "one.net.xml")
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        f'name = "one_way"\n[route]\nmap = "{net}"\nstart = 200.0\nduration = 8.0\n'
        '[planner]\nkind = "midlane"\n[controller]\nkind = "pure_pursuit"\n'
    )
    run = tmp_path / "run"
    assert main(["run", str(scenario), "-o", str(run)]) == 0
    assert main(["plot", str(run)]) == 0
    assert main(["render", str(run), "-o", str(tmp_path / "one.gif")]) == 0
    assert (tmp_path / "one.gif").stat().st_size > 0


@pytest.mark.parametrize(("a_length", "speed", "short"), [(400.0, 25.0, False), (60.0, 25.0, True),
                                                          (400.0, 10.0, False)])  # fmt: skip
def test_a_lane_change_is_as_long_as_the_speed_asks_or_says_it_is_short(
    tmp_path: Path, a_length: float, speed: float, short: bool
) -> None:
    """Where the lane ends (plain netconvert: edge a of 2 lanes, only its left one goes on)
    the change is as long as a driver takes it at the lane's speed (118 m at 25 m/s, 47 m
    at 10 m/s); on a 60 m edge it is as long as the edge allows, and the run says so."""
    from sim.run.runner import findings
    from sim.world.netroute import MERGE_SHARE, change_length

    (tmp_path / "n.nod.xml").write_text(
        f'<nodes><node id="A" x="0" y="0"/><node id="B" x="{a_length:g}" y="0"/>'
        f'<node id="C" x="{a_length + 400:g}" y="0"/></nodes>'
    )
    (tmp_path / "n.edg.xml").write_text(
        f'<edges><edge id="a" from="A" to="B" numLanes="2" speed="{speed:g}"/>'
        f'<edge id="b" from="B" to="C" numLanes="1" speed="{speed:g}"/></edges>'
    )
    (tmp_path / "n.con.xml").write_text(
        '<connections><connection from="a" to="b" fromLane="1" toLane="0"/></connections>'
    )
    net = tmp_path / "n.net.xml"
    subprocess.run(
        [netconvert_binary(), "-n", str(tmp_path / "n.nod.xml"), "-e", str(tmp_path / "n.edg.xml"),
         "-x", str(tmp_path / "n.con.xml"), "-o", str(net), "--no-turnarounds"],
        check=True, capture_output=True,
    )  # fmt: skip
    road = Road.from_net(net, route=RouteSpec(edges=("a", "b"), lane=0), cache=False)
    (c,) = road.lane_changes
    assert c.needed == pytest.approx(change_length(3.2, speed), rel=1e-3)  # SUMO's 3.2 m lanes
    length = c.s_end - c.s_start
    if short:
        assert length == pytest.approx(MERGE_SHARE * a_length, abs=3.0)
        assert length < c.needed
    else:
        assert length == pytest.approx(c.needed, abs=3.0)
    said = findings({"lane_changes": [dict(c.__dict__)]})
    assert any("m it asks at the lane's speed (its lane ends sooner" in s for s in said) == short


def _lane_section(s: float, right: list[tuple[float, float, float]]) -> str:
    """An OpenDRIVE lane section with one oncoming lane and right lanes of widths
    ``(a, c, d)`` (the cubic's terms; b = 0)."""
    lanes = "".join(
        f'<lane id="{-k - 1}" type="driving" level="false">'
        f'<width sOffset="0" a="{a!r}" b="0" c="{c!r}" d="{d!r}"/></lane>'
        for k, (a, c, d) in enumerate(right)
    )
    return (
        f'<laneSection s="{s:g}"><left><lane id="1" type="driving" level="false">'
        '<width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane></left>'
        f'<center><lane id="0" type="none" level="false"/></center><right>{lanes}</right>'
        "</laneSection>"
    )


@pytest.mark.parametrize("taper", [40.0, 15.0])
def test_a_lane_change_begins_on_the_edges_before_a_short_taper(
    tmp_path: Path, taper: float
) -> None:
    """A 2+1 road's extra lane ending in a cubic taper, converted by plain netconvert:
    netconvert cuts the taper into edges of 10-20 m (the lane at its narrow end allowed to
    emergency vehicles only). The change into the lane that goes on began 13 m before the
    lane's end (curvature 0.021 1/m: 4.1 m/s^2 at the lane's 13.9 m/s); it now begins on
    the edges before and is as long as the lane's speed asks, within the driver's limit."""
    from sim.world.netroute import LANE_CHANGE_ACCEL, change_length

    w = 3.5
    sections = (
        _lane_section(0.0, [(w, 0.0, 0.0), (w, 0.0, 0.0)])
        + _lane_section(300.0, [(w, 0.0, 0.0), (w, -3 * w / taper**2, 2 * w / taper**3)])
        + _lane_section(300.0 + taper, [(w, 0.0, 0.0)])
    )
    (tmp_path / "t.xodr").write_text(
        '<?xml version="1.0"?><OpenDRIVE><header revMajor="1" revMinor="4" name="t"/>'
        '<road name="r" length="700" id="1" junction="-1"><planView>'
        '<geometry s="0" x="0" y="0" hdg="0" length="700"><line/></geometry></planView>'
        f"<lanes>{sections}</lanes></road></OpenDRIVE>"
    )
    net = _plain(tmp_path / "t.xodr", tmp_path / "t.net.xml")
    ends = sumolib.net.readNet(str(net)).getEdge("-1#1").getLength()
    assert ends < 0.8 * change_length(w, 13.89), "netconvert no longer cuts the taper short"
    road = Road.from_net(net, cache=False)
    (c,) = road.lane_changes
    # the whole offset between the two lanes' centres, where the change begins
    assert c.needed == pytest.approx(change_length(w, 13.89), rel=1e-3)
    assert c.s_end - c.s_start == pytest.approx(c.needed, abs=3.0)
    assert c.s_start < 300.0 - 5.0  # begun on the edge before the taper
    speed = 13.89  # netconvert's default speed for a driving lane
    assert float(np.max(np.abs(road.curvature))) * speed**2 <= 1.05 * LANE_CHANGE_ACCEL
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        f'name = "taper"\n[route]\nmap = "{net}"\nstart = 100.0\nduration = 25.0\n'
        f'[speed]\nvalue = {speed}\n[planner]\nkind = "midlane"\n'
        '[controller]\nkind = "pure_pursuit"\n'
    )
    assert main(["run", str(scenario), "-o", str(tmp_path / "run")]) == 0
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["end_reason"] == "completed"
    assert metrics["min_border_distance_m"] > 0.3


def test_a_driving_lane_too_narrow_for_a_car_is_named_with_its_width(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A 0.3 m driving lane imported with exit 0 and only "edge '-1' has no lane that
    allows passenger cars": netconvert opens a lane under 1.8 m to emergency vehicles.
    The import now names the road, the lane and its width; a taper that narrows to 0 m
    within its section (its widest 3.5 m) is no such lane."""
    sections = _lane_section(0.0, [(0.3, 0.0, 0.0)]) + _lane_section(
        400.0, [(3.5, -3 * 3.5 / 40.0**2, 2 * 3.5 / 40.0**3)]
    ) + _lane_section(440.0, [(3.5, 0.0, 0.0)])  # fmt: skip
    (tmp_path / "n.xodr").write_text(
        '<?xml version="1.0"?><OpenDRIVE><header revMajor="1" revMinor="4" name="n"/>'
        '<road name="r" length="700" id="7" junction="-1"><planView>'
        '<geometry s="0" x="0" y="0" hdg="0" length="700"><line/></geometry></planView>'
        f"<lanes>{sections}</lanes></road></OpenDRIVE>"
    )
    assert main(["map", "import", str(tmp_path / "n.xodr"), "-o", str(tmp_path / "m")]) == 0
    err = capsys.readouterr().err.splitlines()
    narrow = [e for e in err if "(driving) is at most" in e]
    assert narrow == [
        f"note: {tmp_path / 'n.xodr'}: road '7' lane -1 (driving) is at most 0.3 m wide at "
        "s = 0-400 m: netconvert gives a lane under 1.8 m (--opendrive.min-width) to "
        "emergency vehicles only, so no car drives it"
    ]

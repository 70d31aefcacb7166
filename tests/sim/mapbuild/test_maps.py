"""The Main Road 62 reconstruction and the smoke map: what the issue asks of them."""

from __future__ import annotations

import csv
import itertools
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import sumolib
from hypothesis import given
from hypothesis import strategies as st

from sim.cli import main
from sim.mapbuild.build import MapError, build, design, read_config
from sim.mapbuild.netconvert import netconvert_binary
from sim.world import alignment as alignment_io
from sim.world.geo import LocalFrame
from sim.world.road import Road
from tests.conftest import M62_NET, ROOT, S_CURVE_NET

M62 = ROOT / "maps" / "m62"


def _sumo_binary() -> str:
    return str(Path(netconvert_binary()).with_name("sumo"))


@pytest.mark.parametrize("net", [M62_NET, S_CURVE_NET], ids=["m62", "s_curve"])
def test_sumo_loads_the_net_without_warnings(net: Path) -> None:
    proc = subprocess.run(
        [_sumo_binary(), "-n", str(net), "--begin", "0", "--end", "1", "--no-step-log"],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Warning" not in proc.stdout + proc.stderr
    assert "Error" not in proc.stdout + proc.stderr


def test_route_length_is_about_40_km() -> None:
    for direction in ("forward", "backward"):
        road = Road.from_net(M62_NET, direction)
        assert 38_000.0 <= road.length <= 44_000.0


def _curve_points() -> list[tuple[int, str, float, float]]:
    rows = list(csv.DictReader((M62 / "evaluation_curves.csv").open()))
    return [
        (int(r["curve"]), end, float(r[f"{end}_lat"]), float(r[f"{end}_lon"]))
        for r in rows
        for end in ("start", "end")
    ]


def test_the_twenty_curve_points_lie_on_the_centre_line_as_the_readme_says() -> None:
    """maps/m62/README.md: 18 points on the road's centre line (the reference line) to 1 mm;
    the end of curve 2 and the start of curve 3, 18 m apart in the csv as the S-curve's one
    shared point, 1.0 m either side of it."""
    from sim.world.alignment import reference_polyline

    road = Road.from_net(M62_NET)
    ref = reference_polyline(alignment_io.load(M62 / "alignment.toml"))
    frame = LocalFrame(json.loads((M62 / "m62.map.json").read_text())["projection"])
    pts = _curve_points()
    assert len(pts) == 20
    x, y = frame.to_xy([p[2] for p in pts], [p[3] for p in pts])
    _, d_ref = ref.to_frenet(x, y)
    shared = [i for i, p in enumerate(pts) if (p[0], p[1]) in ((2, "end"), (3, "start"))]
    others = [i for i in range(20) if i not in shared]
    assert np.abs(d_ref[others]).max() < 1e-3
    np.testing.assert_allclose(np.abs(d_ref[shared]), 1.03, atol=0.01)
    s, d = road.to_frenet(x, y)
    # and on the forward lane's left border, half a lane from its centre (the net's 1e-6 m
    # precision and its 2 m curve sampling: within a centimetre)
    assert np.abs(np.abs(d[others]) - road.lane_width / 2.0).max() < 0.01
    assert np.all((s > 0.0) & (s < road.length))
    # in road order: curve 1 nearest Dunaujvaros (the start of the forward road)
    starts = s[0::2]
    assert np.all(np.diff(starts) > 0.0)


def test_max_curvature_within_limit_and_in_the_s_curve() -> None:
    for direction in ("forward", "backward"):
        road = Road.from_net(M62_NET, direction)
        i = int(np.argmax(np.abs(road.curvature)))
        assert abs(road.curvature[i]) <= 0.005
        s_curve = [road.curve(2), road.curve(3)]
        lo = min(c.s_start for c in s_curve)
        hi = max(c.s_end for c in s_curve)
        assert lo <= road.s[i] <= hi
    align = alignment_io.load(M62 / "alignment.toml")
    assert max(max(abs(e.curv_start), abs(e.curv_end)) for e in align.elements) <= 0.005


def test_consecutive_curves_share_their_joint() -> None:
    road = Road.from_net(M62_NET)
    # the csv's curve 2 ends 18 m after curve 3 starts, curve 4 and 5 share a point: the
    # design joins each pair at the midpoint of the two (maps/m62/README.md)
    assert road.curve(2).s_end - road.curve(3).s_start == pytest.approx(18.0, abs=0.5)
    assert abs(road.curve(4).s_end - road.curve(5).s_start) < 1.0
    # the S-curve reverses: left (positive) then right (negative)
    c2, c3 = road.curve(2), road.curve(3)
    k2 = road.curvature[(road.s > c2.s_start) & (road.s < c2.s_end)]
    k3 = road.curvature[(road.s > c3.s_start) & (road.s < c3.s_end)]
    assert k2.max() > 0.002
    assert k3.min() < -0.001


@pytest.mark.slow
def test_rebuilding_gives_the_same_geometry(tmp_path: Path) -> None:
    copy = tmp_path / "m62"
    shutil.copytree(M62, copy)
    design(copy)
    committed = alignment_io.load(M62 / "alignment.toml")
    redesigned = alignment_io.load(copy / "alignment.toml")
    assert len(committed.elements) == len(redesigned.elements)
    for a, b in zip(committed.elements, redesigned.elements, strict=True):
        assert a.kind == b.kind
        assert (a.x, a.y, a.length) == pytest.approx((b.x, b.y, b.length), abs=1e-6)
        assert (a.hdg, a.curv_start, a.curv_end) == pytest.approx(
            (b.hdg, b.curv_start, b.curv_end), abs=1e-9
        )
    build(copy)
    old = sumolib.net.readNet(str(M62_NET))
    new = sumolib.net.readNet(str(copy / "m62.net.xml"))
    assert sorted(e.getID() for e in old.getEdges()) == sorted(e.getID() for e in new.getEdges())
    for e in old.getEdges():
        a = np.asarray(e.getLanes()[0].getShape())
        b = np.asarray(new.getEdge(e.getID()).getLanes()[0].getShape())
        assert a.shape == b.shape
        assert np.abs(a - b).max() < 1e-5
    assert json.loads((copy / "m62.map.json").read_text()) == json.loads(
        (M62 / "m62.map.json").read_text()
    )


def test_smoke_map_is_a_piece_of_the_m62_around_the_s_curve() -> None:
    road = Road.from_net(S_CURVE_NET)
    assert 2_000.0 <= road.length <= 3_000.0
    assert [c.number for c in road.curves] == [2, 3]
    full = Road.from_net(M62_NET)
    # the same pavement: smoke-map points lie on the full road's lane centre
    _, d = full.to_frenet(road.x, road.y)
    assert np.abs(d).max() < 0.01
    assert np.abs(road.curvature).max() == pytest.approx(np.abs(full.curvature).max(), rel=1e-3)


def test_edges_are_about_1_km() -> None:
    net = sumolib.net.readNet(str(M62_NET))
    lengths = [e.getLength() for e in net.getEdges()]
    assert min(lengths) >= 800.0
    assert max(lengths) <= 1200.0


def test_map_config_errors_name_the_file_and_key(tmp_path: Path) -> None:
    folder = tmp_path / "m"
    folder.mkdir()
    (folder / "map.toml").write_text('[map]\nname = "m"\nlane_widht = 3.5\n')
    with pytest.raises(
        MapError, match=r"map.toml: unknown key 'map.lane_widht'; allowed keys: \['curve_res"
    ):
        read_config(folder)
    (folder / "map.toml").write_text('[map]\nname = "m"\nlane_width = 30\n')
    with pytest.raises(
        MapError, match=r"map.toml: key 'map.lane_width' = 30: .*; allowed range \[2.5, 5.0\]"
    ):
        read_config(folder)
    (folder / "map.toml").write_text('[map]\nname = "m"\nlane_pattern = "2+2"\n')
    with pytest.raises(MapError, match=r"'map.lane_pattern' = '2\+2': Input should be 'none'"):
        read_config(folder)
    (folder / "map.toml").write_text('[map]\nlane_width = 3.5\n')
    with pytest.raises(MapError, match=r"missing key 'map.name' \(the map's name"):
        read_config(folder)
    (folder / "map.toml").write_text('[map]\nname = "m"\nlanes_per_direction = "2"\n')
    with pytest.raises(MapError, match=r"'map.lanes_per_direction' = '2': Input should be a valid"):
        read_config(folder)
    (folder / "map.toml").write_text('[map]\nname = "m"\n')
    with pytest.raises(MapError, match=r"alignment\.toml: alignment file not found"):
        build(folder)


def test_authors_planar_formula_reproduces_the_csv_columns() -> None:
    from sim.world.geo import authors_xy

    rows = list(csv.DictReader((M62 / "evaluation_curves.csv").open()))
    for r in rows:
        x, y = authors_xy(float(r["start_lat"]), float(r["start_lon"]))
        # the csv rounds to the metre
        assert float(x) == pytest.approx(float(r["start_x_abs"]), abs=1.0)
        assert float(y) == pytest.approx(float(r["start_y_abs"]), abs=1.0)


def test_generated_roads_are_designed_as_roads_and_reproducible(tmp_path: Path) -> None:
    from sim.config.errors import MapError
    from sim.mapbuild.generate import random_alignment
    from sim.mapbuild.recipe import Recipe
    from sim.world.road import Road

    recipe = Recipe(seed=11, radius_min=150.0, radius_max=600.0, lane_width_min=2.75)
    a, width = random_alignment(recipe, "g")
    b, _ = random_alignment(recipe, "g")
    assert a == b  # the seed is the road
    assert 2.75 <= width <= 3.75 and abs(width * 20 - round(width * 20)) < 1e-9
    arcs = [e for e in a.elements if e.kind == "arc"]
    assert arcs and all(150.0 - 1e-9 <= 1 / abs(e.curv_start) <= 600.0 + 1e-9 for e in arcs)
    assert all(e.length >= 50.0 - 1e-9 for e in arcs)  # RAL: arcs of 50 m or more
    for e in (e for e in a.elements if e.kind == "spiral"):  # A = R / sqrt(3): length R / 3
        k = max(abs(e.curv_start), abs(e.curv_end))
        assert e.length == pytest.approx(1.0 / (3.0 * k))
    assert main(["map", "generate", "--seed", "11", "--radius-min", "150", "--radius-max",
                 "600", "--lane-width-min", "2.75", "-o", str(tmp_path / "g")]) == 0  # fmt: skip
    road = Road.from_net(tmp_path / "g" / "g.net.xml", cache=False)
    assert road.lane_width == pytest.approx(width)
    assert road.length == pytest.approx(a.length, rel=0.01)
    assert 1.0 / np.abs(road.curvature).max() >= 150.0 - width  # the inner lane edge of R
    with pytest.raises(MapError, match=r"radius_min 700\.0 > radius_max 600\.0"):
        Recipe(radius_min=700.0, radius_max=600.0).check("here")
    # a recipe out of range leaves no folder behind
    assert main(["map", "generate", "--radius-min", "8", "-o", str(tmp_path / "tight")]) == 2
    assert not (tmp_path / "tight").exists()


def test_the_shipped_suite_spans_what_it_says() -> None:
    from sim.mapbuild.generate import read_suite

    roads = read_suite(ROOT / "maps" / "suite" / "suite.toml")
    assert len(roads) >= 20
    for name, _ in roads:
        assert (ROOT / "maps" / "suite" / name / f"{name}.net.xml").is_file()
    recipes = [r for _, r in roads]
    assert min(r.radius_min for r in recipes) <= 100 and max(r.radius_max for r in recipes) >= 2000
    assert min(r.lane_width_min for r in recipes) <= 2.75
    assert max(r.lane_width_max for r in recipes) >= 3.75
    assert {r.lanes_per_direction for r in recipes} == {1, 2}


@given(st.floats(100.0, 1e5), st.floats(100.0, 10000.0))
def test_road_pieces_end_at_the_roads_length_to_the_bit(length: float, edge_length: float) -> None:
    """``map generate --seed 3`` once failed on its own file: ``length * n / n`` rounded
    past the alignment's end."""
    from sim.mapbuild.xodr import split_stations

    bounds = split_stations(length, edge_length)
    assert bounds[0] == 0.0 and bounds[-1] == length
    assert all(b > a for a, b in itertools.pairwise(bounds))


def test_the_seeds_that_failed_on_their_own_alignment_build(tmp_path: Path) -> None:
    from sim.mapbuild.build import generate
    from sim.mapbuild.recipe import Recipe

    assert generate(tmp_path / "g3", Recipe(seed=3)).exists()


def test_netconvert_is_bounded_and_its_own_error_line_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A file netconvert rejects: its "Error: ..." line, not "Quitting (on error)."; a run
    past the time bound is stopped and named (the bound made tiny here)."""
    import sim.mapbuild.netconvert as netconvert_mod
    from sim.mapbuild.netconvert import import_net

    bad = tmp_path / "g.xodr"
    bad.write_text("<OpenDRIVE><header/></OpenDRIVE>")  # XML, but not OpenDRIVE enough
    with pytest.raises(MapError, match=r"g\.xodr: Error: Attribute 'revMajor' is missing"):
        import_net(bad, tmp_path / "out")
    bad.write_text("garbage")
    with pytest.raises(MapError, match=r"g\.xodr: not XML"):
        import_net(bad, tmp_path / "out")
    monkeypatch.setattr(netconvert_mod, "NETCONVERT_TIMEOUT", 1e-3)
    src = S_CURVE_NET.with_name("s_curve.xodr")
    with pytest.raises(MapError, match=r"s_curve\.xodr ran past 0\.001 s and was stopped"):
        import_net(src, tmp_path / "slow")


def test_suite_names_stay_inside_the_output_and_names_are_escaped(tmp_path: Path) -> None:
    from sim.mapbuild.build import generate
    from sim.mapbuild.generate import read_suite
    from sim.mapbuild.recipe import Recipe
    from sim.mapbuild.xodr import escape

    for name in ("../x", "/abs", "a/b", "..", "", "we\"ird"):
        f = tmp_path / "s.toml"
        f.write_text(f'[[road]]\nname = {json.dumps(name)}\nseed = 1\n')
        with pytest.raises(MapError, match="allowed a folder name"):
            read_suite(f)
    f.write_text('[[road]]\nname = "a"\nseed = 1\n[[road]]\nname = "a"\nseed = 2\n')
    with pytest.raises(MapError, match="given twice"):
        read_suite(f)
    assert escape('a"b<c>&\n\x01') == "a&quot;b&lt;c&gt;&amp;&#10;"
    # a folder named with a quote makes a map whose files read back
    net = generate(tmp_path / 'we"ird', Recipe(seed=5, length=1000.0))
    assert Road.from_net(net, cache=False).length > 900.0


@pytest.mark.parametrize(
    ("edit", "why"),
    [
        (('<geometry s="0"', '<geometry s="nan"'), r"geometry s='nan': a finite number"),
        (('hdg="', 'hdg="1e10" x-hdg="'), r"hdg='1e10' rad: more than 16 turns"),
        (('b="0" c="0" d="0"/>', 'b="-0.05" c="0" d="0"/>'), "goes negative"),
        (('length="', 'length="-1" x-length="'), "a positive number"),
        # a road of 136,000 km: once built, resampled at 1 m to gigabytes (the fuzz found it)
        (('length="', 'length="136120998.0" x-length="'), "up to 1e\\+06"),
        ((' x="', ' x="1e12" x-x="'), "beyond 2e\\+07 m from the origin"),
        # within the road: a geometry before its start, or running 1000 km past its end
        (('<geometry s="199.862905649"', '<geometry s="-1e9"'), r"s='-1e9': outside the road's"),
        (('length="146.666666667"><spiral', 'length="999000"><spiral'), "past the road's length"),
        # a curvature of 1e6 1/m made a kink; an arc of 66 turns spun netconvert for minutes
        (('curvEnd="0.00227272727272728"', 'curvEnd="1e6"'), r"curvEnd='1e6': allowed .* 1/m"),
        (('<arc curvature="0.00227272727272727"', '<arc curvature="0.5"'), "turns 8 times"),
    ],
)
def test_an_opendrive_file_with_broken_geometry_is_refused_before_netconvert(
    edit: tuple[str, str], why: str, tmp_path: Path
) -> None:
    """netconvert dropped a NaN arc and reported a straight road, made a 48 deg/m kink
    of a heading of 1e10 and took a lane width that goes negative, all without a word."""
    from sim.mapbuild.netconvert import import_net

    text = S_CURVE_NET.with_name("s_curve.xodr").read_text()
    assert edit[0] in text
    bad = tmp_path / "bad.xodr"
    bad.write_text(text.replace(*edit, 1))
    with pytest.raises(MapError, match=why):
        import_net(bad, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_lane_width_counts_only_within_its_lane_section() -> None:
    """A lane that opens from 0 to 3.5 m over its 100 m section (a merge, an exit) is a
    cubic that turns negative 50 m past its section's end, where the next section's width
    applies: accepted (esmini's highway_exit and multi_lanesections were refused). The
    same cubic left to run to the road's end is refused, naming the lane and stations."""
    import tempfile

    from sim.mapbuild.opendrive_checks import check_xodr

    c, d = 3.0 * 3.5 / 100.0**2, -2.0 * 3.5 / 100.0**3
    opening = f'<width sOffset="0" a="0" b="0" c="{c!r}" d="{d!r}"/>'
    constant = '<width sOffset="0" a="3.5" b="0" c="0" d="0"/>'

    def road(second_section: bool) -> str:
        sec = (f'<laneSection s="100"><right><lane id="-1" type="driving">{constant}</lane>'
               "</right></laneSection>") if second_section else ""  # fmt: skip
        return (
            '<?xml version="1.0"?><OpenDRIVE><header revMajor="1" revMinor="4"/>'
            '<road id="7" length="300" junction="-1"><planView><geometry s="0" x="0" y="0" '
            'hdg="0" length="300"><line/></geometry></planView><lanes><laneSection s="0">'
            f'<right><lane id="-1" type="driving">{opening}</lane></right></laneSection>{sec}'
            "</lanes></road></OpenDRIVE>"
        )

    with tempfile.TemporaryDirectory() as tmp:
        good, bad = Path(tmp) / "good.xodr", Path(tmp) / "bad.xodr"
        good.write_text(road(True))
        bad.write_text(road(False))
        check_xodr(good)
        with pytest.raises(MapError, match=r"road '7' lane -1 width .* goes negative \(-\d"
                           r".* m; allowed down to -0.01 m, read as 0\) within its section at "
                           r"s = 0-300 m"):  # fmt: skip
            check_xodr(bad)


@pytest.mark.parametrize(("a", "ok"), [(-0.0018, True), (-0.0099, True), (-0.0101, False)])
def test_a_lane_width_within_a_centimetre_of_zero_is_zero(a: float, ok: bool) -> None:
    """A surveyed road's lane width record of -1.8 mm (rounding) was refused as "-0.00 m":
    within WIDTH_TOLERANCE it is zero; beyond, the message shows the value's digits."""
    import tempfile

    from sim.mapbuild.opendrive_checks import WIDTH_TOLERANCE, check_xodr

    assert WIDTH_TOLERANCE == 0.01
    text = (
        '<?xml version="1.0"?><OpenDRIVE><header revMajor="1" revMinor="4"/>'
        '<road id="3" length="100" junction="-1"><planView><geometry s="0" x="0" y="0" '
        'hdg="0" length="100"><line/></geometry></planView><lanes><laneSection s="0">'
        f'<right><lane id="-1" type="driving"><width sOffset="0" a="{a!r}" b="0" c="0" d="0"/>'
        "</lane></right></laneSection></lanes></road></OpenDRIVE>"
    )
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "survey.xodr"
        f.write_text(text)
        if ok:
            check_xodr(f)
        else:
            with pytest.raises(MapError, match=r"goes negative \(-0\.0101 m; allowed down to "):
                check_xodr(f)

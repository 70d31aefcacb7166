"""The map design's geometry (sim/mapbuild/design.py), OpenDRIVE output
(sim/mapbuild/xodr.py) and the Main Road 62 reconstruction (sim/mapbuild/m62.py)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import pytest

from sim.mapbuild.design import (
    MIN_ARC_LENGTH,
    Curve,
    DesignError,
    build,
    deflection,
    intersect,
    spiral_length_for,
    tangent_length,
)
from sim.mapbuild.m62 import M62Design, design_m62, read_evaluation_curves
from sim.mapbuild.xodr import split_stations, to_xodr
from tests.conftest import ROOT

TM = "+proj=tmerc +lat_0=0 +lon_0=0 +k=1 +x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs"


def test_geometry_known_answers() -> None:
    assert deflection(0.0, math.pi / 2) == pytest.approx(math.pi / 2)
    assert deflection(3.0, -3.0) == pytest.approx(2 * math.pi - 6.0)  # the short way round
    p, t, r = intersect((0.0, 0.0), 0.0, (10.0, -5.0), math.pi / 2)
    assert p == pytest.approx((10.0, 0.0)) and t == pytest.approx(10.0) and r == pytest.approx(5.0)
    with pytest.raises(DesignError, match="parallel"):
        intersect((0.0, 0.0), 0.0, (0.0, 1.0), 0.0)
    # a circular curve without spirals: T = R tan(delta / 2); spirals lengthen it
    assert tangent_length(300.0, 1e-9, math.pi / 2) == pytest.approx(300.0, rel=1e-6)
    assert tangent_length(300.0, 100.0, math.pi / 2) > 300.0
    # the arc keeps at least MIN_ARC_LENGTH where the spirals allow it
    r, delta = 400.0, 0.6
    assert r * delta - spiral_length_for(r, delta) >= MIN_ARC_LENGTH - 1e-9


def test_a_right_angle_curve_turns_by_its_deflection_at_its_radius() -> None:
    align = build("t", TM, (0.0, 0.0), [Curve((1000.0, 0.0), 300.0)], (1000.0, 1000.0), 0.01)
    smp = align.sample(1.0)
    assert smp.hdg[-1] - smp.hdg[0] == pytest.approx(math.pi / 2, abs=1e-9)
    assert max(abs(k) for k in smp.kappa) == pytest.approx(1.0 / 300.0, rel=1e-9)
    assert (smp.x[-1], smp.y[-1]) == pytest.approx((1000.0, 1000.0), abs=1e-6)
    with pytest.raises(DesignError, match=r"overlaps|overruns|needs"):
        build("t", TM, (0.0, 0.0), [Curve((100.0, 0.0), 3000.0)], (100.0, 100.0), 0.01)


def test_opendrive_output_is_valid_xml_with_the_speed_in_kmh() -> None:
    align = build("a & b", TM, (0.0, 0.0), [Curve((800.0, 0.0), 400.0)], (800.0, 800.0), 0.01)
    text = to_xodr(align, 3.5, 500.0, speed_limit=90.0, lanes=2)
    root = ET.fromstring(text)
    roads = root.findall("road")
    assert len(roads) == len(split_stations(align.length, 500.0)) - 1
    assert root.find("header").get("name") == "a & b"  # escaped in the file
    assert {s.get("max") for s in root.iter("speed")} == {"90"}
    assert {s.get("unit") for s in root.iter("speed")} == {"km/h"}
    lanes = roads[0].find("lanes/laneSection")
    assert len(lanes.findall("left/lane")) == 2 and len(lanes.findall("right/lane")) == 2
    total = sum(float(r.get("length")) for r in roads)
    assert total == pytest.approx(align.length, abs=1e-6)


@pytest.mark.slow
def test_the_m62_reconstruction_passes_through_its_evaluation_curves() -> None:
    curves = read_evaluation_curves(ROOT / "maps" / "m62" / "evaluation_curves.csv")
    assert [c.number for c in curves] == list(range(1, 11))
    align = design_m62(curves, M62Design())
    assert align.length == pytest.approx(M62Design().route_length, rel=0.05)
    smp = align.sample(5.0)
    assert max(abs(k) for k in smp.kappa) <= M62Design().max_abs_curvature + 1e-9

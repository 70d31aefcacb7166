"""Endings that mean what they say: constructed runs on nets built here (plain netconvert
of nodes and edges), each with the ending it must give.

| run | ending |
|---|---|
| drifts left into the lane of the same direction beside it | ``left_lane`` |
| in the left lane, drifts right into the lane beside it | ``left_lane`` |
| drifts right over the road's edge | ``left_road`` |
| a lane widening from 3.5 m to 12 m: it drifts as far as the wide lane allows | ``left_road`` |
| loops in a 16 m lane (a junction's width): its station runs back | ``wrong_way`` |
| slides (0.3 rad at 25 m/s) | ``beyond_grip`` |
| keeps its lane | ``completed`` |

For each: ``end_reason``, the printed line and the record's last step agree; the record
ends at the first step the ending held.
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim.config import scenario as scenario_io
from sim.mapbuild.netconvert import netconvert_binary
from sim.run.assemble import setup
from sim.run.loop import Simulation
from sim.run.metrics import end_line, evaluate
from sim.run.step import BACK_TOLERANCE
from tests.sim.run.test_loop import _Steady

BODY = 0.9  # [m] half the default body's width


def _net(folder: Path, edges: list[tuple[str, float, int, float]]) -> Path:
    """A straight road along +x of ``(id, length, lanes, lane width)`` edges, built by
    netconvert; lanes spread about the edge's line (their centre line does not jump)."""
    folder.mkdir(parents=True, exist_ok=True)
    xs = np.concatenate(([0.0], np.cumsum([e[1] for e in edges])))
    nodes = "".join(f'<node id="n{i}" x="{x:g}" y="0"/>' for i, x in enumerate(xs))
    ways = "".join(
        f'<edge id="{eid}" from="n{i}" to="n{i + 1}" numLanes="{lanes}" width="{width:g}" '
        'speed="30" spreadType="center"/>'
        for i, (eid, _, lanes, width) in enumerate(edges)
    )
    (folder / "r.nod.xml").write_text(f"<nodes>{nodes}</nodes>")
    (folder / "r.edg.xml").write_text(f"<edges>{ways}</edges>")
    net = folder / "r.net.xml"
    subprocess.run(
        [netconvert_binary(), "-n", str(folder / "r.nod.xml"), "-e", str(folder / "r.edg.xml"),
         "-o", str(net), "--no-turnarounds", "true"],
        check=True, capture_output=True,
    )  # fmt: skip
    return net


def _drive(
    net: Path, edges: list[str], command: float, lane: int = 0, speed: float = 25.0,
    start: float = 20.0, **vehicle: Any,
) -> tuple[Any, Any, dict[str, Any]]:  # fmt: skip
    sc = scenario_io.from_dict(
        {
            "name": "ending",
            "route": {"map": str(net), "edges": edges, "lane": lane, "start": start},
            "speed": {"value": speed},
            "planner": {"kind": "midlane"},
            "controller": {"kind": "pure_pursuit"},
            "vehicle": {"model": "kinematic", **vehicle},
        },
        net.parent / "s.toml",
    )
    s = setup(sc, controller=_Steady(command))
    r = Simulation(
        s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor,
        dt=sc.dt, route=sc.route, speed=sc.speed,
    ).run()  # fmt: skip
    return r, s, evaluate(r, s.road)


def _agrees(r: Any, m: dict[str, Any], reason: str) -> None:
    assert m["end_reason"] == reason
    line = end_line(m)
    if reason == "completed":
        assert line.startswith("completed at ")
    else:
        assert line.startswith("stopped at ") and m["end_station_m"] == pytest.approx(r.s[-1])
    if reason in ("left_lane", "left_road"):  # wholly out: every corner beyond the border
        assert m["end_border_distance_m"] < 0.0 and "beyond the border" in line
    assert m.get("left_road", 0) == int(reason == "left_road")


@pytest.fixture(scope="module")
def nets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("endings")
    return {
        "two_lanes": _net(root / "two", [("a", 800.0, 2, 3.5)]),
        "one_lane": _net(root / "one", [("a", 800.0, 1, 3.5)]),
        "widens": _net(root / "widens", [("a", 200.0, 1, 3.5), ("b", 600.0, 1, 12.0)]),
        "wide": _net(root / "wide", [("a", 400.0, 1, 16.0)]),
    }


def _first_out(r: Any, s: Any) -> None:
    """The record ends at the first step the body was wholly out of its lane."""
    out = np.abs(r.d) > s.road.half_width_at(r.s) + BODY
    assert out[-1] and not out[:-1].any()


@pytest.mark.slow
def test_a_car_in_the_lane_beside_it_has_left_its_lane_not_the_road(nets: dict[str, Path]) -> None:
    r, s, m = _drive(nets["two_lanes"], ["a"], 0.004, lane=0)
    assert s.road.left_kind == "same_direction"
    _agrees(r, m, "left_lane")
    _first_out(r, s)
    assert r.d[-1] > 0.0  # into lane 1
    # the road edge is further right: the road's edge distance is positive throughout
    assert m["min_road_edge_distance_m"] > 0.0
    r, s, m = _drive(nets["two_lanes"], ["a"], -0.004, lane=1)  # lane 1, drifting right
    _agrees(r, m, "left_lane")
    _first_out(r, s)
    assert r.d[-1] < 0.0


@pytest.mark.slow
def test_a_car_over_the_road_edge_has_left_the_road(nets: dict[str, Path]) -> None:
    r, s, m = _drive(nets["one_lane"], ["a"], -0.004)
    _agrees(r, m, "left_road")
    _first_out(r, s)


@pytest.mark.slow
def test_a_lane_that_widens_is_judged_by_its_width_where_the_car_is(nets: dict[str, Path]) -> None:
    # drifting right from s = 150 m at 25 m/s on R = 675 m: 2.65 m off (a 3.5 m lane's
    # limit) at s = 210 m, where the lane is 12 m wide (its limit 6.9 m, at s = 246 m)
    narrow, _, mn = _drive(nets["one_lane"], ["a"], -0.004, start=150.0)
    wide, sw, mw = _drive(nets["widens"], ["a", "b"], -0.004, start=150.0)
    _agrees(narrow, mn, "left_road")
    _agrees(wide, mw, "left_road")
    _first_out(wide, sw)
    assert narrow.s[-1] == pytest.approx(210.0, abs=3.0)
    assert wide.s[-1] > 230.0 and abs(wide.d[-1]) > 6.0 + BODY


@pytest.mark.slow
def test_a_car_that_loops_drives_the_wrong_way(nets: dict[str, Path]) -> None:
    # 0.5 rad at 3 m/s: a circle of 5 m, 1.8 m/s^2; in a 16 m lane the body stays in it
    # while the station runs back
    r, _, m = _drive(nets["wide"], ["a"], 0.5, speed=3.0, start=50.0)
    _agrees(r, m, "wrong_way")
    assert np.abs(r.d).max() < 8.0 + BODY  # never wholly out of its lane
    ahead = np.maximum.accumulate(r.s)
    back = r.s < ahead - BACK_TOLERANCE
    assert back[-1] and not back[:-1].any()  # cut at the first step it ran back


@pytest.mark.slow
@pytest.mark.parametrize(("command", "reason"), [(0.3, "beyond_grip"), (0.0, "completed")])
def test_a_slide_and_a_kept_lane(nets: dict[str, Path], command: float, reason: str) -> None:
    r, _, m = _drive(nets["one_lane"], ["a"], command)
    _agrees(r, m, reason)


def _no_null(metrics: dict[str, Any]) -> None:
    """Every number finite, nothing None, in the run's figures and each curve's."""
    for table in (metrics, *metrics.get("curves", [])):
        for key, value in table.items():
            assert value is not None, key
            if isinstance(value, float):
                assert np.isfinite(value), key


@pytest.mark.slow
def test_every_metric_is_finite_or_absent(nets: dict[str, Path]) -> None:
    from sim.run.metrics import finite_or_absent

    for net, command, lane in ((nets["one_lane"], -0.004, 0), (nets["two_lanes"], 0.004, 0)):
        _, _, m = _drive(net, ["a"], command, lane=lane)  # off the road, in the lane beside
        _no_null(m)
        assert "end_friction_use" not in m  # it applies to a slide only
    sc = scenario_io.from_dict(
        {"name": "one", "route": {"map": str(nets["one_lane"]), "edges": ["a"], "start": 20.0},
         "planner": {"kind": "midlane"}, "controller": {"kind": "pure_pursuit"}},
        nets["one_lane"].parent / "s.toml",
    )  # fmt: skip
    s = setup(sc)
    sim = Simulation(
        s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor,
        dt=sc.dt, route=sc.route, speed=sc.speed,
    )  # fmt: skip
    sim.advance(1)  # a run that ends at its first step
    m = evaluate(sim.result(), s.road)
    _no_null(m)
    assert m["steps"] == 1 and "unmeasured" not in m
    # what could not be computed is left out and said
    said = finite_or_absent({"a": 1.0, "b": float("nan"), "c": None, "curves": [
        {"number": 2, "x": float("inf"), "y": 0.5}]})  # fmt: skip
    assert said == {"a": 1.0, "curves": [{"number": 2, "y": 0.5}], "unmeasured": {
        "b": said["unmeasured"]["b"], "curves.2.x": said["unmeasured"]["curves.2.x"]}}  # fmt: skip
    assert said["unmeasured"]["b"] == "nan over the steps it covers: not a number to report"


def test_the_summary_says_what_was_not_measured_and_prints_n_a() -> None:
    from sim.run.runner import summary_table

    m = {"curves": [], "steps": 3, "unmeasured": {"min_border_distance_m": "nan: why"}}
    text = summary_table(m)
    assert "n/a" in text and "not measured: min_border_distance_m (nan: why)" in text

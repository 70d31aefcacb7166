"""CommonRoad in and out (sim/ecosystem/commonroad.py): lanelet scenarios written by
commonroad-io itself are imported and driven; scenarios and runs are exported, read back
by commonroad-io and checked against CommonRoad's schema and its drivability checker."""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim.cli import main
from sim.config.errors import MapError, UserError
from sim.config.scenario import load
from sim.ecosystem.commonroad import (
    commonroad_xsd,
    export_commonroad,
    import_commonroad,
    schema_errors,
)
from sim.run.runner import run_scenario
from sim.world.road import Road

ROOT = Path(__file__).resolve().parents[3]
WIDTH = 3.5


# -- lanelet scenarios written with commonroad-io ------------------------------------------
def _normals(c: np.ndarray) -> np.ndarray:
    t = np.gradient(c, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return np.column_stack((-t[:, 1], t[:, 0]))


def centre_line(pieces: list[tuple[float, float]], spacing: float = 1.0) -> np.ndarray:
    """A centre line of (length [m], curvature [1/m]) pieces from (0, 0) heading east."""
    pts, x, y, h = [(0.0, 0.0)], 0.0, 0.0, 0.0
    for length, k in pieces:
        for _ in range(round(length / spacing)):
            h_mid = h + 0.5 * k * spacing
            x, y, h = x + spacing * math.cos(h_mid), y + spacing * math.sin(h_mid), h + k * spacing
            pts.append((x, y))
    return np.asarray(pts)


def write_commonroad(
    path: Path,
    centre: np.ndarray,
    neighbour: str = "none",
    per_lanelet: int = 100,
    start: float = 10.0,
    goal: float | None = None,
    speed: float = 20.0,
    across: float = 0.0,
    goal_lanelet: int | None = None,
    width_at: Any = None,
) -> dict[str, list[int]]:
    """A CommonRoad file of one lane (lanelets of ``per_lanelet`` points) with an optional
    left neighbour ("same" direction or "oncoming"), and a planning problem from station
    ``start`` to ``goal``, through commonroad-io's own classes and writer."""
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
    from commonroad.common.util import Interval
    from commonroad.geometry.shape import Rectangle
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
    from commonroad.scenario.lanelet import Lanelet, LaneletNetwork, LaneletType
    from commonroad.scenario.scenario import Scenario, ScenarioID
    from commonroad.scenario.state import CustomState, InitialState

    TYPE = {LaneletType.COUNTRY}
    n = len(centre)
    nrm = _normals(centre)
    s_c = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(centre, axis=0).T))))
    w = np.full(n, WIDTH) if width_at is None else np.asarray(width_at(s_c), dtype=float)
    left, right = centre + 0.5 * w[:, None] * nrm, centre - 0.5 * w[:, None] * nrm
    outer = centre + 1.5 * WIDTH * nrm
    cuts = sorted({*range(0, n - 1, per_lanelet - 1), n - 1})
    ego = [10 + k for k in range(len(cuts) - 1)]
    side = [500 + k for k in range(len(cuts) - 1)]
    lanelets = []
    for k, (a, b) in enumerate(itertools.pairwise(cuts)):
        sl = slice(a, b + 1)
        adj: dict[str, Any] = {}
        if neighbour != "none":
            adj = {"adjacent_left": side[k], "adjacent_left_same_direction": neighbour == "same"}
        lanelets.append(
            Lanelet(
                left[sl], centre[sl], right[sl], ego[k],
                predecessor=[ego[k - 1]] if k else None,
                successor=[ego[k + 1]] if k + 1 < len(ego) else None, lanelet_type=TYPE, **adj,
            )
        )  # fmt: skip
        mid = 0.5 * (left[sl] + outer[sl])
        if neighbour == "same":
            lanelets.append(
                Lanelet(
                    outer[sl], mid, left[sl], side[k],
                    predecessor=[side[k - 1]] if k else None,
                    successor=[side[k + 1]] if k + 1 < len(ego) else None,
                    adjacent_right=ego[k], adjacent_right_same_direction=True,
                    lanelet_type=TYPE,
                )
            )  # fmt: skip
        elif neighbour == "oncoming":
            lanelets.append(
                Lanelet(
                    left[sl][::-1], mid[::-1], outer[sl][::-1], side[k],
                    predecessor=[side[k + 1]] if k + 1 < len(ego) else None,
                    successor=[side[k - 1]] if k else None,
                    adjacent_left=ego[k], adjacent_left_same_direction=False,
                    lanelet_type=TYPE,
                )
            )  # fmt: skip
    scenario = Scenario(0.1, ScenarioID(country_id="ZAM", map_name="Test", map_id=1))
    scenario.add_objects(LaneletNetwork.create_from_lanelet_list(lanelets))
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(centre, axis=0).T))))
    at = int(np.searchsorted(s, start))
    heading = math.atan2(*(centre[at + 1] - centre[at])[::-1])
    init = InitialState(
        position=centre[at] + across * nrm[at], orientation=heading, velocity=speed, yaw_rate=0.0,
        slip_angle=0.0, acceleration=0.0, time_step=0,
    )  # fmt: skip
    g = int(np.searchsorted(s, goal if goal is not None else s[-1] - 20.0))
    goal_state = CustomState(
        time_step=Interval(0, 2000),
        position=Rectangle(10.0, WIDTH, center=centre[g] + across * nrm[g], orientation=0.0),
    )
    by_lanelet = {0: [goal_lanelet]} if goal_lanelet is not None else None
    problem = PlanningProblem(
        9000, init, GoalRegion([goal_state], lanelets_of_goal_position=by_lanelet)
    )
    writer = CommonRoadFileWriter(scenario, PlanningProblemSet([problem]), "test", "", "", set())
    with contextlib.redirect_stdout(io.StringIO()):
        writer.write_to_file(str(path), OverwriteExistingFile.ALWAYS)
    return {"ego": ego, "side": side if neighbour != "none" else []}


ROADS = {
    "curve": ([(150.0, 0.0), (250.0, 1 / 200.0), (150.0, 0.0)], "none"),
    "s_curve": ([(100.0, 0.0), (200.0, 1 / 250.0), (200.0, -1 / 250.0), (100.0, 0.0)], "none"),
    "two_lanes": ([(100.0, 0.0), (300.0, -1 / 300.0), (150.0, 0.0)], "same"),
    "oncoming": ([(100.0, 0.0), (300.0, 1 / 300.0), (150.0, 0.0)], "oncoming"),
}


@pytest.mark.parametrize("name", sorted(ROADS))
def test_commonroad_lanelet_roads_are_imported_and_the_midlane_baseline_keeps_its_lane(
    tmp_path: Path, name: str
) -> None:
    pieces, neighbour = ROADS[name]
    centre = centre_line(pieces)
    ids = write_commonroad(tmp_path / f"{name}.xml", centre, neighbour)
    done = import_commonroad(tmp_path / f"{name}.xml", tmp_path / "map")
    assert list(done.route) == ids["ego"]
    road = Road.from_net(done.net, cache=False)
    # the lane where the lanelets are: the centre line within 1 cm, the width from the bounds
    s, d = road.to_frenet(centre[:, 0], centre[:, 1])
    inside = (s > 1.0) & (s < road.length - 1.0)
    assert np.abs(d[inside]).max() < 0.01
    assert road.half_width.min() == pytest.approx(WIDTH / 2, abs=1e-3)
    length = float(np.sum(np.hypot(*np.diff(centre, axis=0).T)))
    assert road.length == pytest.approx(length, abs=0.5)
    kind = {"none": "none", "same": "same_direction", "oncoming": "oncoming"}[neighbour]
    assert road.left_kind == kind
    if neighbour != "none":  # the neighbour's centre line one lane width to the left
        _, d_left = road.to_frenet(road.opposite_x, road.opposite_y)
        assert np.median(d_left) == pytest.approx(WIDTH, abs=0.01)
    # the planning problem: start at 10 m, 20 m/s, to the goal
    sc = load(done.scenario)
    assert sc.route.start == pytest.approx(10.0, abs=0.5)
    assert sc.speed.value == pytest.approx(20.0)
    assert sc.route.stop == pytest.approx(road.length - 20.0, abs=1.0)
    out = run_scenario(sc)
    m = out.metrics
    assert m["end_reason"] == "completed"
    assert m["border_violation_ratio"] == 0.0
    assert m["min_border_distance_m"] > 0.5  # a 1.8 m car on a 3.5 m lane: 0.84 m centred


def _lanelet_xml(lid: int, centre: np.ndarray, predecessor: int) -> str:
    nrm = _normals(centre)

    def bound(points: np.ndarray) -> str:
        return "".join(f"<point><x>{x:.4f}</x><y>{y:.4f}</y></point>" for x, y in points)

    left, right = centre + 0.5 * WIDTH * nrm, centre - 0.5 * WIDTH * nrm
    return (
        f'<lanelet id="{lid}"><leftBound>{bound(left)}</leftBound>'
        f"<rightBound>{bound(right)}</rightBound>"
        f'<predecessor ref="{predecessor}"/></lanelet>'
    )


def test_the_route_takes_the_successor_branch_that_reaches_the_goal(tmp_path: Path) -> None:
    centre = centre_line([(300.0, 0.0)])
    path = tmp_path / "fork.xml"
    write_commonroad(path, centre, per_lanelet=101)  # lanelets 10, 11, 12 along x
    # a branch off lanelet 10 that bends away to the right, nowhere near the goal
    branch = centre_line([(100.0, -1 / 100.0)]) + centre[100]
    text = path.read_text()
    text = text.replace('<successor ref="11"/>', '<successor ref="77"/><successor ref="11"/>', 1)
    text = text.replace("<planningProblem", _lanelet_xml(77, branch, 10) + "<planningProblem")
    path.write_text(text)
    done = import_commonroad(path, tmp_path / "map")
    assert list(done.route) == [10, 11, 12]
    named = import_commonroad(path, tmp_path / "branch", lanelets=[10, 77])
    assert list(named.route) == [10, 77]
    assert "goal is not on the route" in " ".join(named.notes)
    with pytest.raises(MapError, match=r"fork.xml: --lanelets 10 -> 12: lanelet 12 is not a"):
        import_commonroad(path, tmp_path / "bad", lanelets=[10, 12])


def test_a_start_on_the_left_of_two_lanes_drives_that_lane(tmp_path: Path) -> None:
    centre = centre_line([(100.0, 0.0), (300.0, -1 / 300.0), (150.0, 0.0)])
    ids = write_commonroad(tmp_path / "two.xml", centre, "same", across=WIDTH)
    done = import_commonroad(tmp_path / "two.xml", tmp_path / "map")
    assert list(done.route) == ids["side"]  # the left lane's lanelets
    sc = load(done.scenario)
    assert sc.route.lane == 1  # SUMO's index of the left lane on the route's edges
    out = run_scenario(sc)
    at = int(
        np.searchsorted(
            np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(centre, axis=0).T)))), 10.0
        )
    )
    start = centre[at] + WIDTH * _normals(centre)[at]
    assert np.hypot(out.result.x[0] - start[0], out.result.y[0] - start[1]) < 0.05
    assert out.metrics["border_violation_ratio"] == 0.0


def test_a_goal_lanelet_stops_the_scenario_in_its_middle(tmp_path: Path) -> None:
    centre = centre_line([(500.0, 1 / 1000.0)])
    write_commonroad(tmp_path / "g.xml", centre, per_lanelet=101, goal_lanelet=12)
    text = (tmp_path / "g.xml").read_text()
    assert '<lanelet ref="12"/>' in text  # commonroad-io writes the goal as its lanelet
    sc = load(import_commonroad(tmp_path / "g.xml", tmp_path / "map").scenario)
    assert sc.route.stop == pytest.approx(250.0, abs=1.0)  # lanelet 12: 200-300 m


def test_a_repeated_vertex_is_no_crossing_and_force_replaces_only_the_imports_files(
    tmp_path: Path,
) -> None:
    import re

    centre = centre_line([(200.0, 1 / 300.0)])
    path = tmp_path / "src" / "dup.xml"
    path.parent.mkdir()
    write_commonroad(path, centre)
    text = path.read_text()
    for bound in ("leftBound", "rightBound"):  # lanelet 10's 6th point, twice
        m = re.search(rf"<lanelet id=\"10\">.*?<{bound}>(.*?)</{bound}>", text, re.S)
        assert m is not None
        points = re.findall(r"<point>.*?</point>", m.group(1), re.S)
        body = m.group(1).replace(points[5], points[5] + points[5], 1)
        text = text[: m.start(1)] + body + text[m.end(1) :]
    path.write_text(text)
    (tmp_path / "src" / "notes.txt").write_text("mine")
    done = import_commonroad(path, path.parent)  # into the source's own folder
    assert done.net.is_file() and path.is_file()
    with pytest.raises(MapError, match=r"dup.net.xml: exists; give --force"):
        import_commonroad(path, path.parent)
    import_commonroad(path, path.parent, force=True)
    assert (tmp_path / "src" / "notes.txt").read_text() == "mine" and path.is_file()


def test_what_the_import_leaves_out_it_says(tmp_path: Path) -> None:
    """A start near the route's end with the goal behind it drives to the end; obstacles,
    signs and a lanelet that narrows are named in notes."""
    centre = centre_line([(600.0, 1 / 400.0)])
    path = tmp_path / "notes.xml"
    write_commonroad(path, centre, per_lanelet=301, start=540.0, goal=50.0)
    text = path.read_text()
    text = text.replace("<planningProblem", '<staticObstacle id="7777"/><planningProblem', 1)
    path.write_text(text)
    done = import_commonroad(path, tmp_path / "map", lanelets=[11])  # 300-600 m
    said = " | ".join(done.notes)
    assert "the goal is not on the route ahead of the start: the scenario drives to the " \
        "route's end" in said
    assert "not imported: 1 obstacle(s) (every lane gets 100 km/h)" in said
    sc = load(done.scenario)
    assert sc.route.start == pytest.approx(240.0, abs=1.5)  # the file's vertex at 541 m
    assert sc.route.stop == pytest.approx(299.0, abs=0.5)
    out = run_scenario(sc)
    assert out.metrics["end_reason"] == "completed" and out.result.s[-1] > 295.0


def _bad(tmp_path: Path, name: str, edit: Any) -> Path:
    centre = centre_line([(200.0, 1 / 300.0)])
    path = tmp_path / f"{name}.xml"
    write_commonroad(path, centre)
    text = path.read_text()
    path.write_text(edit(text))
    return path


def _first_point(text: str, bound: str, lanelet: int = 11) -> str:
    """The text with lanelet ``lanelet``'s ``bound`` cut to its first point."""
    import re

    m = re.search(rf'<lanelet id="{lanelet}">.*?<{bound}>(.*?)</{bound}>', text, re.S)
    assert m is not None
    points = re.findall(r"<point>.*?</point>", m.group(1), re.S)
    return text.replace(m.group(1), points[0] + "\n", 1)


BAD_FILES = {
    "no_lanelets": (
        lambda t: __import__("re").sub(r"<lanelet id.*?</lanelet>\s*", "", t, flags=16),
        r"no_lanelets.xml: a CommonRoad file without lanelets",
    ),
    "one_point": (
        lambda t: _first_point(t, "leftBound"),
        r"one_point.xml: lanelet 11: its leftBound has 1 point\(s\); a bound needs at least 2",
    ),
    "crossing": (
        lambda t: (
            t.replace("<leftBound>", "<tmpBound>")
            .replace("</leftBound>", "</tmpBound>")
            .replace("<rightBound>", "<leftBound>")
            .replace("</rightBound>", "</leftBound>")
            .replace("<tmpBound>", "<rightBound>")
            .replace("</tmpBound>", "</rightBound>")
        ),
        r"crossing.xml: lanelet 10 at vertex 0: its bounds cross",
    ),
    "broken_route": (
        lambda t: t.replace('<successor ref="11"/>', ""),
        r"broken_route.xml: planning problem 9000: no chain of successors from lanelet 10 to "
        r"the goal's lanelet\(s\) \[11\]: the route breaks at lanelet 10 \(its successors: none\)",
    ),
    "not_commonroad": (
        lambda t: "<osm><node id='1'/></osm>",
        r"not_commonroad.xml: not a CommonRoad scenario \(its root element is <osm>",
    ),
    "not_xml": (lambda t: "lanelet 10 is here\x00", r"not_xml.xml: not XML"),
    "adjacency": (
        lambda t: t.replace(
            "<successor", '<adjacentRight ref="11" drivingDir="same"/><successor', 1
        ),
        r"adjacency.xml: lanelet 10 has lanelet 11 as its adjacentRight \(same direction\), "
        r"but lanelet 11's adjacentLeft is none: the two disagree",
    ),
    "nan_point": (
        lambda t: t.replace("<x>", "<x>nan", 1),
        r"nan_point.xml: lanelet 10 leftBound point 0 x: 'nan",
    ),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_a_bad_commonroad_file_is_named_with_its_lanelet_and_nothing_is_written(
    tmp_path: Path, name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    edit, message = BAD_FILES[name]
    path = _bad(tmp_path, name, edit)
    target = tmp_path / "out"
    with pytest.raises(MapError, match=message):
        import_commonroad(path, target)
    assert not target.exists()
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no stage left behind
    assert main(["map", "import", str(path), "-o", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err


# -- out --------------------------------------------------------------------------------------
def _read(path: Path) -> tuple[Any, Any]:
    from commonroad.common.file_reader import CommonRoadFileReader

    return CommonRoadFileReader(str(path)).open()


def test_a_scenario_exports_its_lanes_neighbours_and_planning_problem(tmp_path: Path) -> None:
    scen = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"
    out = tmp_path / "s.xml"
    done = export_commonroad(scen, out)
    assert schema_errors(out, commonroad_xsd()) == []
    scenario, problems = _read(out)
    road = Road.from_net(load(scen).map_path())
    net = scenario.lanelet_network
    ego = sorted((x for x in net.lanelets if x.lanelet_id < 100000), key=lambda x: x.lanelet_id)
    assert done.lanelets == len(net.lanelets) == 2 * len(ego)
    assert done.neighbours == "oncoming"
    # the ego lane's bounds are the road's borders (within the 2 m chords on its curves)
    left = np.vstack([x.left_vertices for x in ego])
    s, d = road.to_frenet(left[:, 0], left[:, 1])
    assert np.abs(d - road.half_width_at(s)).max() < 0.005
    for a, b in itertools.pairwise(ego):  # a chain of successors that meet
        assert b.lanelet_id in a.successor
        assert np.allclose(a.center_vertices[-1], b.center_vertices[0])
    for x in ego:  # each has its oncoming neighbour, and it has the ego as its left
        other = net.find_lanelet_by_id(x.adj_left)
        assert x.adj_left_same_direction is False and other.adj_left == x.lanelet_id
        assert np.allclose(other.left_vertices[::-1], x.left_vertices, atol=1e-3)
    (problem,) = problems.planning_problem_dict.values()
    px, py = road.to_xy([0.0], [0.0])
    assert np.allclose(problem.initial_state.position, [px[0], py[0]], atol=1e-3)
    assert problem.initial_state.velocity == pytest.approx(25.0)
    gx, gy = road.to_xy([road.length - 150.0], [0.0])
    assert np.allclose(problem.goal.state_list[0].position.center, [gx[0], gy[0]], atol=1e-3)
    with pytest.raises(UserError, match=r"s.xml: the file exists \(-o\); give --force"):
        export_commonroad(scen, out)


def test_an_export_is_the_same_bytes_whatever_the_hash_seed(tmp_path: Path) -> None:
    # the scenario's tags are a set of enums: written in one order, not the hash seed's
    scen = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"
    code = "import sys; from sim.ecosystem.commonroad import export_commonroad; "
    code += "export_commonroad(*sys.argv[1:])"
    made = []
    for seed in ("0", "1", "2", "3"):
        out = tmp_path / f"s{seed}.xml"
        env = {**os.environ, "PYTHONHASHSEED": seed}
        subprocess.run([sys.executable, "-c", code, str(scen), str(out)], env=env, check=True)
        made.append(out.read_bytes())
    assert all(m == made[0] for m in made)
    assert b"<lane_following/>\n    <oncoming_traffic/>\n    <two_lane/>" in made[0]


def test_a_run_exports_the_driven_body_as_the_egos_obstacle(tmp_path: Path) -> None:
    scen = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"
    run = tmp_path / "run"
    assert main(["-q", "run", str(scen), "-o", str(run)]) == 0
    out = tmp_path / "run.xml"
    assert main(["export", "commonroad", str(run), "-o", str(out)]) == 0
    scenario, _ = _read(out)
    (ego,) = scenario.dynamic_obstacles
    import pandas as pd

    f = pd.read_parquet(run / "timeseries.parquet")
    sc = json.loads((run / "scenario.json").read_text())
    assert ego.prediction.final_time_step == len(f) - 1
    assert ego.obstacle_shape.length == pytest.approx(sc["vehicle"]["length"])
    k = len(f) // 2
    ahead = 0.5 * sc["vehicle"]["length"] - sc["vehicle"]["rear_overhang"]
    expect = [f.x[k] + ahead * math.cos(f.yaw[k]), f.y[k] + ahead * math.sin(f.yaw[k])]
    assert np.allclose(ego.state_at_time(k).position, expect, atol=1e-3)
    assert scenario.dt == pytest.approx(0.05)


@pytest.mark.slow
def test_an_m62_slice_comes_back_from_commonroad_with_its_centre_line_and_metrics(
    tmp_path: Path,
) -> None:
    sc = load(ROOT / "scenarios" / "m62_midlane_pure_pursuit.toml")
    data = sc.model_dump()
    data["route"] = {
        **data["route"], "map": str(sc.map_path()), "start": 2500.0, "stop": 6500.0,
    }  # fmt: skip
    from sim.config.scenario import from_dict
    from sim.config.tomlio import dumps_toml

    (tmp_path / "slice.toml").write_text(dumps_toml(_plain(data)))
    slice_ = from_dict(data, tmp_path / "slice.toml")
    export_commonroad(tmp_path / "slice.toml", tmp_path / "m62.xml")
    back = import_commonroad(tmp_path / "m62.xml", tmp_path / "back")
    a, b = Road.from_net(sc.map_path()), Road.from_net(back.net, cache=False)
    _s, d = a.to_frenet(b.x, b.y)
    assert np.abs(d).max() < 0.05  # the same centre line within 5 cm
    again = load(back.scenario)  # its route begins on the lanelet where the car starts
    assert again.route.stop is not None
    for here, there in ((2500.0, again.route.start), (6500.0, again.route.stop)):
        assert np.hypot(*np.subtract(a.to_xy([here], [0.0]), b.to_xy([there], [0.0]))) < 0.01
    m1 = run_scenario(slice_).metrics
    m2 = run_scenario(again).metrics
    assert m1["end_reason"] == m2["end_reason"] == "completed"
    for key in SAME_METRICS:
        assert m2[key] == pytest.approx(m1[key], rel=0.01, abs=1e-6), key


#: the mid-lane baseline's summary metrics that the round trip keeps within 1 %; not the
#: maxima of millimetre quantities (the largest offset from the lane centre, ~1.7 cm, moves
#: by up to 1 mm) nor of single-step differences (raw jerk, steering rate: a few %)
SAME_METRICS = (
    "border_violation_ratio", "min_border_distance_m", "planned_min_border_distance_m",
    "rms_tracking_error_m", "max_lateral_accel_mps2", "planned_max_lateral_accel_mps2",
    "max_lateral_jerk_0p5s_mps3", "comfort_violation_ratio", "max_friction_use",
    "min_centre_line_distance_m", "min_road_edge_distance_m", "steps",
)  # fmt: skip


def _plain(data: dict[str, Any]) -> dict[str, Any]:
    """A dumped scenario without its None values (TOML has no null)."""
    if isinstance(data, dict):
        return {k: _plain(v) for k, v in data.items() if v is not None}
    if isinstance(data, list):
        return [_plain(v) for v in data]  # type: ignore[return-value]
    return data


# -- the drivability checker ------------------------------------------------------------------
def _leaves(run: Path, xml: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per step: ldmsim's body beyond its lane's borders; the drivability checker's road
    compliance (the body collides with the road boundary of the ego lane); and whether the
    body reaches past the route's ends (where the lanelets end and ldmsim's corridor does
    not)."""
    import commonroad_dc.pycrcc as pycrcc
    from commonroad_dc.boundary.boundary import create_road_boundary_obstacle

    from sim.ecosystem.source import read_source
    from sim.run.metrics import _margins, footprint_corners

    scenario, _ = _read(xml)
    _, boundary = create_road_boundary_obstacle(scenario, method="aligned_triangulation")
    (ego,) = scenario.dynamic_obstacles
    theirs = []
    for k in range(ego.prediction.final_time_step + 1):
        r = ego.occupancy_at_time(k).shape
        box = pycrcc.RectOBB(0.5 * r.length, 0.5 * r.width, r.orientation, *r.center)
        theirs.append(boundary.collide(box))
    src = read_source(run)
    d = src.driven
    assert d is not None
    left, right = _margins(d.x, d.y, d.yaw, src.vehicle, src.road)
    cx, cy = footprint_corners(d.x, d.y, d.yaw, src.vehicle)
    s, _ = src.road.to_frenet(cx.ravel(), cy.ravel())
    s = s.reshape(cx.shape)
    ends = (s.min(axis=1) < 0.0) | (s.max(axis=1) > src.road.length)
    return np.minimum(left, right) < 0.0, np.asarray(theirs), ends


@pytest.mark.slow
@pytest.mark.parametrize(
    "scenario", [*sorted(p.stem for p in (ROOT / "scenarios" / "smoke").glob("*.toml")), "failing"]
)
def test_the_drivability_checker_and_the_corridor_agree_on_the_steps_off_the_lane(
    tmp_path: Path, scenario: str
) -> None:
    if scenario == "failing":  # the LDM with twice driver 8's offsets: over the centre line
        path = tmp_path / "failing.toml"
        text = (ROOT / "scenarios" / "smoke" / "s_curve_ldm_pure_pursuit.toml").read_text()
        text = text.replace(
            "P = [[2.751, -2.949, 0.327], [-0.040, 0.460, -0.297], [-1.177, 1.340, -0.023]]",
            "P = [[5.5, -5.9, 0.65], [-0.08, 0.92, -0.6], [-2.35, 2.7, -0.05]]",
        ).replace("offset_limit = 1.25", "offset_limit = 2.0")
        text = text.replace("../../maps/", str(ROOT / "maps") + "/")
        path.write_text(text.split("[expect]")[0])
    else:
        path = ROOT / "scenarios" / "smoke" / f"{scenario}.toml"
    run = tmp_path / "run"
    assert main(["-q", "run", str(path), "-o", str(run)]) == 0
    xml = tmp_path / "run.xml"
    assert main(["export", "commonroad", str(run), "-o", str(xml), "--lanes", "ego"]) == 0
    ours, theirs, ends = _leaves(run, xml)
    keep = ~ends
    assert keep.sum() > 0.95 * keep.size
    flips = np.flatnonzero(np.diff(ours.astype(int))) + 0.5  # between two steps
    for k in np.flatnonzero((ours != theirs) & keep):  # only next to a change of ours
        assert flips.size and np.abs(flips - k).min() <= 1.0, (k, flips)
    if scenario == "failing":
        assert ours[keep].sum() > 50 and theirs[keep].sum() > 50
    else:
        assert not ours[keep].any() and not theirs[keep].any()


def test_an_exported_run_that_ended_early_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A run that slid off (a road of friction 0.05: ice) is exported as it drove, and both
    the command and the files say how it ended."""
    text = (ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml").read_text()
    text = text.replace("../../maps/", str(ROOT / "maps") + "/").split("[expect]")[0]
    scen = tmp_path / "ice.toml"
    scen.write_text(text + "\n[vehicle]\nfriction = 0.05\n")
    run = tmp_path / "run"
    assert main(["-q", "run", str(scen), "-o", str(run)]) == 0
    ended = json.loads((run / "metrics.json").read_text())["end_reason"]
    assert ended == "beyond_grip"
    capsys.readouterr()
    assert main(["export", "commonroad", str(run), "-o", str(tmp_path / "r.xml")]) == 0
    assert "note: the exported run ended early: beyond_grip" in capsys.readouterr().err
    assert 'source="ldmsim export commonroad run (the run ended: beyond_grip)"' in (
        tmp_path / "r.xml"
    ).read_text()
    assert main(["export", "openscenario", str(run), "-o", str(tmp_path / "x")]) == 0
    assert "ended early: beyond_grip" in capsys.readouterr().err
    (xosc,) = (tmp_path / "x").glob("*.xosc")
    assert 'name="ldmsim_run_ended" value="beyond_grip"' in xosc.read_text()


def test_an_import_writes_a_scenario_that_runs_as_written_and_says_what_it_fitted(
    tmp_path: Path,
) -> None:
    """A route shorter than the camera's view range, a goal 4 m past the start, a goal
    time shorter than a run and a start 0.9 m off the centre line, turned 9.5 deg: the
    scenario fits them (view range, stop, duration), runs as written, and the import
    says each in its notes and in the folder's notes file."""
    from sim.ecosystem.commonroad.to_sumo import IMPORT_CURVE_ACCEL, NOTES

    src = tmp_path / "short.xml"
    write_commonroad(src, centre_line([(90.0, 0.0)]), start=10.0, goal=14.0, speed=5.6,
                     across=0.9)  # fmt: skip
    text = src.read_text().replace("<intervalEnd>2000<", "<intervalEnd>2<")
    text = re.sub(
        r"(<orientation>\s*<exact>)([^<]*)(</exact>)",
        lambda m: f"{m[1]}{float(m[2]) + math.radians(9.5)!r}{m[3]}", text, count=1,
    )  # fmt: skip
    src.write_text(text)
    done = import_commonroad(src, tmp_path / "out")
    said = " | ".join(done.notes)
    assert "too short for the camera's 150 m view range: the scenario's sensor.view_range" in said
    assert "the goal is 4.0 m past the start, fewer than a run's 20 steps at 5.6 m/s" in said
    assert "the goal's last time step is 0.2 s after the start" in said
    assert "0.90 m off the lane's centre line and its heading 9.5 deg off the lane's" in said
    written = (tmp_path / "out" / NOTES).read_text().splitlines()
    assert written == [f"note: {n}" for n in done.notes]
    sc = load(done.scenario)
    assert sc.speed.curve_lateral_accel == IMPORT_CURVE_ACCEL
    assert sc.sensor.view_range < 90.0 and sc.route.duration == pytest.approx(1.0)
    assert run_scenario(sc).metrics["end_reason"] == "completed"  # as written


def test_a_route_too_short_to_drive_is_refused_with_its_length(tmp_path: Path) -> None:
    src = tmp_path / "tiny.xml"
    write_commonroad(src, centre_line([(24.0, 0.0)]), start=2.0, goal=None, speed=10.0)
    with pytest.raises(MapError, match=r"tiny.xml: the route is 24 m long from its start at 2 m"):
        import_commonroad(src, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_planning_problem_commonroad_io_cannot_read_names_the_format_version(
    tmp_path: Path,
) -> None:
    src = tmp_path / "old.xml"
    write_commonroad(src, centre_line([(300.0, 0.0)]))
    text = re.sub(r'commonRoadVersion="[^"]*"', 'commonRoadVersion="2018a"', src.read_text())
    text = re.sub(r"<velocity>\s*<exact>[^<]*</exact>", "<velocity><exact>2.4.1</exact>", text)
    src.write_text(text)
    said = r"planning problem .*the file declares format version '2018a', and commonroad-io reads"
    with pytest.raises(MapError, match=said + " 2018b, 2020a"):
        import_commonroad(src, tmp_path / "out")


def test_a_bound_offset_past_a_tight_turns_centre_has_its_loop_cut_out() -> None:
    """A lane 3.5 m wide with its neighbour beside it (the outer bound 5.25 m off the centre
    line) through a 90 deg turn of R = 4 m: the offset runs back past the turn's centre and
    crosses itself (the export of two imported junctions had such a lanelet); with the
    loop cut out the outline is a simple polygon, the bound keeps its vertex count, and a
    bound without a loop comes back as it is."""
    from sim.ecosystem.commonroad.export import simple, without_loops
    from sim.ecosystem.commonroad.lanelets import crossing

    c = centre_line([(20.0, 0.0), (2.0 * math.pi, 1 / 4.0), (20.0, 0.0)], spacing=0.5)
    n = _normals(c)
    inner, outer = c + 5.25 * n, c - 1.75 * n  # a left turn: its inside is on the left
    assert crossing(inner, outer)  # the raw offset crosses itself
    cut = without_loops(inner)
    assert cut.shape == inner.shape and crossing(cut, outer) == ""
    np.testing.assert_array_equal(without_loops(outer), outer)
    assert (cut[:30] == inner[:30]).all()  # far before the turn: untouched
    left, right = simple(inner, outer)
    np.testing.assert_array_equal(left, cut)
    np.testing.assert_array_equal(right, outer)


def test_a_lanelet_whose_outline_crosses_itself_is_refused_naming_it(tmp_path: Path) -> None:
    src = tmp_path / "fold.xml"
    write_commonroad(src, centre_line([(60.0, 0.0), (3.0, 1 / 1.2), (200.0, 0.0)]), start=5.0)
    with pytest.raises(MapError, match=r"fold.xml: lanelet \d+( at vertex \d+: its bounds cross"
                       r"|: its outline crosses itself \(Self-intersection)"):  # fmt: skip
        import_commonroad(src, tmp_path / "out")


def test_a_lanelet_that_widens_keeps_its_real_width_in_the_road(tmp_path: Path) -> None:
    """A lane 3.5 m wide that widens to 12 m (a junction's mouth): the SUMO lane has one
    width (its mean), and map.json's lane_widths give the road the real one at every
    station, so the corridor and the endings are judged against the lanelet's bounds."""
    src = tmp_path / "mouth.xml"

    def width(s: np.ndarray) -> np.ndarray:
        return np.interp(s, [0.0, 150.0, 250.0, 400.0], [3.5, 3.5, 12.0, 12.0])

    write_commonroad(src, centre_line([(400.0, 0.0)]), per_lanelet=400, width_at=width)
    done = import_commonroad(src, tmp_path / "out")
    road = Road.from_net(done.net, cache=False)
    s = np.array([50.0, 140.0, 200.0, 300.0, 380.0])
    np.testing.assert_allclose(road.half_width_at(s), 0.5 * width(s), atol=0.02)
    assert road.lane_width == pytest.approx(np.mean(width(np.arange(400.0))), abs=0.6)
    meta = json.loads(next((tmp_path / "out").glob("*.map.json")).read_text())
    assert len(meta["lane_widths"]["forward"]) >= 400  # every lanelet vertex
    assert "vary in width" in " | ".join(done.notes)  # the SUMO lane's one width is said



@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (('timeStepSize="0.1"', 'timeStepSize="0"'), r"timeStepSize = '0': allowed a number"),
        (('timeStepSize="0.1"', 'timeStepSize="nan"'), r"timeStepSize = 'nan'"),
        (('timeStepSize="0.1"', 'timeStepSize="-0.1"'), r"timeStepSize = '-0.1'"),
        (("<successor ref=\"11\"/>", "<successor ref=\"10\"/>"), r"lanelet 10 is its own succ"),
    ],
)
def test_an_import_checks_its_timing_and_links_as_run_checks_a_scenario(
    tmp_path: Path, edit: tuple[str, str], match: str
) -> None:
    src = tmp_path / "bad.xml"
    write_commonroad(src, centre_line([(300.0, 0.0)]))
    text = src.read_text()
    assert edit[0] in text, edit[0]
    src.write_text(text.replace(*edit, 1))
    with pytest.raises(MapError, match=match):
        import_commonroad(src, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_nan_initial_orientation_is_said(tmp_path: Path) -> None:
    src = tmp_path / "o.xml"
    write_commonroad(src, centre_line([(300.0, 0.0)]))
    src.write_text(re.sub(r"(<orientation>\s*<exact>)[^<]*(</exact>)", r"\1nan\2",
                          src.read_text(), count=1))  # fmt: skip
    done = import_commonroad(src, tmp_path / "out")
    assert "no finite orientation: the scenario starts along the lane" in " | ".join(done.notes)

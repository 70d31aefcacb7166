"""The SBFT CPS tool competition's generators and tests run here (sim/ecosystem/sbft):
the road as the competition builds and checks it, its oracle, its budgets and outputs,
and generators that misbehave."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from sim.cli import main
from sim.ecosystem.sbft import road as sbft_road

GENERATORS = Path(__file__).resolve().parent / "sbft_generators"


def _arc(radius: float, turn: float, n: int = 8, at: tuple[float, float] = (20.0, 20.0)) -> list:
    a = np.linspace(0.0, turn, n)
    return [(at[0] + radius * math.sin(t), at[1] + radius * (1 - math.cos(t))) for t in a]


def test_the_road_is_interpolated_every_metre_with_at_least_20_nodes_to_3_decimals() -> None:
    nodes = sbft_road.interpolate([(10.0, 10.0), (10.0, 110.0)])  # degree 1: a straight
    assert nodes.shape == (101, 2)
    np.testing.assert_allclose(nodes[:, 0], 10.0, atol=1e-12)
    np.testing.assert_allclose(np.diff(nodes[:, 1]), 1.0, atol=1e-9)
    short = sbft_road.interpolate([(0.0, 0.0), (5.0, 0.0), (10.0, 0.3)])  # 10 m: 20 nodes
    assert short.shape == (21, 2)
    assert np.all(np.round(short, 3) == short)
    # a cubic through four points on a circle of 100 m keeps to it within a few cm
    arc = sbft_road.interpolate(_arc(100.0, 1.0, 4))
    r = np.hypot(arc[:, 0] - 20.0, arc[:, 1] - 120.0)
    assert np.abs(r - 100.0).max() < 0.3


@pytest.mark.parametrize(("radius", "ok"), [(60.0, True), (100.0, True), (40.0, False)])
def test_the_tightest_turn_is_the_circle_through_three_nodes(radius: float, ok: bool) -> None:
    """Nodes 1 m apart rounded to 1 mm: the circle through three reads a 50 m arc as 47 m
    (the competition's definition, kept: its validator reads the same)."""
    nodes = sbft_road.interpolate(_arc(radius, 1.2, 10))
    assert sbft_road.min_radius(nodes) == pytest.approx(radius, rel=0.12)
    assert sbft_road.check(_arc(radius, 1.2, 10), 200.0).valid == ok


@pytest.mark.parametrize(
    ("points", "said"),
    [
        ([(1.0, 2.0)], "The road has 1 points: 2 to 500"),
        ([(10.0 + 0.1 * k, 10.0 + 0.3 * k) for k in range(501)], "The road has 501 points"),
        ([(10.0, 10.0), (10.0, 25.0)], "The road is 15.0 m long: it must be longer than 20 m"),
        ([(10.0, 10.0), (10.0, 250.0)], "The road is not inside the 200 m map"),
        ([(2.0, 10.0), (2.0, 150.0)], "The road is not inside the 200 m map"),  # its edge
        (_arc(30.0, 1.0), "The road is too sharp: a turn of 28.6 m radius (at least 47 m)"),
        ([(40, 40), (160, 160), (160, 40), (40, 160)], "The road self-intersects"),
        (
            [(10.0, float("nan")), (10.0, 100.0)],
            "road point 0 = (10.0, nan): x and y must be finite",
        ),
        ([(1e9, 0.0), (0.0, 0.0)], "beyond 1e+06 m"),
        ([("a", "b"), (1.0, 2.0)], "road point 0 = ('a', 'b'): x and y must be numbers"),
        ("abc", "road points must be a list of (x, y) pairs, got str"),
        ([(10.0, 10.0), (10.0, 10.0), (10.0, 100.0)], "Two consecutive road points"),
    ],
)
def test_an_invalid_road_is_said_as_the_competition_says_it(points: list, said: str) -> None:
    checked = sbft_road.check(points, 200.0)
    assert not checked.valid
    assert said in checked.message


def _generate(tmp_path: Path, cls: str, *extra: str, module: str = "misbehaving") -> int:
    return main(["-q", "sbft", "generate", "--module-path", str(GENERATORS), "--module-name",
                 module, "--class-name", cls, *extra, "-o", str(tmp_path)])  # fmt: skip


def test_a_seeded_generation_with_a_test_budget_repeats_exactly(tmp_path: Path) -> None:
    """Counted in tests, not seconds (se2p/tool-competition-av#92): the same seed, the same
    tests, outcomes and records, byte for byte."""
    for k in (1, 2):
        assert _generate(tmp_path / f"g{k}", "Arcs", "--test-budget", "12", "--seed", "7") == 0
    one, two = (
        sorted((tmp_path / "g1").glob("test.*.json")),
        sorted((tmp_path / "g2").glob("test.*.json")),
    )
    assert len(one) == len(two) >= 12
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(one, two, strict=True))
    stats = json.loads((tmp_path / "g1" / "generation_stats.json").read_text())
    assert stats["test_valid"] == 12 and stats["stopped"] == "budget"
    assert (
        stats["test_valid"] == stats["test_passed"] + stats["test_failed"] + stats["test_in_error"]
    )
    csv = (tmp_path / "g1" / "generation_stats.csv").read_text().splitlines()
    assert csv[0] == ("test_generated,test_valid,test_invalid,test_passed,test_failed,"
                      "test_in_error,total_execution_time")  # fmt: skip
    test = json.loads(one[0].read_text())
    assert set(test) >= {"id", "is_valid", "validation_message", "road_points",
                         "interpolated_points", "test_outcome", "description",
                         "execution_data", "ldmsim"}  # fmt: skip
    rec = test["execution_data"]
    assert len(rec[0]) == 17  # the competition's fields, in its order
    assert rec[1][0] - rec[0][0] == pytest.approx(0.1)  # 10 records a second
    assert test["ldmsim"]["end_reason"] in ("completed", "left_lane", "beyond_grip")


def test_the_oracle_passes_a_kept_lane_and_fails_a_car_that_leaves_it(tmp_path: Path) -> None:
    """A gentle road at 70 km/h is kept (PASS, the box always in its lane); a 60 m turn at
    150 km/h with no curve speed is not (FAIL, saying how)."""
    from sim.ecosystem.sbft.execute import execute, sut_table

    sut, source = sut_table(None, 70.0)
    gentle = sbft_road.check(_arc(150.0, 0.8), 200.0)
    done = execute(gentle.nodes, sut, source, 0.95)
    assert done.outcome == "PASS", done.description
    assert max(r[16] for r in done.records) < 0.05
    assert all(r[15] > 0.5 for r in done.records)  # oob_distance: 2 m minus the offset
    fast = tmp_path / "fast.toml"
    fast.write_text('name = "fast"\n[route]\nmap = "x.net.xml"\n[planner]\nkind = "midlane"\n'
                    '[controller]\nkind = "pure_pursuit"\n')  # fmt: skip
    sut, source = sut_table(fast, 150.0)
    sharp = sbft_road.check(_arc(60.0, 1.5, 10), 200.0)
    assert sharp.valid
    done = execute(sharp.nodes, sut, source, 0.95)
    assert done.outcome == "FAIL", done.description
    assert "Car drove out of the lane" in done.description or "did not reach" in done.description


def test_both_api_editions_run_and_a_time_budget_ends_them(tmp_path: Path) -> None:
    assert _generate(tmp_path / "old", "Old2021", "--time-budget", "1.5") == 0
    stats = json.loads((tmp_path / "old" / "generation_stats.json").read_text())
    assert stats["edition"] == "2021" and stats["test_valid"] >= 1
    assert stats["wall_s"] < 10.0


@pytest.mark.parametrize("cls", ["Busy", "SwallowsEverything"])
def test_a_generator_that_never_stops_is_stopped_by_its_budget(tmp_path: Path, cls: str) -> None:
    assert _generate(tmp_path, cls, "--time-budget", "1") == 0
    stats = json.loads((tmp_path / "generation_stats.json").read_text())
    assert stats["stopped"] == "budget" and stats["wall_s"] < 10.0


def test_garbage_roads_are_invalid_tests_not_errors(tmp_path: Path) -> None:
    assert _generate(tmp_path, "Garbage", "--test-budget", "5") == 0
    stats = json.loads((tmp_path / "generation_stats.json").read_text())
    assert stats["test_invalid"] == 5 and stats["test_valid"] == 1
    first = json.loads((tmp_path / "test.0001.json").read_text())
    assert first["test_outcome"] == "INVALID" and "1 points" in first["validation_message"]


@pytest.mark.parametrize(
    ("args", "code", "said"),
    [
        (["--module-name", "nope_mod", "--class-name", "X"], 2, "--module-name nope_mod: cannot"),
        (["--module-name", "misbehaving", "--class-name", "Nope"], 2, "has no class 'Nope'"),
        (["--module-name", "further", "--class-name", "Further"], 2,
         "it imports code_pipeline.visualization, which ldmsim's code_pipeline does not"),
        (["--module-name", "misbehaving", "--class-name", "RaisesInInit"], 4,
         "error in the test generator while constructing it: RuntimeError: the generator's"),
        (["--module-name", "misbehaving", "--class-name", "RaisesInStart"], 4,
         "while running start(): ValueError: broke after one test"),
    ],
)  # fmt: skip
def test_a_broken_generator_is_one_line_and_its_statistics_are_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list, code: int, said: str
) -> None:
    out = tmp_path / "o"
    got = main(["-q", "sbft", "generate", "--module-path", str(GENERATORS), *args,
                "--test-budget", "3", "-o", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert got == code, err
    assert said in err
    if "RaisesInStart" in args:
        stats = json.loads((out / "generation_stats.json").read_text())
        assert stats["test_valid"] == 1  # what ran before it broke


@pytest.mark.parametrize(
    ("option", "said"),
    [
        (["--test-budget", "0"], "--test-budget 0: allowed 1 to"),
        (["--time-budget", "-1"], "--time-budget -1: allowed 0 < seconds"),
        (["--test-budget", "2", "--map-size", "0"], "--map-size 0: allowed 10 to"),
        (["--test-budget", "2", "--oob-tolerance", "1.5"], "--oob-tolerance 1.5: allowed 0 to 1"),
        (["--test-budget", "2", "--speed-limit", "0"], "--speed-limit 0 km/h"),
        (["--test-budget", "2", "--speed-limit", "301"], "--speed-limit 301 km/h"),
    ],
)
def test_bad_options_are_one_line_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: list, said: str
) -> None:
    assert _generate(tmp_path / "o", "Arcs", *option) == 2
    assert said in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_test_replays_to_the_same_outcome_and_records(tmp_path: Path) -> None:
    assert _generate(tmp_path / "g", "Arcs", "--test-budget", "3", "--seed", "3") == 0
    test = tmp_path / "g" / "test.0001.json"
    assert main(["-q", "sbft", "run", str(test), "-o", str(tmp_path / "again.json")]) == 0
    before, after = json.loads(test.read_text()), json.loads((tmp_path / "again.json").read_text())
    assert after["test_outcome"] == before["test_outcome"]
    assert after["execution_data"] == before["execution_data"]


def test_code_pipeline_is_only_importable_while_a_generator_runs(tmp_path: Path) -> None:
    import importlib.util

    assert importlib.util.find_spec("code_pipeline") is None
    assert _generate(tmp_path, "Arcs", "--test-budget", "1") == 0
    assert importlib.util.find_spec("code_pipeline") is None


@pytest.mark.parametrize(("how", "said"), [("os_exit0", "the run's process ended (exit code 0)"),
                                           ("exit0", "called sys.exit(0)")])  # fmt: skip
def test_a_plugin_under_test_that_ends_its_process_is_an_error_not_the_end(
    tmp_path: Path, how: str, said: str
) -> None:
    """A system under test with a plugin runs each test in a process of its own: a planner
    that calls os._exit(0) is that test's ERROR (saying why) and the generation goes on."""
    sut = tmp_path / "sut.toml"
    sut.write_text(
        'name = "sut"\n[route]\nmap = "x.net.xml"\n[planner]\nkind = "python"\n'
        'entry = "tests.sim.run.plugin_cases:Exits"\n[planner.options]\n'
        f'how = "{how}"\n[controller]\nkind = "pure_pursuit"\n'
    )
    assert _generate(tmp_path / "g", "Arcs", "--test-budget", "3", "--seed", "1",
                     "--scenario", str(sut)) == 0  # fmt: skip
    stats = json.loads((tmp_path / "g" / "generation_stats.json").read_text())
    assert stats["test_valid"] == 3 and stats["test_in_error"] == 3
    test = json.loads((tmp_path / "g" / "test.0001.json").read_text())
    assert test["test_outcome"] == "ERROR"
    assert test["description"].startswith("ldmsim could not run the test: error in planner")
    assert said in test["description"]


def test_an_imported_test_runs_checks_and_exports_with_the_tests_verdict(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """sbft import: a map folder and scenario that run, check (failing where the test
    failed, passing where it passed), and export to CommonRoad and OpenSCENARIO."""
    test = tmp_path / "t.json"
    test.write_text(json.dumps({"id": 7, "road_points": _arc(60.0, 1.5, 10)}))
    fast = tmp_path / "fast.toml"
    fast.write_text('name = "fast"\n[route]\nmap = "x.net.xml"\n[planner]\nkind = "midlane"\n'
                    '[controller]\nkind = "pure_pursuit"\n')  # fmt: skip
    for name, extra, verdict, gate in (
        ("slow", [], "PASS", 0),
        ("fast", ["--scenario", str(fast), "--speed-limit", "150"], "FAIL", 1),
    ):
        replay = tmp_path / f"{name}.json"
        assert main(["-q", "sbft", "run", str(test), *extra, "-o", str(replay)]) == 0
        assert json.loads(replay.read_text())["test_outcome"] == verdict
        folder = tmp_path / f"imp_{name}"
        assert main(["-q", "sbft", "import", str(test), *extra, "-o", str(folder)]) == 0
        assert main(["check", str(folder / "scenario.toml")]) == gate
        assert (
            main(["run", str(folder / "scenario.toml"), "-o", str(tmp_path / f"run_{name}")]) == 0
        )
    capsys.readouterr()
    folder = tmp_path / "imp_slow"
    assert main(["export", "commonroad", str(folder / "scenario.toml"), "-o",
                 str(tmp_path / "cr.xml")]) == 0  # fmt: skip
    assert main(["export", "openscenario", str(folder / "scenario.toml"), "-o",
                 str(tmp_path / "xosc")]) == 0  # fmt: skip
    # the imported road is the test's: its lane 2 m right of the interpolated centre line
    from sim.world.netroute import RouteSpec
    from sim.world.road import Road

    road = Road.from_net(folder / "test.net.xml", route=RouteSpec(edges=("forward",)), cache=False)
    nodes = sbft_road.interpolate(_arc(60.0, 1.5, 10))
    _, d = road.to_frenet(nodes[5:-5, 0], nodes[5:-5, 1])
    np.testing.assert_allclose(d, 2.0, atol=0.05)
    assert main(["sbft", "import", str(test), "-o", str(folder)]) == 2  # not empty
    assert "exists and is not an empty folder" in capsys.readouterr().err


def test_a_suite_road_exports_as_a_competition_test_that_runs_on_its_map(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """sbft export: the road's centre line from the scenario's start to its stop, 10 m
    points inside a map it says the size of; sbft run on that map drives it (the S-curve
    keeps its radii: valid), and a road longer than 500 points is sampled wider."""
    from tests.conftest import ROOT

    out = tmp_path / "t.json"
    smoke = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"
    assert main(["-q", "sbft", "export", str(smoke), "-o", str(out)]) == 0
    test = json.loads(out.read_text())
    pts = np.asarray(test["road_points"])
    assert 2 <= len(pts) <= 500
    steps = np.hypot(*np.diff(pts, axis=0).T)
    np.testing.assert_allclose(steps[:-1], 10.0, atol=0.2)  # 10 m along the lane's centre
    assert 5.0 - 0.2 <= steps[-1] <= 15.0 + 0.2  # the last, to the stop itself
    size = test["ldmsim"]["map_size"]
    assert pts.min() >= 9.999 and pts.max() <= size
    assert main(["-q", "sbft", "run", str(out), "--map-size", str(size), "-o",
                 str(tmp_path / "r.json")]) == 0  # fmt: skip
    assert json.loads((tmp_path / "r.json").read_text())["test_outcome"] == "PASS"
    assert main(["sbft", "export", str(smoke), "-o", str(out)]) == 2  # exists: --force
    assert "give --force to replace it" in capsys.readouterr().err
    assert main(["-q", "sbft", "export", str(smoke), "-o", str(out), "--force"]) == 0  # its own
    # --force replaced any file, the scenario it read too: now only a test ldmsim wrote
    notes = tmp_path / "notes.txt"
    notes.write_text("precious")
    mine = tmp_path / "s.toml"
    mine.write_text(smoke.read_text().replace("../../maps", str(ROOT / "maps")))
    for target, said in ((notes, "this file is not one"), (mine, "the source")):
        before = target.read_text()
        assert main(["sbft", "export", str(mine), "-o", str(target), "--force"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and said in err[0] and str(target) in err[0], err
        assert target.read_text() == before
    replay = ["sbft", "run", str(out), "--map-size", str(size), "-o", str(notes), "--force"]
    assert main(replay) == 2 and notes.read_text() == "precious"
    assert "this file is not one" in capsys.readouterr().err


def test_records_read_by_field_and_generators_that_never_stop_are_ended(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Generators read their records by field (state.oob_percentage); one that makes only
    invalid tests ends after MAX_INVALID_IN_A_ROW of them (they spend no test budget: it
    wrote a million files); one that swallows the stop is ended GRACE seconds after its
    budget, exit 4, its statistics written."""
    import subprocess
    import sys

    from sim.ecosystem.sbft import generate as gen

    assert _generate(tmp_path / "a", "ReadsByName", "--test-budget", "2") == 0
    monkeypatch.setattr(gen, "MAX_INVALID_IN_A_ROW", 30)
    assert _generate(tmp_path / "b", "AlwaysInvalid", "--test-budget", "2") == 0
    stats = json.loads((tmp_path / "b" / "generation_stats.json").read_text())
    assert stats["stopped"] == "invalid" and stats["test_invalid"] == 30
    code = (
        "import sys; import sim.ecosystem.sbft.generate as g; g.GRACE = 1.0\n"
        "from sim.cli import main\n"
        f"sys.exit(main(['-q', 'sbft', 'generate', '--module-path', {str(GENERATORS)!r}, "
        f"'--module-name', 'misbehaving', '--class-name', 'SwallowsTheStop', "
        f"'--time-budget', '1', '-o', {str(tmp_path / 'c')!r}]))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert done.returncode == 4, done.stderr[-500:]
    assert "it went on 1 s after its budget's end" in done.stderr
    assert (tmp_path / "c" / "generation_stats.csv").is_file()


def test_an_imported_tests_scenario_names_its_files_wherever_it_is_written(
    tmp_path: Path,
) -> None:
    """A system under test whose planner.params is relative to its own file: the imported
    scenario, in another folder, still finds it."""
    (tmp_path / "sut").mkdir()
    ldm = tmp_path / "sut" / "params.toml"
    ldm.write_text('[ldm]\nnode_distances = [10.0, 39.0, 137.0]\ncurvature_unit = "1/m"\n'
                   'P = [[2751.0, -2949.0, 327.0], [-40.0, 460.0, -297.0], '
                   '[-1177.0, 1340.0, -23.0]]\n')  # fmt: skip
    sut = tmp_path / "sut" / "s.toml"
    sut.write_text('name = "sut"\n[route]\nmap = "x.net.xml"\n[planner]\nkind = "ldm"\n'
                   'params = "params.toml"\n[controller]\nkind = "pure_pursuit"\n')  # fmt: skip
    test = tmp_path / "t.json"
    test.write_text(json.dumps({"road_points": _arc(150.0, 0.8)}))
    assert main(["-q", "sbft", "import", str(test), "--scenario", str(sut), "-o",
                 str(tmp_path / "elsewhere" / "imp")]) == 0  # fmt: skip
    imported = tmp_path / "elsewhere" / "imp" / "scenario.toml"
    assert main(["run", str(imported), "-o", str(tmp_path / "run")]) == 0  # its params found

"""SUMO traffic in the loop through libsumo."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from sim.config import scenario as scenario_io
from sim.config.errors import TrafficError
from sim.config.world import TrafficParams
from sim.run.runner import run_scenario
from sim.world.traffic import SumoTraffic
from tests.conftest import ROOT

SMOKE = ROOT / "scenarios" / "smoke" / "s_curve_ldm_traffic.toml"


def _with(factor: float) -> scenario_io.Scenario:
    sc = scenario_io.load(SMOKE)
    return sc.model_copy(
        update={"planner": sc.planner.model_copy(update={"oncoming_factor": factor})}
    )


@pytest.mark.slow
def test_traffic_run_has_oncoming_vehicles_and_no_collisions() -> None:
    m = run_scenario(_with(0.0)).metrics
    assert m["oncoming_passings"] >= 5
    assert m["collisions_sumo"] == 0 and m["collisions_footprint"] == 0
    # SUMO keeps the ego where we put it, lateral offset included
    assert m["sumo_lateral_mismatch_max_m"] < 0.01
    assert m["border_violation_ratio"] == 0.0


@pytest.mark.slow
def test_traffic_aware_offsets_widen_the_gap_to_oncoming_cars() -> None:
    aware = run_scenario(_with(0.0)).metrics
    blind = run_scenario(_with(1.0)).metrics
    assert aware["min_lateral_gap_oncoming_m"] > blind["min_lateral_gap_oncoming_m"] + 0.05


@pytest.mark.slow
def test_same_seed_same_traffic() -> None:
    ma = run_scenario(_with(0.0)).metrics
    mb = run_scenario(_with(0.0)).metrics
    assert ma == mb


@pytest.mark.slow  # a fresh interpreter: sys.modules must start empty
def test_without_traffic_libsumo_is_not_started() -> None:
    code = (
        "import sys\n"
        "from sim.config import scenario as s\n"
        "from sim.run.runner import run_scenario\n"
        f"run_scenario(s.load({str(ROOT / 'scenarios/smoke/s_curve_ldm_pure_pursuit.toml')!r}))\n"
        "print('libsumo' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    assert out.stdout.strip().splitlines()[-1] == "False"


def test_a_sumo_error_is_clear_and_the_simulation_is_closed(tmp_path: Path) -> None:
    # (a net that exists but is empty crashes libsumo itself: the runner reads every net
    # with sumolib first, which rejects it cleanly; see test_road)
    bad = tmp_path / "none.net.xml"
    with pytest.raises(TrafficError, match="SUMO failed to start"):
        SumoTraffic(
            bad,
            {"forward": ["a"], "backward": ["b"]},
            {"forward": 100.0, "backward": 100.0},
            TrafficParams(),
            0.05,
            10.0,
            0.0,
            4.6,
            1.8,
        )
    # closed: a new simulation starts in the same process
    m = run_scenario(_with(0.0)).metrics
    assert m["oncoming_passings"] >= 5


@pytest.mark.slow
def test_on_a_generated_road_the_ego_follows_slow_traffic_and_never_rams_it(
    tmp_path: Path,
) -> None:
    """No metadata file: the route, the lanes and SUMO's routes come from the net."""
    from sim.config import scenario as scenario_io
    from sim.mapbuild.build import generate
    from sim.mapbuild.recipe import Recipe

    net = generate(tmp_path / "g", Recipe(seed=3, radius_min=500.0, length=2500.0))
    net.with_name("g.map.json").unlink()

    def run(traffic: dict[str, object]) -> tuple[dict[str, object], object]:
        sc = scenario_io.from_dict(
            {
                "name": "slow",
                "route": {"map": str(net)},
                "planner": {"kind": "midlane"},
                "controller": {"kind": "pure_pursuit"},
                "traffic": {"enabled": True, "speed": 12.0, **traffic},
            }
        )
        r = run_scenario(sc)
        return r.metrics, r.result

    m, result = run({"faster_ahead": False, "vehicles_per_hour": 300, "initial_spacing": 300})
    assert m["collisions_sumo"] == 0 and m["collisions_footprint"] == 0
    assert m["near_misses"] == 0
    assert m["min_gap_ahead_m"] is not None and m["min_gap_ahead_m"] > 5.0
    # it caught up with a car at about 12 m/s and stayed behind it
    assert 10.0 < float(result.v[-200:].mean()) < 14.0
    assert m["oncoming_passings"] > 0  # and met the other direction's traffic


@pytest.mark.slow
def test_traffic_metrics_files_are_strict_json(tmp_path: Path) -> None:
    import json

    from sim.cli import main

    assert main(["run", str(SMOKE), "-o", str(tmp_path / "r")]) == 0

    def refuse(name: str) -> None:
        raise AssertionError(f"{name} in metrics.json")

    m = json.loads((tmp_path / "r" / "metrics.json").read_text(), parse_constant=refuse)
    assert m["min_longitudinal_gap_oncoming_m"] is None  # no crossing: not measured


def test_no_stream_of_vehicles_is_a_road_with_only_the_first_ones() -> None:
    """``vehicles_per_hour = 0``: the vehicles placed at the start and no stream (it
    divided by zero)."""
    sc = _with(1.0)
    sc = sc.model_copy(
        update={
            "traffic": sc.traffic.model_copy(update={"vehicles_per_hour": 0.0}),
            "route": sc.route.model_copy(update={"duration": 20.0}),
        }
    )
    m = run_scenario(sc).metrics
    assert m["end_reason"] == "completed"
    assert m["collisions_sumo"] == 0

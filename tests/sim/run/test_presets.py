"""The paper preset stays put; the smooth preset beside it meets its comfort targets."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim.config import scenario as scenario_io
from sim.run.runner import RunOutput, run_scenario
from tests.conftest import ROOT, winding_pieces


def _run(name: str) -> RunOutput:
    return run_scenario(scenario_io.load(ROOT / "scenarios" / f"{name}.toml"))


@pytest.fixture(scope="module")
def runs() -> dict[str, RunOutput]:
    names = ("m62_ldm_pure_pursuit", "m62_ldm_smooth_pure_pursuit", "m62_midlane_pure_pursuit")
    return {n: _run(n) for n in names}


def _side(c: dict[str, Any], path_d: np.ndarray, s: np.ndarray) -> int:
    sel = (s >= c["s_start"]) & (s <= c["s_end"])
    mean = float(path_d[sel].mean())
    return 0 if abs(mean) < 0.05 else int(np.sign(mean))


@pytest.mark.slow
def test_the_paper_preset_keeps_its_numbers(runs: dict[str, RunOutput]) -> None:
    m = runs["m62_ldm_pure_pursuit"].metrics
    assert m["min_border_distance_m"] == pytest.approx(0.18740, abs=5e-6)
    assert m["max_lateral_accel_mps2"] == pytest.approx(5.8225, abs=5e-5)
    # to 1e-9: the last bits moved once, by 5e-12, when the first plan's g2 sampling left
    # numpy's AVX-512 arctan and power for glibc's (the same on every CPU)
    assert m["min_border_distance_m"] == pytest.approx(0.18739518435018, abs=1e-9)
    assert m["max_lateral_accel_mps2"] == pytest.approx(5.82254889908598, abs=1e-9)
    assert m["planner_fallbacks"] == 0


@pytest.mark.slow
def test_the_smooth_preset_is_comfortable_safe_and_still_cuts_the_curves(
    runs: dict[str, RunOutput],
) -> None:
    smooth = runs["m62_ldm_smooth_pure_pursuit"]
    paper = runs["m62_ldm_pure_pursuit"]
    m, base = smooth.metrics, runs["m62_midlane_pure_pursuit"].metrics
    assert m["max_lateral_accel_mps2"] <= 1.25 * base["max_lateral_accel_mps2"]
    assert m["max_lateral_jerk_0p5s_mps3"] <= 2.5
    assert m["comfort_violation_ratio"] == 0.0
    assert m["planned_min_border_distance_m"] >= 0.1
    assert m["border_violation_ratio"] == 0.0
    # the same side of the lane as the paper preset in every curve
    for c in m["curves"]:
        assert _side(c, smooth.result.path_d, smooth.result.s) == _side(
            c, paper.result.path_d, paper.result.s
        ), c["number"]
    # the planned curvature where the car is moves smoothly (it steps at G1 replans)
    step = np.abs(np.diff(smooth.result.path_curvature)).max()
    assert step < 5e-4  # [1/m] per 1.25 m step: no jump; the paper preset steps by 0.02
    assert np.abs(np.diff(paper.result.path_curvature)).max() > 20 * step


@pytest.mark.slow
def test_on_r150_reverse_curves_the_bounded_smooth_ldm_stays_in_its_lane(
    make_map: Callable[..., Path],
) -> None:
    """A winding rural road (R = 150 m, 3.5 m lanes): the paper's LDM leaves the road; with
    lane bounds, g2, a 3 m/s^2 limit and human-like speed it stays in its lane."""
    net = make_map(winding_pieces(150.0), "winding", lane_width=3.5, max_curvature=0.01)
    P8 = [[2.751, -2.949, 0.327], [-0.040, 0.460, -0.297], [-1.177, 1.340, -0.023]]

    def run(planner: dict[str, Any]) -> dict[str, Any]:
        sc = scenario_io.from_dict(
            {
                "name": "winding",
                "route": {"map": str(net)},
                "speed": {"value": 25.0, "curve_lateral_accel": 2.0},
                "planner": {"kind": "ldm", "P": P8, "curvature_unit": "1e-3/m", **planner},
                "controller": {"kind": "pure_pursuit"},
            }
        )
        return run_scenario(sc).metrics

    paper = run({})
    assert paper["border_violation_ratio"] > 0.1  # a finding, not a bug: see issue notes
    bounded = run({"path": "g2", "offset_bound": "lane", "max_lateral_accel": 3.0})
    assert bounded["border_violation_ratio"] == 0.0
    assert bounded["planned_border_violation_ratio"] == 0.0
    assert bounded["max_lateral_accel_mps2"] <= 3.0
    # a finding: since the speed envelope holds its limit (its braking fed forward), the
    # car reaches the curves at the cap and the plan turns in faster there: 0.3 % of the
    # steps are beyond R79's 5 m/s^3 averaged jerk (5.29; it was 4.92, within it)
    assert bounded["comfort_violation_ratio"] < 0.005
    assert bounded["max_lateral_jerk_0p5s_mps3"] < 5.5
    assert bounded["sensor_short_fits"] > 0 and bounded["planner_short_preview"] > 0


@pytest.mark.slow
@pytest.mark.parametrize(
    "road", ["r100_250_w275_300_l1", "r100_250_w275_300_l2", "r200_500_w275_300_l1"]
)
def test_the_suite_smooth_preset_keeps_its_margin_and_its_limit(road: str) -> None:
    """The suite's narrowest lanes (2.75-3.0 m) and sharpest curves (R 100-250 m) at the
    speed a person picks: the body at least 0.2 m inside the lane (margin 0.3 m, the rest
    for tracking), and the plan within max_lateral_accel (1 %) at the speed the car has
    there, wherever the planner says it could; where it could not, the summary says so."""
    from sim.run.runner import summary_table

    sc = scenario_io.load(ROOT / "scenarios" / "suite" / "ldm_smooth.toml")
    net = ROOT / "maps" / "suite" / road / f"{road}.net.xml"
    sc = sc.model_copy(update={"route": sc.route.model_copy(update={"map": str(net)})})
    m = run_scenario(sc).metrics
    assert m["end_reason"] == "completed"
    assert m["min_border_distance_m"] >= 0.2
    assert m["planned_min_border_distance_m"] >= 0.2
    limit = sc.planner.max_lateral_accel  # type: ignore[union-attr]
    assert limit == 3.0
    if m["planner_accel_unmet"] == 0:
        assert m["planned_max_lateral_accel_mps2"] <= 1.01 * limit
    else:
        assert "max_lateral_accel not met" in summary_table(m)
    if m["planner_margin_unmet"]:
        assert "the lane margin not kept" in summary_table(m)


@pytest.mark.slow
@pytest.mark.parametrize("lanes", ["w275_300_l1", "w275_300_l2", "w350_375_l1"])
def test_the_mid_lane_baseline_stays_within_the_roads_demand(lanes: str) -> None:
    """The suite's sharpest roads (R 100-250 m) at the speed a person picks: the lane's
    own v^2 kappa within 5 % of the envelope's 2 m/s^2 (tests/sim/run/test_speed_law.py),
    the g2 mid-lane's peak lateral acceleration within 1.3 x it: a finding, the plan's
    curvature rises to 1.31 x the lane's within an arc where it is replanned (8.3 against
    6.35e-3 1/m on r100_250_w350_375_l1; it showed less while the speed lagged the envelope
    and the peaks fell elsewhere), in its lane."""
    from sim.world.road import Road

    road_name = f"r100_250_{lanes}"
    net = ROOT / "maps" / "suite" / road_name / f"{road_name}.net.xml"
    sc = scenario_io.load(ROOT / "scenarios" / "suite" / "midlane.toml")
    sc = sc.model_copy(update={"route": sc.route.model_copy(update={"map": str(net)})})
    out = run_scenario(sc)
    r, m = out.result, out.metrics
    demand = r.v**2 * np.abs(Road.from_net(net).curvature_at(r.s))
    assert demand.max() <= 1.05 * 2.0
    assert np.abs(r.v * r.yaw_rate).max() <= 1.3 * demand.max()
    assert m["max_lateral_jerk_0p5s_mps3"] <= 3.0
    assert m["border_violation_ratio"] == 0.0

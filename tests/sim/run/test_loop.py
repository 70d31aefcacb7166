"""Closed-loop runs on the smoke map: determinism and a regression per controller."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim.config import scenario as scenario_io
from sim.config.errors import ScenarioError
from sim.run.assemble import setup
from sim.run.loop import Simulation
from sim.run.result import SERIES
from sim.run.runner import run_scenario
from tests.conftest import ROOT

SMOKE = sorted((ROOT / "scenarios" / "smoke").glob("s_curve_midlane_*.toml"))


def _noisy(seed: int) -> scenario_io.Scenario:
    sc = scenario_io.load(ROOT / "scenarios" / "smoke" / "s_curve_midlane_lqr.toml")
    sensor = sc.sensor.model_copy(
        update={
            "noise_std": 0.03,
            "noise_growth": 0.001,
            "dropout_probability": 0.1,
            "latency_steps": 2,
        }
    )
    vehicle = sc.vehicle.model_copy(update={"model": "dynamic"})
    return sc.model_copy(update={"seed": seed, "sensor": sensor, "vehicle": vehicle})


def _run(path: Path, **changes: dict[str, object]):  # type: ignore[no-untyped-def]
    """Run a scenario file with some of its tables changed."""
    sc = scenario_io.load(path)
    sc = sc.model_copy(update={k: getattr(sc, k).model_copy(update=v) for k, v in changes.items()})
    s = setup(sc)
    return Simulation(
        s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor,
        dt=sc.dt, route=sc.route, speed=sc.speed,
    ).run()  # fmt: skip


def test_same_seed_same_numbers_other_seed_other_numbers() -> None:
    a, ma = (r := run_scenario(_noisy(5))).result, r.metrics
    b, mb = (r := run_scenario(_noisy(5))).result, r.metrics
    c = run_scenario(_noisy(6)).result
    for name in SERIES:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert ma == mb
    assert not np.array_equal(a.d, c.d)
    assert ma["sensor_dropouts"] > 0


@pytest.mark.parametrize("path", SMOKE, ids=[p.stem for p in SMOKE])
def test_midlane_regression_per_controller(path: Path) -> None:
    r = run_scenario(scenario_io.load(path))
    result, m, road = r.result, r.metrics, r.road
    assert result.s[-1] == pytest.approx(road.length - 150.0, abs=2.0)
    assert m["border_violation_ratio"] == 0.0
    assert m["rms_tracking_error_m"] <= 0.05
    assert m["max_tracking_error_m"] <= 0.15
    assert m["min_border_distance_m"] > 0.8  # the body stays near the lane centre
    assert [c["number"] for c in m["curves"]] == [2, 3]
    # a replan every 30 cycles, the first at k = 0
    assert m["replans"] == (m["steps"] + 29) // 30


def test_time_is_an_integer_clock_and_speed_holds() -> None:
    r = _run(SMOKE[0], route={"duration": 10.0})
    assert r.t.size == 201
    np.testing.assert_array_equal(r.t, np.arange(201) * 0.05)
    np.testing.assert_allclose(r.v, 25.0)
    # 10 s at 25 m/s: 250 m along the lane
    assert r.s[-1] - r.s[0] == pytest.approx(250.0, abs=0.5)
    frame = r.to_frame()
    assert list(frame.columns) == [n for n in SERIES if n != "lateral_accel"]  # kinematic: v r
    assert len(frame) == 201


def test_speed_profile_is_followed() -> None:
    r = _run(SMOKE[0], speed={"profile": [(0.0, 25.0), (1000.0, 15.0), (3000.0, 15.0)]})
    late = r.s > 1400.0
    assert np.abs(r.v[late] - 15.0).max() < 0.3


def test_start_outside_the_route_is_an_error() -> None:
    with pytest.raises(ScenarioError, match=r"route.start = 5000.0 m is outside"):
        _run(SMOKE[0], route={"start": 5000.0})


@pytest.mark.parametrize(
    "path",
    [
        ROOT / "scenarios" / "m62_ldm_pure_pursuit.toml",
        ROOT / "scenarios" / "m62_eldm_pure_pursuit.toml",
        ROOT / "scenarios" / "smoke" / "s_curve_ldm_pure_pursuit.toml",
    ],
    ids=lambda p: p.stem,
)
def test_ldm_scenarios_stay_in_the_lane_and_report_their_counters(path: Path) -> None:
    m = run_scenario(scenario_io.load(path)).metrics
    assert m["border_violation_ratio"] == 0.0
    assert m["planner_fallbacks"] == 0
    assert m["replans"] == (m["steps"] + 29) // 30
    # the LDM leaves the mid-lane in curves: driver 8 cuts the S-curve by decimetres
    s_curve = next(c for c in m["curves"] if c["number"] == 2)
    assert s_curve["max_abs_planned_offset_m"] > 0.3


class _Steady:
    """A controller that holds one steering command, whatever the road does."""

    def __init__(self, command: float) -> None:
        self.command = command

    def reset(self) -> None:
        pass

    def steer(self, state, path, replanned):  # type: ignore[no-untyped-def]
        return self.command


def _steered(command: float, **vehicle: Any) -> tuple[Any, Any]:
    sc = scenario_io.load(SMOKE[0])
    if vehicle:
        sc = sc.model_copy(update={"vehicle": sc.vehicle.model_copy(update=vehicle)})
    s = setup(sc, controller=_Steady(command))
    r = Simulation(
        s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor,
        dt=sc.dt, route=sc.route, speed=sc.speed,
    ).run()  # fmt: skip
    return r, s


def test_a_car_that_steers_off_stops_the_run_and_says_so() -> None:
    # 0.01 rad: a circle of R = 269 m, 2.3 m/s^2 at 25 m/s, well within the grip; to the
    # left it crosses into the oncoming lane, to the right over the road's edge
    for command, ending in ((0.01, "left_lane"), (-0.01, "left_road")):
        r, s = _steered(command)
        assert r.end == ending
        assert r.counters["left_road"] == int(ending == "left_road")
        assert r.grip is not None and r.grip.max() < 0.3
        # the record ends at the first step the body was wholly out of its lane (the check,
        # every 20 steps, saw it up to 20 steps later)
        out = np.abs(r.d) > s.road.half_width_at(r.s) + 0.5 * s.vehicle.width
        assert out[-1] and not out[:-1].any()
        assert np.sign(r.d[-1]) == np.sign(command)
        assert r.t[-1] < 30.0


@pytest.mark.parametrize("model", ["kinematic", "dynamic"])
def test_a_car_beyond_its_grip_stops_the_run_and_says_so(model: str) -> None:
    """0.3 rad at 25 m/s asks ~70 m/s^2 of the kinematic car: it slides; the dynamic car's
    front tyres saturate. Either ends GRIP_LOSS_TIME after it began, and says so."""
    from sim.run.metrics import end_line, evaluate
    from sim.run.step import GRIP_LOSS_TIME

    r, s = _steered(0.3, model=model)
    assert r.end == "beyond_grip"
    assert r.grip is not None
    first = int(np.argmax(r.grip > 1.0))
    assert np.all(r.grip[first:] > 1.0)
    assert (r.t.size - first) * r.dt == pytest.approx(GRIP_LOSS_TIME)
    m = evaluate(r, s.road)
    assert m["end_reason"] == "beyond_grip" and m["beyond_grip_ratio"] > 0.0
    assert end_line(m).startswith("stopped at s = ")
    assert ": beyond grip (" in end_line(m)
    # on a road of half the grip the same gentle 0.01 rad (2.3 m/s^2) still holds
    gentle, _ = _steered(0.01, model=model, friction=0.5)
    assert gentle.end == "left_lane"
    # on ice (mu = 0.2, 1.96 m/s^2) the kinematic car asks for more than the road gives;
    # the dynamic car's front tyres (full slide at 3 mu Fz / C = 0.047 rad > 0.01) grip:
    # it understeers on a wider circle, within mu g, and leaves the road that way
    ice, _ = _steered(0.01, model=model, friction=0.2)
    if model == "kinematic":
        assert ice.end == "beyond_grip"
    else:
        assert ice.end == "left_lane"
        assert np.abs(ice.v * ice.yaw_rate).max() <= 0.2 * 9.81 * 1.01


def test_the_end_of_a_run_is_named() -> None:
    assert _run(SMOKE[0], route={"duration": 2.0}).end == "duration"
    assert _run(SMOKE[0]).end == "stop"


def test_every_run_says_how_it_ended_where_and_in_which_curve(tmp_path: Path) -> None:
    """metrics.json's end_reason, station, time and curve; the one-line summary; the
    check's line and its JUnit property."""
    from sim.batch.check import check_paths, write_junit
    from sim.run.metrics import end_line, evaluate
    from tests.sim.run.test_plugins import _scenario

    r, s = _steered(-0.01)
    m = evaluate(r, s.road)
    assert m["end_reason"] == "left_road" and m["end_border_distance_m"] < -0.0
    assert m["end_station_m"] == pytest.approx(float(r.s[-1]))
    line = end_line(m)
    assert line.startswith(f"stopped at s = {r.s[-1]:.0f} m (t = {r.t[-1]:.1f} s)")
    assert line.endswith(
        f"left the road, body {-m['end_border_distance_m']:.1f} m beyond the border"
    )
    done = run_scenario(_scenario())
    assert done.metrics["end_reason"] == "completed"
    assert end_line(done.metrics).startswith("completed at s = ")
    # a run through a curve names it: the S-curve's evaluation curves 1 and 2
    curved = {
        **done.metrics,
        "end_reason": "left_road",
        "end_curve": 2,
        "end_border_distance_m": -0.4,
    }
    assert " in curve 2: left the road, body 0.4 m beyond the border" in end_line(curved)
    lines: list[str] = []
    report = check_paths([SMOKE[0]], out=lines.append)
    assert any(ln.endswith(report.scenarios[0].ended) for ln in lines)
    xml = write_junit(report, tmp_path / "j.xml").read_text()
    assert 'name="end_reason" value="completed"' in xml


def test_the_speed_forecast_is_the_speed_law_over_the_distance() -> None:
    """From 15 m/s under a 25 m/s set-point the speed law accelerates at its limit:
    ``v^2 = v0^2 + 2 a d`` (Euler over 1 m steps: within 0.5 %) until it nears the
    set-point; at the set-point the forecast holds it."""
    from sim.run.loop import FORECAST_STEP

    sc = scenario_io.load(SMOKE[0])
    s = setup(sc)
    sim = Simulation(
        s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor,
        dt=sc.dt, route=sc.route, speed=sc.speed,
    )  # fmt: skip
    d, v = sim.speed_forecast(500.0, 15.0)
    assert d[0] == 0.0 and d[1] == FORECAST_STEP
    assert d[-1] >= sc.sensor.view_range
    a = sc.speed.max_accel
    early = d <= 40.0
    np.testing.assert_allclose(v[early], np.sqrt(15.0**2 + 2 * a * d[early]), rtol=5e-3)
    assert v.max() <= sc.speed.value + 1e-9
    d, v = sim.speed_forecast(500.0, sc.speed.value)
    np.testing.assert_allclose(v, sc.speed.value)
    # the lane model carries it: the LDM's limit reads it there
    sim.advance(1)
    lane = sim.measure()
    assert lane.speed_ahead is not None
    assert lane.speed_ahead.at(0.0) == pytest.approx(sim.record.X[1, 3])

"""The speed envelope holds its own limit: ``speed.curve_lateral_accel`` on the lane's
curvature, within 5 %, wherever the route leaves room to brake at ``max_decel``; where it
does not, the run counts the steps and says so."""

from __future__ import annotations

import numpy as np
import pytest

from sim.config import scenario as scenario_io
from sim.run.assemble import setup
from sim.run.loop import SPEED_LIMIT_TOLERANCE, Simulation, envelope_accel
from sim.run.metrics import evaluate
from sim.run.runner import findings
from tests.conftest import ROOT

SHARP = ["r100_250_w275_300_l1", "r100_250_w300_350_l1", "r100_250_w350_375_l1"]


def _run(road: str, **route: float) -> tuple[object, object, dict[str, object]]:
    base = scenario_io.load(ROOT / "scenarios" / "suite" / "midlane.toml")
    net = ROOT / "maps" / "suite" / road / f"{road}.net.xml"
    sc = base.model_copy(
        update={"route": base.route.model_copy(update={"map": str(net), **route})}
    )
    s = setup(sc)
    r = Simulation(
        s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor,
        dt=sc.dt, route=sc.route, speed=sc.speed,
    ).run()  # fmt: skip
    return r, s, evaluate(r, s.road)


def test_the_envelopes_feed_forward_is_its_braking() -> None:
    s = np.arange(0.0, 101.0)
    v = np.sqrt(np.maximum(400.0 - 2.0 * 1.5 * s, 0.0) + 100.0)  # braking at 1.5 m/s^2
    a = envelope_accel(s, v)
    np.testing.assert_allclose(a[:-1], -1.5, rtol=1e-12)
    assert a[-1] == 0.0
    np.testing.assert_array_equal(envelope_accel(s, np.full(s.size, 25.0)), 0.0)


@pytest.mark.parametrize("road", SHARP)
def test_the_curve_speed_holds_its_limit_on_the_suites_sharp_roads(road: str) -> None:
    """From 25 m/s at 2 m/s^2 (was 2.9-3.0 m/s^2 on the lane, +45-50 %: the P controller's
    2 s lag behind the envelope's braking)."""
    r, s, m = _run(road)
    limit = 2.0
    kappa = np.abs(np.interp(r.s, s.road.s, s.road.curvature))  # type: ignore[attr-defined]
    on_lane = r.v * r.v * kappa  # type: ignore[attr-defined]
    assert on_lane.max() <= (1.0 + SPEED_LIMIT_TOLERANCE) * limit
    assert on_lane.max() >= 0.95 * limit  # the limit is reached, not undercut
    assert m["speed_curve_unmet"] == 0 and m["end_reason"] == "completed"
    assert not any(line.startswith("speed:") for line in findings(m))


def test_an_envelope_the_car_cannot_follow_is_counted_and_said() -> None:
    """The car starts at the envelope's speed, so a route always leaves it room; a speed
    law that brakes at 1 m/s^2 (``max_accel``) behind an envelope braking at 1.5 cannot
    follow it: the steps over the limit are counted and said under the table."""
    base = scenario_io.load(ROOT / "scenarios" / "suite" / "midlane.toml")
    net = ROOT / "maps" / "suite" / SHARP[0] / f"{SHARP[0]}.net.xml"
    sc = base.model_copy(
        update={
            "route": base.route.model_copy(update={"map": str(net)}),
            "speed": base.speed.model_copy(update={"max_accel": 1.0}),
        }
    )
    s = setup(sc)
    r = Simulation(
        s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor,
        dt=sc.dt, route=sc.route, speed=sc.speed,
    ).run()  # fmt: skip
    m = evaluate(r, s.road)
    assert m["speed_curve_unmet"] > 0
    assert any(line.startswith("speed: the curve speed limit") for line in findings(m))

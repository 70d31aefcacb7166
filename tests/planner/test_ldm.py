"""The LDM planner: geometry, offsets against hand and map answers, nodes, joins, fallbacks."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from planner.clothoid import FitFailure, G1Fitter
from planner.geometry import lane_geometry
from planner.ldm import (
    DRIVER8_P,
    MARGIN_TOLERANCE,
    LDMParams,
    LDMPlanner,
    PlannerConfigError,
    body_clearance,
    lateral_demand,
    to_internal,
)
from planner.midlane import ZeroOffsets
from planner.offsets import ExtendedOffsets, LinearOffsets
from planner.params import check_node_distances
from planner.types import LaneModel, SpeedAhead, VehicleState, poly_eval
from sim.config.world import SensorParams
from sim.world.road import Road
from sim.world.sensor import LaneSensor
from tests.conftest import M62_NET, S_CURVE_NET, drive

P8 = to_internal(DRIVER8_P, "1e-3/m")


def _circle_lane(kappa: float) -> LaneModel:
    """A lane model whose mid-lane is the Taylor cubic of a circle of curvature kappa."""
    mid = np.array([0.0, 0.0, kappa / 2.0, 0.0])
    off = np.array([1.85, 0.0, 0.0, 0.0])
    return LaneModel(mid, mid + off, mid - off, 150.0, np.zeros(3), 0)


def _on_lane(
    road: Road, sensor: LaneSensor, s0: float, turning: bool = True
) -> tuple[VehicleState, LaneModel]:
    """A car on the lane centre at station ``s0``, heading along it (and, ``turning``, with
    the lane's yaw rate, so a first plan continues the lane's curvature), and its lane."""
    x, y = road.to_xy(s0, 0.0)
    yaw_rate = 25.0 * float(road.curvature_at(s0)) if turning else 0.0
    state = VehicleState(float(x), float(y), float(road.heading_at(s0)), 25.0, 0.0, 0.0, yaw_rate)
    sensor.reset(s0)
    return state, sensor.fit(state, 0)


def _drive(net, offsets, params=None, **loop):  # type: ignore[no-untyped-def]
    road = Road.from_net(net)
    planner = LDMPlanner(params or LDMParams(), offsets, 150.0, record=True)
    return road, planner, drive(road, planner, **loop)


def test_units_the_authors_matrix_is_per_1e3_per_m() -> None:
    np.testing.assert_allclose(P8, np.array(DRIVER8_P) * 1000.0)
    with pytest.raises(PlannerConfigError, match="curvature_unit"):
        to_internal(DRIVER8_P, "1/km")


def test_node_validation_is_the_parameter_models() -> None:
    assert check_node_distances([10, 39, 137], 150.0) == (10.0, 39.0, 137.0)
    assert check_node_distances([25], 150.0) == (25.0,)
    with pytest.raises(PlannerConfigError, match="strictly increasing"):
        check_node_distances([10, 10, 137], 150.0)
    with pytest.raises(PlannerConfigError, match=r"beyond the sensor's view range 150 m"):
        check_node_distances([10, 39, 160], 150.0)
    with pytest.raises(PlannerConfigError, match="at least one"):
        check_node_distances([], 150.0)
    with pytest.raises(PlannerConfigError, match="at least 1 m apart"):
        check_node_distances([0.5, 39], 150.0)  # from the car too
    # the model applies the same rule, and the planner checks its camera's view
    with pytest.raises(ValidationError, match="at least 1 m apart"):
        LDMParams(node_distances=(10.0, 10.5, 137.0))
    with pytest.raises(PlannerConfigError, match="view range 100 m"):
        LDMPlanner(LDMParams(), LinearOffsets(np.zeros((3, 3))), 100.0)


def _parabola_mean_curvature(k: float, x: np.ndarray) -> np.ndarray:
    """Mean curvature of y = k x^2 / 2 over [0, x1], [x1, x2], ... (closed form): the
    heading change over each arc divided by its length."""

    def arc(x: np.ndarray) -> np.ndarray:
        return x * np.sqrt(1 + (k * x) ** 2) / 2 + np.arcsinh(k * x) / (2 * k)

    xs = np.concatenate(([0.0], x))
    return np.asarray(np.diff(np.arctan(k * xs)) / np.diff(arc(xs)))


def test_nodes_at_straight_line_distances_and_mean_curvature_of_a_parabola() -> None:
    k = 1.0 / 500.0
    lane = _circle_lane(k)  # mid-lane y = k x^2 / 2
    geo = lane_geometry(lane, 0.0, 0.0, np.array([10.0, 39.0, 137.0]))
    np.testing.assert_allclose(np.hypot(geo.x, geo.y), [10.0, 39.0, 137.0], atol=1e-9)
    np.testing.assert_allclose(geo.y, poly_eval(lane.mid, geo.x), atol=1e-12)

    expected = _parabola_mean_curvature(k, geo.x)
    np.testing.assert_allclose(geo.kappa, expected, rtol=1e-9)
    assert expected[-1] == pytest.approx(k, rel=0.05)  # a parabola flattens: -4.8 %


def test_in_a_left_curve_driver8_moves_the_path_to_the_inside() -> None:
    kappa = 1.0 / 440.0  # the S-curve's left arc
    # on a constant curvature the offsets are the row sums of driver 8's matrix (0.129,
    # 0.123, 0.140 m per 1e-3 1/m) times the curvature: 0.293, 0.280, 0.318 m, inside
    const = LinearOffsets(P8).offsets(np.full(3, kappa), np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(const, np.array([0.129, 0.123, 0.140]) * kappa * 1e3, rtol=1e-12)
    planner = LDMPlanner(LDMParams(), LinearOffsets(P8), 150.0, record=True)
    state = VehicleState(0.0, 0.0, 0.0, 25.0, 0.0)
    planner.plan(0, state, lambda: _circle_lane(kappa))
    rec = planner.log[0]
    # the lane model is the circle's Taylor parabola, which flattens with distance: the
    # subsection means come from its closed form, and driver 8's large, opposite-signed
    # entries turn the small differences into 0.281, 0.315, 0.306 m
    geo = lane_geometry(_circle_lane(kappa), 0.0, 0.0, np.array([10.0, 39.0, 137.0]))
    expected = _parabola_mean_curvature(kappa, geo.x)
    np.testing.assert_allclose(rec.kappa, expected, rtol=1e-9)
    np.testing.assert_allclose(rec.delta, P8 @ expected, rtol=1e-9)
    np.testing.assert_allclose(rec.delta, [0.281, 0.315, 0.306], atol=0.001)
    assert np.all(rec.delta > 0.25)  # all three inside the left curve


def test_zero_offsets_keep_the_path_on_the_perceived_mid_lane() -> None:
    road, planner, _ = _drive(M62_NET, LinearOffsets(np.zeros((3, 3))))
    assert planner.fallbacks == 0
    # check every replan: the path against the lane model it was planned from
    road = Road.from_net(M62_NET)
    sensor = LaneSensor(road, SensorParams(), np.random.default_rng(0))
    gaps = []
    probe = LDMPlanner(LDMParams(), LinearOffsets(np.zeros((3, 3))), 150.0)
    for s0 in np.arange(50.0, road.length - 200.0, 47.0):
        state, lane = _on_lane(road, sensor, s0)
        probe.reset()
        path = probe.plan(0, state, lambda lane=lane: lane).path
        c, s = math.cos(state.yaw), math.sin(state.yaw)
        xv = c * (path.x - state.x) + s * (path.y - state.y)
        yv = c * (path.y - state.y) - s * (path.x - state.x)
        gap = np.abs(yv - poly_eval(lane.mid, xv))
        # the path starts at the car (the origin is the car's planned state), which is off
        # the *perceived* mid-lane by the camera's fit error c0; from the first node on,
        # it is on the mid-lane
        beyond = path.s >= 10.0
        gaps.append(float(gap[beyond].max()))
        assert gap.max() <= abs(lane.mid[0]) + 0.01
    # Exact to rounding on almost all of the route; where the camera's cubic bends
    # against itself (the entry of the S-curve, s = 7.50-7.57 km) a clothoid between nodes
    # 2 and 3 cannot follow the cubic's shape and the gap reaches 1.6 cm.
    g = np.array(gaps)
    assert np.median(g) < 1e-6
    assert np.mean(g < 0.01) > 0.99
    assert g.max() < 0.02


def test_the_planned_path_passes_through_its_offset_nodes() -> None:
    """Every g1 replan along the S-curve map (driver 8, the camera's lane models): the
    sampled path passes through each offset node to 1e-9 m without a gap between samples;
    and a chain of clothoids meets each pose it is fitted to (G1) to 1e-9."""
    road = Road.from_net(S_CURVE_NET)
    sensor = LaneSensor(road, SensorParams(), np.random.default_rng(0))
    checked, largest = 0, 0.0
    for s0 in np.arange(20.0, road.length - 200.0, 23.0):
        planner = LDMPlanner(LDMParams(), LinearOffsets(P8), 150.0, record=True)
        state, lane = _on_lane(road, sensor, s0)
        planner.plan(0, state, lambda lane=lane: lane)  # the first plan (a transition)
        path = planner.plan(30, state, lambda lane=lane: lane).path  # a g1 replan
        nodes = planner.log[-1].nodes
        largest = max(largest, float(np.abs(planner.log[-1].delta).max()))
        for nx, ny in nodes.T:
            assert np.hypot(path.x - nx, path.y - ny).min() < 1e-9
        step = np.hypot(np.diff(path.x), np.diff(path.y))
        assert step.max() < LDMParams().spacing + 1e-9  # no gap at a join
        checked += 1
    assert checked > 80
    assert largest > 0.2  # real offset nodes, not the mid-lane
    # a chain through known poses: each segment ends where the next starts
    fitter = G1Fitter()
    poses = [(0.0, 0.0, 0.0), (10.0, 0.3, 0.02), (39.0, 1.1, 0.05), (137.0, 9.0, 0.12)]
    segs = [fitter.fit(*a, *b) for a, b in itertools.pairwise(poses)]
    for seg, end in zip(segs, poses[1:], strict=True):
        assert not isinstance(seg, FitFailure)
        x, y, th = seg.end_pose()
        assert math.hypot(x - end[0], y - end[1]) < 1e-9
        assert abs(th - end[2]) < 1e-9


def test_the_offsets_are_p_times_the_road_curvature_ahead() -> None:
    """With the map's curvature as input (an HD-map planner), each plan's offsets are
    driver 8's matrix times the mean road curvature between the car and its nodes,
    integrated here from the map (Simpson's rule on 0.1 m samples)."""
    from scipy.integrate import simpson

    road = Road.from_net(M62_NET)
    sensor = LaneSensor(
        road, SensorParams(), np.random.default_rng(0), curvature_map=road.curvature
    )
    worst_kappa, worst_delta = 0.0, 0.0
    for s0 in np.arange(50.0, road.length - 200.0, 97.0):
        planner = LDMPlanner(
            LDMParams(curvature_source="road"), LinearOffsets(P8), 150.0, record=True
        )
        state, lane = _on_lane(road, sensor, s0, turning=False)
        planner.plan(0, state, lambda lane=lane: lane)
        rec = planner.log[-1]
        s_nodes, _ = road.to_frenet(rec.nodes[0], rec.nodes[1])
        bounds = np.concatenate(([s0], s_nodes))
        expected = np.array(
            [
                simpson(road.curvature_at(np.linspace(a, b, 1001)), dx=(b - a) / 1000) / (b - a)
                for a, b in itertools.pairwise(bounds)
            ]
        )
        worst_kappa = max(worst_kappa, float(np.abs(rec.kappa - expected).max()))
        worst_delta = max(worst_delta, float(np.abs(rec.delta - P8 @ expected).max()))
    # the planner measures the subsections along the camera's cubic and averages 1 m
    # samples, the test integrates along the map to the projected nodes
    assert worst_kappa < 1e-6
    assert worst_delta < 0.003


def test_a_failed_fit_keeps_the_old_path_and_is_counted() -> None:
    class Flaky:
        calls = 0

        def offsets(self, kappa, x, y):  # type: ignore[no-untyped-def]
            self.calls += 1
            return np.full(kappa.shape, np.nan if self.calls == 2 else 0.0)

    planner = LDMPlanner(LDMParams(period=1), Flaky(), 150.0)
    lane = _circle_lane(1e-3)
    state = VehicleState(0.0, 0.0, 0.0, 25.0, 0.0)
    first = planner.plan(0, state, lambda: lane)
    second = planner.plan(1, state, lambda: lane)
    assert first.replanned and not second.replanned
    assert second.path is first.path
    assert planner.fallbacks == 1
    assert planner.plan(2, state, lambda: lane).replanned


def test_event_triggers_deviation_and_path_running_out() -> None:
    lane = _circle_lane(0.0)
    params = LDMParams(
        node_distances=(10.0, 20.0),
        period=10_000,
        max_deviation=0.3,
        min_remaining=12.0,
    )
    planner = LDMPlanner(params, LinearOffsets(np.zeros((2, 2))), 150.0)
    planner.plan(0, VehicleState(0.0, 0.0, 0.0, 25.0, 0.0), lambda: lane)
    # on the path, far from its end: no replan
    assert not planner.plan(1, VehicleState(2.0, 0.1, 0.0, 25.0, 0.0), lambda: lane).replanned
    # 0.5 m off the path: replan
    assert planner.plan(2, VehicleState(2.5, 0.5, 0.0, 25.0, 0.0), lambda: lane).replanned
    # 10 m of a 20 m path left: replan
    assert planner.plan(3, VehicleState(12.6, 0.5, 0.0, 25.0, 0.0), lambda: lane).replanned
    assert planner.event_replans == 2


def test_eldm_uses_separate_left_and_right_matrices_and_a_straight_offset() -> None:
    model = ExtendedOffsets(np.eye(3) * 100.0, np.eye(3) * 300.0, np.full(3, -0.1))
    k = np.array([1e-3, -1e-3, 0.0])
    dummy = np.zeros(3)
    np.testing.assert_allclose(model.offsets(k, dummy, dummy), [0.0, -0.4, -0.1])


def test_curvature_change_event_replans_when_the_preview_bends() -> None:
    params = LDMParams(period=10_000, curvature_change=2e-4, curvature_check_period=5)
    planner = LDMPlanner(params, LinearOffsets(np.zeros((3, 3))), 150.0)
    straight, bend = _circle_lane(0.0), _circle_lane(1e-3)
    state = VehicleState(0.0, 0.0, 0.0, 25.0, 0.0)
    assert planner.plan(0, state, lambda: straight).replanned
    # the bend is seen at k = 3, but the preview is checked only every 5 cycles
    assert not planner.plan(3, state, lambda: bend).replanned
    assert planner.plan(5, state, lambda: bend).replanned
    assert planner.event_replans == 1
    # the new plan saw the bend: the same preview is no change
    assert not planner.plan(10, state, lambda: bend).replanned
    # a change below the threshold is no event either
    assert not planner.plan(15, state, lambda: _circle_lane(1.1e-3)).replanned


def test_replan_now_and_the_failure_log() -> None:
    class Flaky:
        calls = 0

        def offsets(self, kappa, x, y):  # type: ignore[no-untyped-def]
            self.calls += 1
            return np.full(kappa.shape, np.nan if self.calls == 2 else 0.0)

    planner = LDMPlanner(LDMParams(period=10_000), Flaky(), 150.0)
    lane = _circle_lane(1e-3)
    state = VehicleState(0.0, 0.0, 0.0, 25.0, 0.0)
    assert planner.plan(0, state, lambda: lane).replanned
    assert not planner.plan(1, state, lambda: lane).replanned
    planner.replan_now()
    assert not planner.plan(2, state, lambda: lane).replanned  # its fit failed: old path
    # NaN offsets put the first node nowhere: the reason names the segment and why
    assert planner.failures == [(2, "segment 1: coincident points (nan m apart)")]
    assert planner.fallbacks == 1
    planner.replan_now()
    assert planner.plan(3, state, lambda: lane).replanned


def _g2(**kw: object) -> LDMPlanner:
    return LDMPlanner(LDMParams(path="g2", **kw), LinearOffsets(P8), 150.0, record=True)  # type: ignore[arg-type]


def test_g2_continues_the_path_it_replaces_and_passes_its_far_nodes() -> None:
    planner = _g2(period=30)
    lane = _circle_lane(2e-3)
    start = VehicleState(0.0, 0.0, 0.0, 25.0, 0.0)
    first = planner.plan(0, start, lambda: lane).path
    # half-way along the first path, a new lane model (a sharper curve): a replan
    i = 20
    state = VehicleState(float(first.x[i]), float(first.y[i]), float(first.heading[i]), 25.0, 0.0)
    second = planner.plan(30, state, lambda: _circle_lane(3e-3)).path
    assert second.x[0] == pytest.approx(first.x[i], abs=1e-9)
    assert second.y[0] == pytest.approx(first.y[i], abs=1e-9)
    assert second.heading[0] == pytest.approx(first.heading[i], abs=1e-9)
    assert second.curvature[0] == pytest.approx(first.curvature[i], abs=1e-9)
    # beyond the transition (1.5 s at 25 m/s = 37.5 m) the path passes through the nodes
    nodes = planner.log[-1].nodes
    for n in (1, 2):
        gap = np.hypot(second.x - nodes[0, n], second.y - nodes[1, n]).min()
        assert gap < 1e-9
    # and its curvature has no step anywhere (1 m samples)
    assert np.abs(np.diff(second.curvature)).max() < 1e-3


def test_the_first_plan_continues_the_cars_curvature() -> None:
    kappa = 2e-3
    for path in ("g1", "g2"):
        planner = LDMPlanner(LDMParams(path=path), LinearOffsets(P8), 150.0)
        state = VehicleState(0.0, 0.0, 0.0, 25.0, 0.0, 0.0, 25.0 * kappa)
        first = planner.plan(0, state, lambda: _circle_lane(kappa)).path
        assert first.curvature[0] == pytest.approx(kappa, abs=1e-12), path


def test_lane_bound_keeps_the_body_in_the_lane_the_camera_sees() -> None:
    """The nodes within the lane less half the body and the margin; then the body on the
    whole path (a zigzag through them turns it, its corners swing out) scaled back until it
    keeps the margin too."""

    class Wide:
        def offsets(self, kappa, x, y):  # type: ignore[no-untyped-def]
            return np.array([1.2, -1.2, 1.2])

    mid = np.zeros(4)
    half = np.array([1.5, 0.0, 0.0, 0.0])  # a 3.0 m lane
    lane = LaneModel(mid, mid + half, mid - half, 150.0, np.zeros(3), 0)
    state = VehicleState(0.0, 0.0, 0.0, 25.0, 0.0)
    fixed = LDMPlanner(LDMParams(offset_bound="fixed", path="g2"), Wide(), 150.0, record=True)
    fixed.plan(0, state, lambda: lane)
    np.testing.assert_allclose(fixed.log[0].delta, [1.2, -1.2, 1.2])
    node_bound = 1.5 - 1.814 / 2 - 0.1
    bounded = LDMPlanner(LDMParams(offset_bound="lane", path="g2"), Wide(), 150.0, record=True)
    path = bounded.plan(0, state, lambda: lane).path
    delta = bounded.log[0].delta
    assert np.all(np.abs(delta) <= node_bound + 1e-12)
    assert np.abs(delta).min() > 0.9 * node_bound  # scaled back, not given up
    assert bounded.margin_kept == 1 and bounded.margin_unmet == 0
    clearance = body_clearance(path, state, lane, bounded.body)
    assert clearance >= 0.1 - MARGIN_TOLERANCE
    assert clearance <= 0.1 + 0.01  # the largest offsets that keep it (8 bisections)


def test_a_lane_too_narrow_for_the_margin_says_so() -> None:
    """A 2.2 m lane: the 1.814 m body has 0.19 m each side, less than a 0.3 m margin."""
    mid = np.zeros(4)
    half = np.array([1.1, 0.0, 0.0, 0.0])
    lane = LaneModel(mid, mid + half, mid - half, 150.0, np.zeros(3), 0)
    params = LDMParams(offset_bound="lane", margin=0.3, path="g2")
    planner = LDMPlanner(params, LinearOffsets(P8), 150.0)
    planner.plan(0, VehicleState(0.0, 0.0, 0.0, 25.0, 0.0), lambda: lane)
    assert planner.margin_unmet == 1


def test_lateral_demand_is_at_the_speed_the_car_will_have() -> None:
    """A path on a circle of R = 200 m: 25 m/s asks 3.125 m/s^2, the 20 m/s the car will
    have there 2.0."""
    lane = _circle_lane(1.0 / 200.0)
    state = VehicleState(0.0, 0.0, 0.0, 25.0, math.atan(2.686 / 200.0), 0.0, 25.0 / 200.0)
    planner = LDMPlanner(LDMParams(path="g2"), LinearOffsets(np.zeros((3, 3))), 150.0)
    path = planner.plan(0, state, lambda: lane).path
    assert lateral_demand(path, state, lane) == pytest.approx(625.0 / 200.0, rel=1e-3)
    d = np.array([0.0, 400.0])
    slower = replace(lane, speed_ahead=SpeedAhead(lambda: (d, np.array([20.0, 20.0]))))
    assert lateral_demand(path, state, slower) == pytest.approx(400.0 / 200.0, rel=1e-3)
    # slowing down ahead: the limit is held at the speed there, not the speed now
    limited = LDMPlanner(LDMParams(path="g2", max_lateral_accel=2.5), LinearOffsets(P8), 150.0)
    limited.plan(0, state, lambda: slower)
    assert limited.accel_unmet == 0
    now = LDMPlanner(LDMParams(path="g2", max_lateral_accel=2.5), LinearOffsets(P8), 150.0)
    now.plan(0, state, lambda: lane)
    assert now.accel_unmet == 1  # at 25 m/s the circle itself asks 3.1


def test_nodes_are_pulled_into_a_short_lane_model() -> None:
    planner = LDMPlanner(LDMParams(), LinearOffsets(P8), 150.0, record=True)
    mid = np.array([0.0, 0.0, 1e-3, 0.0])
    off = np.array([1.85, 0.0, 0.0, 0.0])
    short = LaneModel(mid, mid + off, mid - off, 61.0, np.zeros(3), 0)
    path = planner.plan(0, VehicleState(0.0, 0.0, 0.0, 25.0, 0.0), lambda: short).path
    assert planner.short_preview == 1
    assert path.x.max() <= 61.0


def test_body_clearance_known_answers() -> None:
    """A straight path 0.3 m left of the centre of a 3.5 m lane: the body (1.814 m) keeps
    1.75 - 0.907 - 0.3 = 0.543 m to the left line; turned by 0.01 rad its front-left
    corner swings out by 3.67 m x 0.01 more."""
    from planner.ldm import Body

    mid = np.zeros(4)
    half = np.array([1.75, 0.0, 0.0, 0.0])
    lane = LaneModel(mid, mid + half, mid - half, 150.0, np.zeros(3), 0)
    x = np.arange(0.0, 100.0, 1.0)
    body = Body(1.814, 4.659 - 0.9865, -0.9865)
    state = VehicleState(0.0, 0.0, 0.0, 20.0, 0.0)
    from planner.types import PlannedPath

    straight = PlannedPath.from_points(x, np.full_like(x, 0.3), np.zeros_like(x), np.zeros_like(x))
    assert body_clearance(straight, state, lane, body) == pytest.approx(
        1.75 - 0.907 - 0.3, abs=1e-12
    )
    turned = PlannedPath.from_points(
        x, np.full_like(x, 0.3), np.full_like(x, 0.01), np.zeros_like(x)
    )
    expected = 1.75 - 0.3 - (math.sin(0.01) * body.front + math.cos(0.01) * 0.907)
    assert body_clearance(turned, state, lane, body) == pytest.approx(expected, abs=1e-12)
    # points before the lead (0.5 s at 20 m/s = 10 m) do not count
    near = straight.y.copy()
    near[:10] = 1.0
    early = PlannedPath.from_points(x, near, np.zeros_like(x), np.zeros_like(x))
    assert body_clearance(early, state, lane, body) == pytest.approx(1.75 - 0.907 - 0.3, abs=1e-12)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(
    st.tuples(st.floats(-1.0, 1.0), st.floats(-0.05, 0.05), st.floats(-3e-3, 3e-3),
              st.floats(-1e-5, 1e-5)),
    st.floats(30.0, 150.0),  # the camera's range
    st.floats(-0.8, 0.8),  # the car's offset from the first path [m]
    st.floats(-0.05, 0.05),  # its heading error [rad]
    st.floats(-math.pi, math.pi),  # its yaw
    st.booleans(),  # a path to continue
)  # fmt: skip
def test_the_compiled_zero_offset_plan_is_plan_paths(c, view, dy, dyaw, yaw, continues) -> None:  # type: ignore[no-untyped-def]
    """The mid-lane's plan in one compiled call (zero offsets, g2) gives plan_path's general
    steps' path to the bit (or its failure, word for word), from the car or from a path it
    follows: the general steps run for a linear model whose P is zero."""
    mid = np.array(c)
    half = np.array([1.75, 0.0, 0.0, 0.0])
    lane = LaneModel(mid, mid + half, mid - half, view, np.zeros(3), 0)
    params = LDMParams(path="g2", node_distances=(10.0, 39.0, 137.0))
    fused = LDMPlanner(params, ZeroOffsets(), 150.0)
    general = LDMPlanner(params, LinearOffsets(np.zeros((3, 3))), 150.0)
    car = VehicleState(3.0, -2.0, yaw, 24.0, 0.01, 0.0, 0.05)
    previous = None
    if continues:
        first = general.plan_path(0, car, lane, None)
        assume(not isinstance(first, FitFailure))
        previous = first
        c_, s_ = math.cos(yaw), math.sin(yaw)
        car = car._replace(x=car.x + 6.0 * c_ - dy * s_, y=car.y + 6.0 * s_ + dy * c_,
                           yaw=yaw + dyaw)  # fmt: skip
    for planner in (fused, general):
        planner._path = previous
        planner.short_preview = 0
    a = fused.plan_path(30, car, lane, previous)
    b = general.plan_path(30, car, lane, previous)
    if isinstance(b, FitFailure):
        assert a == b
        return
    assert not isinstance(a, FitFailure)
    np.testing.assert_array_equal(a.rows, b.rows)
    np.testing.assert_array_equal(fused._last_kappa, general._last_kappa)
    assert fused.short_preview == general.short_preview

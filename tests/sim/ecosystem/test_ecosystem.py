"""The gymnasium environment and highway-env on our maps."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sim.cli import main
from sim.config.world import VehicleParams
from sim.world.road import Road
from sim.world.vehicle import DYNAMIC
from tests.conftest import ROOT, S_CURVE_NET


@pytest.mark.parametrize("env_id", ["ldmsim/M62-v0", "ldmsim/SCurve-v0"])
def test_check_env_passes_and_reset_is_reproducible(env_id: str) -> None:
    env = gym.make(f"sim.ecosystem.gym_env:{env_id}")
    check_env(env.unwrapped, skip_render_check=True)
    a, _ = env.reset(seed=11)
    b, _ = env.reset(seed=11)
    np.testing.assert_array_equal(a, b)
    c, _ = env.reset(seed=12)
    assert not np.array_equal(a, c)
    obs, reward, terminated, _, _ = env.step(np.zeros(3, dtype=np.float32))
    assert env.observation_space.contains(obs)
    assert -1.0 < reward <= 0.0 and not terminated


@pytest.mark.parametrize(
    ("steer", "reason"),
    [(0.02, "off_road"), (0.2, "beyond_grip")],  # 4.7 and 46 m/s^2 at 25 m/s
)
def test_steering_mode_ends_if_steered_off(steer: float, reason: str) -> None:
    env = gym.make("sim.ecosystem.gym_env:ldmsim/SCurve-v0", action_mode="steering")
    env.reset(seed=0)
    done = False
    for _ in range(1000):
        _, _, done, _, info = env.step(np.array([steer], dtype=np.float32))
        if done:
            break
    assert done
    assert info["reason"] == reason
    if reason == "off_road":
        assert info["episode"]["border_violation_ratio"] > 0.0


def test_an_episode_says_why_it_ended() -> None:
    env = gym.make("sim.ecosystem.gym_env:ldmsim/SCurve-v0", max_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
    assert truncated and not terminated
    assert info["reason"] == "time_limit"
    assert info["episode"]["steps"] == 3 * 30  # three planning cycles of 30 steps


@pytest.mark.slow
def test_highway_env_vehicles_drive_on_our_road() -> None:
    from highway_env.vehicle.behavior import IDMVehicle

    from sim.ecosystem.highway import highway_road

    road = highway_road(Road.from_net(S_CURVE_NET))
    lane = road.network.get_lane(("start", "end", 0))
    car = IDMVehicle(road, lane.position(10.0, 0.0), lane.heading_at(10.0), 25.0)
    road.vehicles.append(car)
    for _ in range(40 * 10):  # 40 s at 10 Hz: through the S-curve
        road.act()
        road.step(0.1)
    s, d = lane.local_coordinates(car.position)
    assert s > 800.0  # it drove on along the lane
    assert abs(d) < 0.5  # and stayed in it, through the S-curve


def test_render_draws_the_worst_curve_with_borders_path_and_car(tmp_path: Path) -> None:
    import json

    from PIL import Image

    from sim.ecosystem.highway import render_window

    run = tmp_path / "run"
    scen = ROOT / "scenarios" / "smoke" / "s_curve_ldm_pure_pursuit.toml"
    assert main(["run", str(scen), "-o", str(run)]) == 0
    metrics = json.loads((run / "metrics.json").read_text())
    worst = next(c for c in metrics["curves"] if c["number"] == metrics["worst_curve"])
    a, b, what = render_window(metrics, np.array([0.0, 2000.0]))
    assert (a, b) == (worst["s_start"] - 150.0, worst["s_end"] + 150.0)
    assert what == f"the worst curve {worst['number']}"
    gif = tmp_path / "run.gif"
    assert main(["render", str(run), "-o", str(gif), "--from", "900", "--to", "1000"]) == 0
    im = Image.open(gif)
    assert im.n_frames == 8  # 100 m at 25 m/s, a frame every 10 steps
    im.seek(4)
    px = np.asarray(im.convert("RGB")).astype(int)
    # the grey ground, the white borders, the yellow car and the blue planned path
    assert (px == [100, 100, 100]).all(axis=2).mean() > 0.5
    assert ((px[..., 0] > 200) & (px[..., 1] > 200) & (px[..., 2] > 200)).sum() > 200
    assert ((px[..., 0] > 200) & (px[..., 1] > 200) & (px[..., 2] < 100)).any()
    assert ((px[..., 2] > 200) & (px[..., 0] < 100)).sum() > 50
    assert main(["render", str(run), "-o", str(gif), "--curve", "7"]) == 2  # no curve 7


def test_our_dynamic_bicycle_agrees_with_highway_envs() -> None:
    """The same steering through highway-env's BicycleVehicle and ours, its parameters.

    Both integrate with RK4 at 10 ms. They differ by our steering lag (10 ms: a yaw-rate
    lag of about r * tau = 1 mrad, a few cm of position over the run) and highway-env's
    atan2 slip angles (alpha^3 / 3, below 1e-4 relative here): 5 cm and 3 mrad.
    """
    from highway_env.road.lane import StraightLane
    from highway_env.road.road import Road, RoadNetwork
    from highway_env.vehicle.dynamics import BicycleVehicle as B

    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 0.0], [1000.0, 0.0]))
    hv = B(Road(net), [0.0, 0.0], 0.0, 15.0)
    # highway-env's toy car (1 kg) is outside the ranges a scenario file accepts
    p = VehicleParams.model_construct(
        wheelbase=B.LENGTH_A + B.LENGTH_B,
        lf=B.LENGTH_A,
        mass=B.MASS,
        yaw_inertia=B.INERTIA_Z,
        cornering_stiffness_front=2 * B.FRICTION_FRONT,
        cornering_stiffness_rear=2 * B.FRICTION_REAR,
        max_steer=1.0,
        max_steer_rate=100.0,
        steer_time_constant=0.01,
        tyre="linear",  # highway-env's tyres are linear
    )
    step = DYNAMIC.stepper(p)
    dt = 0.01
    state = (-p.lr, 0.0, 0.0, 15.0, 0.0, 0.0, 0.0)  # rear axle behind the CG at the origin
    worst_pos = worst_heading = 0.0
    for k in range(1000):
        delta = 0.05 * math.sin(2 * math.pi * 0.3 * k * dt)
        hv.act({"steering": delta, "acceleration": 0.0})
        hv.step(dt)
        state = step(state, (delta, 0.0), dt)
        cg = (state[0] + p.lr * math.cos(state[2]), state[1] + p.lr * math.sin(state[2]))
        worst_pos = max(worst_pos, math.dist(cg, hv.position))
        worst_heading = max(worst_heading, abs(state[2] - hv.heading))
    assert abs(hv.position[1]) > 5.0  # the manoeuvre is not trivial: metres of lateral travel
    assert worst_pos < 0.05
    assert worst_heading < 3e-3


def test_the_environment_module_registers_its_ids_and_steps_the_loop() -> None:
    import gymnasium as gym

    from sim.ecosystem.gym_env import LDMEnv, register_envs

    register_envs()  # idempotent
    register_envs()
    assert {"ldmsim/M62-v0", "ldmsim/SCurve-v0"} <= set(gym.registry)
    env = LDMEnv("SCurve", action_mode="steering", max_steps=3)
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    obs, reward, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
    assert env.observation_space.contains(obs) and np.isfinite(reward)
    with pytest.raises(ValueError, match="map_name"):
        LDMEnv("Nowhere")


def test_force_without_a_way_to_tell_an_earlier_export_replaces_nothing(
    tmp_path: Path,
) -> None:
    """check_target trusted a caller that passed neither a marker nor ``ours``: --force then
    replaced any file. It now keeps it (no caller does so today; the rule stands alone)."""
    from sim.config.errors import UserError
    from sim.ecosystem.output import check_target

    f = tmp_path / "someone_elses.xml"
    f.write_text("<mine/>")
    with pytest.raises(UserError, match="--force replaces only an earlier export it can tell"):
        check_target(f, True)
    assert f.read_text() == "<mine/>"

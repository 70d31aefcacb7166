"""A gymnasium environment: learn node offsets (or steering) on Main Road 62.

Ids ``ldmsim/M62-v0`` (the 40 km road) and ``ldmsim/SCurve-v0`` (the smoke map), both
registered when this module is imported. Gymnasium 1.x no longer loads plugins from
entry points (the ``gymnasium.envs`` entry point of ldmsim is kept for older releases),
so name the module in the id::

    env = gymnasium.make("sim.ecosystem.gym_env:ldmsim/SCurve-v0")

**Actions** (``action_mode``): ``"offsets"`` (default), the three node offsets [m] of one
LDM planning cycle, in ``[-1.25, 1.25]``: the agent replaces the offset model, and one
``step`` is one planning cycle (30 loop steps, 1.5 s); or ``"steering"``, the road-wheel
angle command [rad] of one 0.05 s loop step (the agent replaces planner and controller).

**Observation** (float32, 18 values): the lane model's mid, left and right cubic
coefficients (12, lowest order first), the three subsection curvatures [1/m] of the node
model, and the car's speed [m/s], road-wheel angle [rad] and lateral offset from the lane
centre [m].

**Reward**: closeness to a human reference path, ``-|d - d_human|`` averaged over the
steps of the action [m], minus 1 per step whose body is over a lane border. The human is
a synthetic driver of :mod:`sim.study.human` (seeded, fixed per environment). **Termination**:
the car leaves the road (lateral offset beyond one lane width); truncation at the end of
the route. ``reset(seed=...)`` draws the start station from the environment's generator,
so the same seed gives the same episode.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from controllers.pure_pursuit import PurePursuit
from planner.ldm import DEFAULT_NODES, LDMParams, LDMPlanner, lane_geometry
from planner.types import LaneModel, PlannedPath, VehicleState
from sim.study.human import DriverTraits, human_path
from sim.world.road import Road
from sim.world.sensor import LaneSensor, SensorParams
from sim.world.vehicle import KINEMATIC, VehicleParams

ROOT = Path(__file__).resolve().parents[2]
MAPS = {
    "M62": ROOT / "maps" / "m62" / "m62.net.xml",
    "SCurve": ROOT / "maps" / "s_curve" / "s_curve.net.xml",
}
DT = 0.05
PERIOD = 30


class _ActionOffsets:
    """The offset model the agent drives: the last action."""

    def __init__(self) -> None:
        self.delta = np.zeros(3)

    def offsets(
        self, kappa: NDArray[np.float64], x: NDArray[np.float64], y: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        return self.delta


class LDMEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Node offsets (or steering) on an ldmsim map, rewarded for driving like a human."""

    metadata = {"render_modes": []}  # noqa: RUF012  (gymnasium's own convention)

    def __init__(
        self,
        map_name: str = "SCurve",
        action_mode: str = "offsets",
        driver_seed: int = 0,
        speed: float = 25.0,
    ) -> None:
        if map_name not in MAPS:
            raise ValueError(f"map_name {map_name!r} is not one of {list(MAPS)}")
        if action_mode not in ("offsets", "steering"):
            raise ValueError(f"action_mode {action_mode!r} is not 'offsets' or 'steering'")
        self.road = Road.from_net(MAPS[map_name])
        self.action_mode = action_mode
        self.speed = speed
        self.vehicle = VehicleParams()
        self._advance = KINEMATIC.stepper(self.vehicle)
        human = human_path(
            self.road,
            DriverTraits("reference", cut_left=150.0, cut_right=120.0, side_bias=-0.05),
            np.random.default_rng(driver_seed),
        )
        self._human_s, self._human_d = human.s, human.d
        self._stop = self.road.length - 155.0
        if action_mode == "offsets":
            self.action_space = spaces.Box(-1.25, 1.25, shape=(3,), dtype=np.float32)
        else:
            self.action_space = spaces.Box(-0.5, 0.5, shape=(1,), dtype=np.float32)
        high = np.full(18, np.finfo(np.float32).max, dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self._offsets = _ActionOffsets()
        self._planner = LDMPlanner(LDMParams(offset_limit=1.25), self._offsets, 150.0)
        self._controller = PurePursuit()
        self._sensor = LaneSensor(self.road, SensorParams(), np.random.default_rng(0))
        self._state: tuple[float, ...] = ()
        self._k = 0
        self._s = 0.0
        self._lane: LaneModel | None = None

    # -- helpers -------------------------------------------------------------------
    def _vs(self) -> VehicleState:
        x = self._state
        return VehicleState(
            x[0], x[1], x[2], x[3], x[4], 0.0, x[3] * math.tan(x[4]) / self.vehicle.wheelbase
        )

    def _observe(self) -> NDArray[np.float32]:
        vs = self._vs()
        lane = self._sensor.fit(vs, self._k)
        self._lane = lane
        geo = lane_geometry(lane, 0.0, 0.0, np.array(DEFAULT_NODES))
        s, d = self.road.centre.locate_near(vs.x, vs.y, self._s)
        self._s = s
        obs = np.concatenate((lane.mid, lane.left, lane.right, geo.kappa, [vs.v, vs.steer, d]))
        return obs.astype(np.float32)

    def _one_step(self, steer: float) -> tuple[float, bool]:
        self._state = self._advance(self._state, (steer, 0.0), DT)
        self._k += 1
        vs = self._vs()
        s, d = self.road.centre.locate_near(vs.x, vs.y, self._s)
        self._s = s
        human = float(np.interp(s, self._human_s, self._human_d))
        half = 0.5 * self.road.lane_width
        body = 0.5 * self.vehicle.width
        over = abs(d) + body > half
        return -abs(d - human) - (1.0 if over else 0.0), abs(d) > self.road.lane_width

    # -- gymnasium API ---------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start at a random station of the first half of the route, on the lane centre."""
        super().reset(seed=seed)
        s0 = float(self.np_random.uniform(0.0, 0.5 * self._stop))
        x, y = self.road.to_xy(s0, 0.0)
        yaw = float(self.road.heading_at(s0))
        steer = math.atan(self.vehicle.wheelbase * float(self.road.curvature_at(s0)))
        self._state = (float(x), float(y), yaw, self.speed, steer)
        self._k = 0
        self._s = s0
        self._planner.reset()
        self._controller.reset()
        self._sensor.reset(s0)
        return self._observe(), {"station": s0}

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """One planning cycle (offsets) or one loop step (steering)."""
        a = np.asarray(action, dtype=float)
        rewards: list[float] = []
        terminated = False
        if self.action_mode == "steering":
            r, terminated = self._one_step(float(np.clip(a[0], -0.5, 0.5)))
            rewards.append(r)
        else:
            self._offsets.delta = np.clip(a, -1.25, 1.25)
            lane = self._lane
            assert lane is not None
            self._planner._due = True  # the agent's offsets: plan now
            path: PlannedPath = self._planner.plan(self._k, self._vs(), lambda: lane).path
            for _ in range(PERIOD):
                steer = self._controller.steer(self._vs(), path, False)
                r, terminated = self._one_step(steer)
                rewards.append(r)
                if terminated or self._s >= self._stop:
                    break
        truncated = (not terminated) and self._s >= self._stop
        obs = self._observe()
        return obs, float(np.mean(rewards)), terminated, truncated, {"station": self._s}


def register_envs() -> None:
    """Register ``ldmsim/M62-v0`` and ``ldmsim/SCurve-v0`` (idempotent)."""
    for name in MAPS:
        env_id = f"ldmsim/{name}-v0"
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="sim.ecosystem.gym_env:LDMEnv",
                kwargs={"map_name": name},
                max_episode_steps=2000 if name == "M62" else 200,
            )


register_envs()

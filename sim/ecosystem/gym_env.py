"""A gymnasium environment: learn node offsets (or steering) on Main Road 62.

Ids ``ldmsim/M62-v0`` (the 40 km road) and ``ldmsim/SCurve-v0`` (the smoke map), both
registered when this module is imported. Gymnasium 1.x no longer loads plugins from
entry points (the ``gymnasium.envs`` entry point of ldmsim is kept for older releases),
so name the module in the id::

    env = gymnasium.make("sim.ecosystem.gym_env:ldmsim/SCurve-v0")

The environment steps the same closed loop as ``ldmsim run`` (:class:`sim.run.loop.
Simulation`, parts from :func:`sim.run.assemble.setup`): an LDM planner whose offset model
is the agent, pure pursuit, the kinematic bicycle, a clean lane camera.

**Actions** (``action_mode``): ``"offsets"`` (default), the three node offsets [m] of one
LDM planning cycle, in ``[-1.25, 1.25]``: the agent replaces the offset model, and one
``step`` is one planning cycle (30 loop steps, 1.5 s), tracked by pure pursuit or the
``controller`` table given (a plugin's too: ``gym.make(..., controller={"kind":
"python", "entry": "pkg.mod:Cls"})``); or ``"steering"``, the road-wheel
angle command [rad] of one 0.05 s loop step (the agent replaces planner and controller;
the mid-lane planner only records where the lane is).

**Observation** (float32, 18 values): the lane model's mid, left and right cubic
coefficients (12, lowest order first), the three subsection curvatures [1/m] of the node
model, and the car's speed [m/s], road-wheel angle [rad] and lateral offset from the lane
centre [m].

**Reward**: closeness to a human reference path, ``-|d - d_human|`` averaged over the
steps of the action [m], minus 1 per step whose body is over a lane border. The human is
a synthetic driver of :mod:`sim.study.human` (seeded, fixed per environment).
**Termination**: the car leaves the road (lateral offset beyond one lane width) or asks
more of the tyres than the road gives for half a second (it slides: ``beyond_grip``,
:mod:`sim.run.step`); truncation at the end of the route. ``reset(seed=...)`` draws the
start station from the environment's generator, so the same seed gives the same
episode. ``info`` carries the station and, at the end of an episode, ``reason``
(``off_road``, ``wrong_way``, ``beyond_grip``, ``route_end`` or ``time_limit``) and
``episode`` (the run metrics of the episode).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from planner.geometry import lane_geometry
from planner.params import DEFAULT_NODES
from planner.types import PlannedPath, VehicleState
from sim.config import scenario as scenario_io
from sim.config.catalog import select
from sim.config.data import shipped_map
from sim.config.world import RouteConfig
from sim.run.assemble import setup
from sim.run.loop import Simulation
from sim.run.step import OFF_ENDINGS
from sim.study.human import DriverTraits, human_path

MAPS = {"M62": "m62", "SCurve": "s_curve"}
PERIOD = 30  # [cycles] of one offsets action
OFFSET_LIMIT = 1.25  # [m]


class _ActionOffsets:
    """The offset model the agent drives: the last action."""

    def __init__(self) -> None:
        self.delta = np.zeros(3)

    def offsets(
        self, kappa: NDArray[np.float64], x: NDArray[np.float64], y: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        return self.delta


class _ActionSteering:
    """The controller the agent drives: the last action."""

    def __init__(self) -> None:
        self.command = 0.0

    def reset(self) -> None:
        self.command = 0.0

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        return self.command


class LDMEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Node offsets (or steering) on an ldmsim map, rewarded for driving like a human."""

    metadata = {"render_modes": []}  # noqa: RUF012  (gymnasium's own convention)

    def __init__(
        self,
        map_name: str = "SCurve",
        action_mode: str = "offsets",
        driver_seed: int = 0,
        speed: float = 25.0,
        max_steps: int | None = None,
        controller: dict[str, Any] | None = None,
    ) -> None:
        """``max_steps``: actions per episode before it is truncated (``time_limit``);
        ``controller``: the ``[controller]`` table under the agent's offsets (default
        pure pursuit), e.g. a plugin's ``{"kind": "python", "entry": "pkg.mod:Cls"}``."""
        if map_name not in MAPS:
            raise ValueError(f"map_name {map_name!r} is not one of {list(MAPS)}")
        if action_mode not in ("offsets", "steering"):
            raise ValueError(f"action_mode {action_mode!r} is not 'offsets' or 'steering'")
        self.action_mode = action_mode
        planner: dict[str, Any] = {"kind": "midlane", "period": 1}
        if action_mode == "offsets":
            planner = {
                "kind": "ldm",
                "zero_offsets": True,  # replaced by the agent's offsets
                "offset_limit": OFFSET_LIMIT,
                "period": PERIOD,
            }
        self.scenario = scenario_io.from_dict(
            {
                "name": f"gym_{map_name}_{action_mode}",
                "route": {"map": str(shipped_map(MAPS[map_name]))},
                "speed": {"value": speed},
                "planner": planner,
                "controller": controller or {"kind": "pure_pursuit"},
            }
        )
        self._offsets = _ActionOffsets()
        self._steering = _ActionSteering()
        self.parts = setup(
            self.scenario,
            offsets=self._offsets,
            controller=self._steering if action_mode == "steering" else None,
        )
        self.road = self.parts.road
        human = human_path(
            self.road,
            DriverTraits("reference", cut_left=150.0, cut_right=120.0, side_bias=-0.05),
            np.random.default_rng(driver_seed),
        )
        self._human_s, self._human_d = human.s, human.d
        self._stop = self.road.length - self.scenario.sensor.view_range
        if action_mode == "offsets":
            self.action_space = spaces.Box(
                -OFFSET_LIMIT, OFFSET_LIMIT, shape=(3,), dtype=np.float32
            )
        else:
            self.action_space = spaces.Box(-0.5, 0.5, shape=(1,), dtype=np.float32)
        high = np.full(18, np.finfo(np.float32).max, dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.sim: Simulation | None = None
        self._s = 0.0
        self.max_steps = max_steps
        self._steps = 0

    # -- helpers -------------------------------------------------------------------
    def _observe(self) -> NDArray[np.float32]:
        assert self.sim is not None
        vs = self.sim.vehicle_state()
        lane = self.parts.sensor.fit(vs, self.sim.k)
        geo = lane_geometry(lane, 0.0, 0.0, np.array(DEFAULT_NODES))
        s, d = self.road.centre.locate_near(vs.x, vs.y, self._s)
        self._s = s
        obs = np.concatenate((lane.mid, lane.left, lane.right, geo.kappa, [vs.v, vs.steer, d]))
        return obs.astype(np.float32)

    def _rewards(self, k0: int) -> tuple[list[float], bool]:
        """Per-step rewards of the steps after ``k0``, and whether the car left the road."""
        assert self.sim is not None
        x, y = self.sim.positions(k0 + 1)
        s, d = self.road.to_frenet(x, y)
        human = np.interp(s, self._human_s, self._human_d)
        half, body = 0.5 * self.road.lane_width, 0.5 * self.parts.vehicle.width
        over = np.abs(d) + body > half
        rewards = (-np.abs(d - human) - over.astype(float)).tolist()
        return rewards, bool(np.any(np.abs(d) > self.road.lane_width))

    # -- gymnasium API ---------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start at a random station of the first half of the route, on the lane centre."""
        super().reset(seed=seed)
        s0 = float(self.np_random.uniform(0.0, 0.5 * self._stop))
        p, sc = self.parts, self.scenario
        route = RouteConfig(map=sc.route.map, start=s0)
        self.sim = Simulation(
            p.road, p.planner, p.controller, p.model, p.vehicle, p.sensor,
            dt=sc.dt, route=route, speed=sc.speed,
        )  # fmt: skip
        self._s = s0
        self._steps = 0
        self._steering.reset()
        return self._observe(), {"station": s0}

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """One planning cycle (offsets) or one loop step (steering)."""
        assert self.sim is not None, "call reset() first"
        a = np.asarray(action, dtype=float)
        k0 = self.sim.k
        if self.action_mode == "steering":
            self._steering.command = float(np.clip(a[0], -0.5, 0.5))
            self.sim.advance(1)
        else:
            self._offsets.delta = np.clip(a, -OFFSET_LIMIT, OFFSET_LIMIT)
            self.parts.planner.replan_now()
            self.sim.advance(PERIOD)
        rewards, terminated = self._rewards(k0)
        ended = self.sim.end  # the loop's own end: the stop, off its lane or beyond grip
        terminated = terminated or ended in (*OFF_ENDINGS, "beyond_grip")
        obs = self._observe()
        self._steps += 1
        at_end = self.sim.done or self._s >= self._stop
        out_of_time = self.max_steps is not None and self._steps >= self.max_steps
        truncated = (not terminated) and (at_end or out_of_time)
        info: dict[str, Any] = {"station": self._s}
        if terminated or truncated:
            reason = ended if ended in ("beyond_grip", "wrong_way") else "off_road"
            info["reason"] = reason if terminated else "route_end" if at_end else "time_limit"
            info["episode"] = self._episode_metrics()
        return obs, float(np.mean(rewards)), terminated, truncated, info

    def _episode_metrics(self) -> dict[str, Any]:
        """The run metrics of the episode so far (``sim.run.metrics.evaluate``)."""
        from sim.run.metrics import evaluate

        assert self.sim is not None
        m = evaluate(self.sim.result(), self.road)
        keys = select(
            "steps",
            "border_violation_ratio",
            "min_border_distance_m",
            "rms_tracking_error_m",
            "max_lateral_accel_mps2",
            "max_lateral_jerk_0p5s_mps3",
            "comfort_violation_ratio",
        )
        return {k.key: m.get(k.key) for k in keys}  # absent: not measured (m["unmeasured"])


def register_envs() -> None:
    """Register ``ldmsim/M62-v0`` and ``ldmsim/SCurve-v0`` (idempotent)."""
    for name in MAPS:
        env_id = f"ldmsim/{name}-v0"
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="sim.ecosystem.gym_env:LDMEnv",
                kwargs={"map_name": name, "max_steps": 2000 if name == "M62" else 200},
                max_episode_steps=2000 if name == "M62" else 200,
            )


register_envs()

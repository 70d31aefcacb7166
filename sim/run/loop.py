"""The closed loop: sensor, planner, controller and vehicle on an integer step clock.

Step ``k`` is at ``t = k * dt``. Each step the planner is asked for the path (it calls
the sensor only when it needs a measurement), the controller computes the steering
command from the state and that path, and the vehicle model integrates one step (RK4)
with the command held. Speed follows a constant set-point or a profile over the station
with a proportional longitudinal controller.

Everything recorded per step is a plain float; the Frenet coordinates of the car and of
the planned path are computed for all steps at once after the run, so the per-step loop
does no search over the road.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from controllers.base import Controller
from planner.types import LaneModel, PlannedPath, Planner, VehicleState
from sim.world.road import Road
from sim.world.sensor import LaneSensor
from sim.world.vehicle import VehicleModel, VehicleParams

if TYPE_CHECKING:
    import pandas as pd

FloatArray = NDArray[np.float64]
_STOP_CHECK_EVERY = 20  # [steps] between checks of the station against the stop
_OFF_ROAD = 3.0  # [lane widths] from the lane centre: the car has left the road, stop


@dataclass(frozen=True)
class LoopConfig:
    """Clock, route and speed of a run."""

    dt: float = 0.05  # [s]
    start: float = 0.0  # [m] station of the rear axle at k = 0
    stop: float | None = None  # [m] station to stop at; None: view range short of the end
    duration: float | None = None  # [s] at most this long
    speed: float = 25.0  # [m/s] set-point when there is no profile
    speed_profile: tuple[tuple[float, float], ...] = ()  # ((s [m], v [m/s]), ...)
    speed_gain: float = 0.5  # [1/s] longitudinal P gain
    max_accel: float = 2.0  # [m/s^2]
    deadline: float | None = None  # time.monotonic() after which the run is abandoned


class RunTimeoutError(RuntimeError):
    """A run that went past its deadline."""


@dataclass(frozen=True)
class SimResult:
    """Aligned per-step arrays of one run, and its counters."""

    t: FloatArray  # [s]
    x: FloatArray  # [m] rear-axle centre
    y: FloatArray  # [m]
    yaw: FloatArray  # [rad]
    v: FloatArray  # [m/s]
    steer: FloatArray  # [rad] road-wheel angle
    yaw_rate: FloatArray  # [rad/s]
    s: FloatArray  # [m] station of the rear axle on the road
    d: FloatArray  # [m] lateral offset of the rear axle from the lane centre, left +
    path_d: FloatArray  # [m] the planned path's offset from the lane centre at the car
    tracking_error: FloatArray  # [m] car's offset from the planned path, left +
    replanned: NDArray[np.bool_]
    dt: float
    vehicle: VehicleParams
    counters: dict[str, int] = field(default_factory=dict)

    def to_frame(self) -> pd.DataFrame:
        """The per-step arrays as a pandas DataFrame (one row per step)."""
        import pandas as pd

        return pd.DataFrame({name: getattr(self, name) for name in SERIES})


SERIES = (
    "t",
    "x",
    "y",
    "yaw",
    "v",
    "steer",
    "yaw_rate",
    "s",
    "d",
    "path_d",
    "tracking_error",
    "replanned",
)


def _speed_target(config: LoopConfig) -> Callable[[float], float]:
    if not config.speed_profile:
        v = config.speed
        return lambda s: v
    sp = np.array([p[0] for p in config.speed_profile], dtype=float)
    vp = np.array([p[1] for p in config.speed_profile], dtype=float)
    return lambda s: float(np.interp(s, sp, vp))


def _points_on_paths(
    paths: list[PlannedPath], which: NDArray[np.intp], seg: NDArray[np.intp], frac: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """World points at (segment, fraction) of the recorded paths, for all steps at once."""
    x = np.empty(which.size)
    y = np.empty(which.size)
    # steps follow one path after another: contiguous runs of `which`
    cuts = np.concatenate(([0], np.flatnonzero(np.diff(which)) + 1, [which.size]))
    for a, b in itertools.pairwise(cuts):
        p = paths[which[a]]
        i, t = seg[a:b], frac[a:b]
        x[a:b] = p.x[i] + t * (p.x[i + 1] - p.x[i])
        y[a:b] = p.y[i] + t * (p.y[i + 1] - p.y[i])
    return x, y


def run(
    road: Road,
    planner: Planner,
    controller: Controller,
    model: VehicleModel,
    vehicle: VehicleParams,
    sensor: LaneSensor,
    config: LoopConfig,
    traffic: Any | None = None,
) -> SimResult:
    """Drive one run and return its time series.

    ``traffic`` (a :class:`sim.world.traffic.SumoTraffic`) is stepped with the car's pose every
    step, before the planner; its oncoming-vehicle flag reaches the planner through the
    lane sensor.
    """
    dt = config.dt
    stop = config.stop if config.stop is not None else road.length - sensor.params.view_range
    stop = min(stop, road.length)
    if not 0.0 <= config.start < stop:
        raise ValueError(f"start {config.start} m must be in [0, {stop:.1f}) m")
    if config.duration is not None:
        max_steps = round(config.duration / dt) + 1
    else:  # twice the time the slowest set-point needs to reach the stop
        v_min = min(p[1] for p in config.speed_profile) if config.speed_profile else config.speed
        max_steps = int(2.0 * (stop - config.start) / max(v_min, 0.5) / dt) + 1

    x0, y0 = road.to_xy(config.start, 0.0)
    yaw0 = float(road.heading_at(config.start))
    steer0 = math.atan(vehicle.wheelbase * float(road.curvature_at(config.start)))
    target_speed = _speed_target(config)
    state = model.initial_state(float(x0), float(y0), yaw0, target_speed(config.start), steer0)
    planner.reset()
    controller.reset()
    sensor.reset(config.start)

    states: list[tuple[float, ...]] = []
    on_path: list[tuple[int, int, float, float, bool]] = []  # path no., segment, t, err, new
    paths: list[PlannedPath] = []
    current = [0]

    def state_at(j: int) -> VehicleState:
        x = states[j]
        return VehicleState(x[0], x[1], x[2], x[3], x[-1])

    def measure() -> LaneModel:
        return sensor.measure(current[0], state_at)

    advance = model.stepper(vehicle)
    dynamic = model.name == "dynamic"
    lr, inv_l = vehicle.lr, 1.0 / vehicle.wheelbase
    tan = math.tan
    gain, a_max = config.speed_gain, config.max_accel
    constant_speed = None if config.speed_profile else config.speed
    hint = 0
    s_est = config.start
    path: Any = None
    path_no = -1
    left_road = False
    for k in range(max_steps):
        current[0] = k
        states.append(state)
        px, py, v = state[0], state[1], state[3]
        if traffic is not None:
            traffic.step(k, px, py, state[2], v)
        if dynamic:
            vs = VehicleState(px, py, state[2], v, state[-1], state[4] - lr * state[5], state[5])
        else:
            vs = VehicleState(px, py, state[2], v, state[-1], 0.0, v * tan(state[-1]) * inv_l)
        step = planner.plan(k, vs, measure)
        if step.path is not path:
            path, hint = step.path, 0
            paths.append(path)
            path_no += 1
        hint, frac, err = path.locate(px, py, hint)
        on_path.append((path_no, hint, frac, err, step.replanned))
        command = controller.steer(vs, path, step.replanned)
        v_set = constant_speed if constant_speed is not None else target_speed(s_est)
        accel = gain * (v_set - v)
        accel = a_max if accel > a_max else -a_max if accel < -a_max else accel
        state = advance(state, (command, accel), dt)
        if k % _STOP_CHECK_EVERY == 0:
            s_est, d_est = road.centre.locate_near(state[0], state[1], s_est)
            if s_est >= stop:
                break
            if abs(d_est) > _OFF_ROAD * road.lane_width:
                left_road = True
                break
            if config.deadline is not None and time.monotonic() > config.deadline:
                raise RunTimeoutError(f"run abandoned at step {k} (t = {k * dt:.1f} s): timeout")

    arr = np.array(states)
    x, y, yaws, vs_, steers = arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], arr[:, -1]
    rs = arr[:, 5] if dynamic else vs_ * np.tan(steers) * inv_l
    track = np.array([r[:4] for r in on_path])
    replans = np.array([r[4] for r in on_path], dtype=bool)
    pxs, pys = _points_on_paths(
        paths, track[:, 0].astype(int), track[:, 1].astype(int), track[:, 2]
    )
    errs = track[:, 3]
    s, d = road.to_frenet(x, y)
    _, path_d = road.to_frenet(pxs, pys)
    n = int(np.argmax(s >= stop)) if np.any(s >= stop) else s.size
    n = max(n, 1)
    counters = {"steps": n, "replans": int(np.sum(replans[:n])), "left_road": int(left_road)}
    for name in ("measurements", "dropouts"):
        counters[f"sensor_{name}"] = int(getattr(sensor, name))
    for name in ("fallbacks", "stale_skips", "event_replans"):
        if hasattr(planner, name):
            counters[f"planner_{name}"] = int(getattr(planner, name))
    return SimResult(
        t=np.arange(n, dtype=float) * dt,
        x=x[:n],
        y=y[:n],
        yaw=yaws[:n],
        v=vs_[:n],
        steer=steers[:n],
        yaw_rate=rs[:n],
        s=s[:n],
        d=d[:n],
        path_d=path_d[:n],
        tracking_error=errs[:n],
        replanned=replans[:n],
        dt=dt,
        vehicle=vehicle,
        counters=counters,
    )

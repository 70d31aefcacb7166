"""The closed loop: sensor, planner, controller and vehicle on an integer step clock.

Step ``k`` is at ``t = k * dt``. Each step the planner is asked for the path (it calls
the sensor only when it needs a measurement), the controller computes the steering
command from the state and that path, and the vehicle model integrates one step (RK4)
with the command held. Speed follows a constant set-point or a profile over the station
with a proportional longitudinal controller.

Among traffic, the car also follows the vehicle ahead in its lane with the Intelligent
Driver Model (:func:`idm_accel`: the smaller of the two accelerations), so it never rams
a slower car; without one ahead it cruises at the set-point.

A :class:`Simulation` can be advanced a few steps at a time (the gymnasium environment
does) or run to its end; :func:`run` does the latter. The run ends at the route's stop
station, after its duration, when its body has wholly left its lane (onto another lane:
``left_lane``; over the road's edge: ``left_road``), when it drives back along its route
(``wrong_way``), beyond grip, or after ``max_steps``; :attr:`SimResult.end` says which
(:func:`sim.run.step.road_check`, checked every ``STOP_CHECK_EVERY`` steps; the record is
cut at the first step the ending held).

Everything recorded per step is a plain float; the Frenet coordinates of the car and of
the planned path are computed for all steps at once after the run, so the per-step loop
does no search over the road.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controllers.base import Controller
from controllers.laws import speed_law
from planner.jit import kernel, refresh
from planner.kernels import wrap
from planner.types import LaneModel, PlannedPath, Planner, VehicleState
from sim.config.errors import RunTimeoutError, ScenarioError
from sim.config.world import RouteConfig, SpeedConfig, VehicleParams
from sim.run.fast import FastPath
from sim.run.plugins import PluginFailure
from sim.run.result import SimResult
from sim.run.step import (
    BACK_TOLERANCE,
    BEYOND_GRIP,
    END_REASONS,
    OFF_ENDINGS,
    STOP_CHECK_EVERY,
    Cursor,
    Record,
    grip_steps,
    lane_at,
    road_check,
    sliding,
)
from sim.world.road import Road
from sim.world.sensor import LaneSensor
from sim.world.vehicle import State, VehicleModel, friction_use, grip_demand, model_params

FloatArray = NDArray[np.float64]
FORECAST_STEP = 1.0  # [m] of the speed forecast (Simulation.speed_forecast)
#: a step whose ``v^2 |kappa|`` on the lane is beyond ``speed.curve_lateral_accel`` by more
#: than this share did not meet the envelope (``speed_curve_unmet``): the route left no room
#: to brake at ``max_decel`` (a start too near a curve)
SPEED_LIMIT_TOLERANCE = 0.05
FORECAST_BEYOND = 30.0  # [m] it reaches past the camera's view range (paths run past it)


def speed_envelope(road: Road, speed: SpeedConfig) -> FloatArray:
    """The speed set-point [m/s] at the road's stations, curves anticipated.

    The set-point (or profile), capped at ``sqrt(curve_lateral_accel / |kappa|)`` where the
    lane curves, and lowered before each cap so that it is reached braking at
    ``max_decel``: ``v(s)^2 = min over s' >= s of (v_cap(s')^2 + 2 b (s' - s))``.
    """
    s = road.s
    if speed.profile:
        sp = np.array([p[0] for p in speed.profile], dtype=float)
        vp = np.array([p[1] for p in speed.profile], dtype=float)
        v = np.interp(s, sp, vp)
    else:
        v = np.full(s.size, speed.value)
    if speed.curve_lateral_accel is not None:
        cap = np.sqrt(speed.curve_lateral_accel / np.maximum(np.abs(road.curvature), 1e-9))
        v = np.minimum(v, cap)
        b2s = v * v + 2.0 * speed.max_decel * s
        v = np.sqrt(np.minimum.accumulate(b2s[::-1])[::-1] - 2.0 * speed.max_decel * s)
    return np.asarray(v, dtype=float)


def envelope_accel(s: FloatArray, v: FloatArray) -> FloatArray:
    """The acceleration [m/s^2] of a car that follows the speed ``v`` at stations ``s``:
    ``v dv/ds = d(v^2 / 2)/ds``, each station's to the next (-max_decel where the envelope
    brakes for a curve; 0 at the end)."""
    a = np.zeros(s.size)
    if s.size > 1:
        a[:-1] = np.diff(v * v) / (2.0 * np.diff(s))
    return a


def _speed_target(
    speed: SpeedConfig, road: Road
) -> tuple[Callable[[float], tuple[float, float]], tuple[FloatArray, ...] | None]:
    """The set-point and its feed-forward acceleration at a station, and the envelope's
    grid ``(s, v, a)`` (None: a constant set-point). A profile alone has no feed-forward
    (its speeds are set-points to reach); the curve envelope's is its braking."""
    if not speed.profile and speed.curve_lateral_accel is None:
        v = speed.value
        return (lambda s: (v, 0.0)), None
    s_grid, v_grid = road.s, speed_envelope(road, speed)
    if speed.curve_lateral_accel is None:
        a_grid = np.zeros(s_grid.size)
    else:
        a_grid = envelope_accel(s_grid, v_grid)

    def target(s: float) -> tuple[float, float]:
        return float(np.interp(s, s_grid, v_grid)), float(np.interp(s, s_grid, a_grid))

    return target, (s_grid, v_grid, a_grid)


def _points_on_paths(
    paths: list[PlannedPath], which: NDArray[np.intp], seg: NDArray[np.intp], frac: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Position, heading and curvature at (segment, fraction) of the recorded paths."""
    if not paths:
        empty = np.empty(0)
        return empty, empty, empty, empty
    sizes = np.array([p.s.size for p in paths], dtype=np.int64)
    start = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    rows = np.concatenate([p.rows for p in paths], axis=1)
    return _points(rows, start, which.astype(np.int64), seg.astype(np.int64), frac)


@kernel
def _points(
    rows: FloatArray, start: NDArray[np.int64], which: NDArray[np.int64],
    seg: NDArray[np.int64], frac: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:  # fmt: skip
    n = which.size
    x, y, h, k = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for j in range(n):
        i, t = start[which[j]] + seg[j], frac[j]
        x[j] = rows[1, i] + t * (rows[1, i + 1] - rows[1, i])
        y[j] = rows[2, i] + t * (rows[2, i + 1] - rows[2, i])
        h[j] = rows[3, i] + t * wrap(rows[3, i + 1] - rows[3, i])
        k[j] = rows[4, i] + t * (rows[4, i + 1] - rows[4, i])
    return x, y, h, k


IDM_HEADWAY = 1.5  # [s] desired time gap to the vehicle ahead
IDM_MIN_GAP = 2.0  # [m] standstill gap
IDM_COMFORT_DECEL = 2.0  # [m/s^2] b
MAX_BRAKE = 8.0  # [m/s^2] the tyres' limit on a dry road


def idm_accel(v: float, v_set: float, gap: float, v_lead: float, a_max: float) -> float:
    """The Intelligent Driver Model's acceleration behind a vehicle (Treiber et al. 2000).

    ``a_max (1 - (v / v_set)^4 - (s* / gap)^2)`` with the desired gap
    ``s* = s0 + v T + v (v - v_lead) / (2 sqrt(a_max b))``; braking limited to ``MAX_BRAKE``.
    """
    s_star = IDM_MIN_GAP + max(
        0.0, v * IDM_HEADWAY + v * (v - v_lead) / (2.0 * math.sqrt(a_max * IDM_COMFORT_DECEL))
    )
    free = (v / max(v_set, 0.1)) ** 4
    a = a_max * (1.0 - free - (s_star / max(gap, 0.1)) ** 2)
    return max(a, -MAX_BRAKE)


def stop_station(road: Road, route: RouteConfig, view_range: float) -> float:
    """Where a run stops [m]: the route's stop, or the view range short of the road's end."""
    stop = route.stop if route.stop is not None else road.length - view_range
    return min(stop, road.length)


def max_steps(route: RouteConfig, speed: SpeedConfig, dt: float, stop: float) -> int:
    """The most steps a run may take: its duration, else twice the time to the stop."""
    if route.duration is not None:
        return round(route.duration / dt) + 1
    return int(2.0 * (stop - route.start) / max(speed.slowest, 0.5) / dt) + 1


class Simulation:
    """One closed-loop run, advanced step by step (see the module docstring).

    ``traffic`` (a :class:`sim.world.traffic.SumoTraffic`) is stepped with the car's pose
    every step, before the planner. ``deadline`` is a ``time.monotonic()`` after which
    the run is abandoned with :class:`RunTimeoutError`. ``fast``: take the compiled path
    (:mod:`sim.run.fast`) where it applies; ``False`` forces the per-step Python path (the
    two give the same record: tested).
    """

    def __init__(
        self,
        road: Road,
        planner: Planner,
        controller: Controller,
        model: VehicleModel,
        vehicle: VehicleParams,
        sensor: LaneSensor,
        *,
        dt: float,
        route: RouteConfig,
        speed: SpeedConfig,
        traffic: Any | None = None,
        deadline: float | None = None,
        fast: bool = True,
    ) -> None:
        refresh()  # the kernels compiled, or interpreted while they compile (planner.jit)
        self.road, self.planner, self.controller = road, planner, controller
        self.model, self.vehicle, self.sensor = model, vehicle, sensor
        self.dt, self.route, self.speed = dt, route, speed
        self.traffic, self.deadline = traffic, deadline
        self.stop = stop_station(road, route, sensor.params.view_range)
        if not 0.0 <= route.start < self.stop:
            raise ScenarioError(
                f"{road.source}: route.start = {route.start} m is outside [0, {self.stop:.1f}) "
                f"m: the route is {road.length:.0f} m long and the run stops the camera's view "
                f"range ({sensor.params.view_range:g} m) short of its end, or at route.stop"
            )
        self.max_steps = max_steps(route, speed, dt, self.stop)
        # the lane's real bounds along the route, the body's half width, whether the left
        # border is the road's edge (a one-way road): the road checks' limits
        self.lane = road.lane_rows()
        self.body = 0.5 * vehicle.width
        self.left_edge = road.left_kind == "none"
        start = route.start
        x0, y0 = road.to_xy(start, 0.0)
        yaw0 = float(road.heading_at(start))
        steer0 = math.atan(vehicle.wheelbase * float(road.curvature_at(start)))
        self._target_speed, self.speed_grid = _speed_target(speed, road)
        try:
            state = model.initial_state(
                float(x0), float(y0), yaw0, self._target_speed(start)[0], steer0
            )
            planner.reset()
            controller.reset()
        except PluginFailure as failure:
            raise failure.at(0, dt) from None
        sensor.reset(start)
        sensor.speed_forecast = self.speed_forecast
        self.end = ""  # set when the run is over
        self.cursor = Cursor(k=0, state=state, path=None, hint=0, s_est=start, s_prev=start)
        self.record = Record(len(model.fields), min(self.max_steps, 4096))
        self.paths: list[PlannedPath] = []  # the paths followed, in order (record.path_no)
        self.read = model.reader(vehicle)
        self._step = model.stepper(vehicle)
        self.grip = self._grip_fn()
        self.measure = self._measure_fn()
        self.fast = None  # the compiled path, where nothing needs Python every step
        if fast and traffic is None:
            self.fast = FastPath.build(
                planner, controller, model, vehicle, read=self.read, measure=self.measure,
                centre=road.centre, speed=speed, speed_grid=self.speed_grid, dt=dt,
                stop=self.stop, lane=self.lane, body=self.body, left_edge=self.left_edge,
                check_every=STOP_CHECK_EVERY,
                check_deadline=self.check_deadline, sensor=sensor,
            )  # fmt: skip

    @property
    def k(self) -> int:
        """The next step."""
        return self.cursor.k

    @property
    def state(self) -> State:
        """The model's state now."""
        return self.cursor.state

    def speed_forecast(self, s0: float, v0: float) -> tuple[FloatArray, FloatArray]:
        """The speed [m/s] the car will have ahead of station ``s0`` from speed ``v0``: the
        set-point (or envelope) and the speed law, integrated over the distance every
        ``FORECAST_STEP`` up to ``FORECAST_BEYOND`` past the camera's view (traffic ahead is
        not foreseen). Returns (distances ahead [m], speeds); planners read it through
        their lane model (:class:`planner.types.SpeedAhead`)."""
        horizon = self.sensor.params.view_range + FORECAST_BEYOND
        d = np.arange(0.0, horizon + FORECAST_STEP, FORECAST_STEP)
        if self.speed_grid is None:
            v_set, a_set = np.full(d.size, self.speed.value), np.zeros(d.size)
        else:
            s_grid, v_grid, a_grid = self.speed_grid
            v_set, a_set = np.interp(s0 + d, s_grid, v_grid), np.interp(s0 + d, s_grid, a_grid)
        gain, a_max = self.speed.gain, self.speed.max_accel
        v = np.empty(d.size)
        cur = v[0] = v0
        steps = zip(v_set[:-1].tolist(), a_set[:-1].tolist(), strict=True)
        for i, (target, feed) in enumerate(steps, 1):  # dv = a dt, dt = ds / v
            accel = speed_law(cur, target, feed, gain, a_max)
            cur = max(cur + accel * FORECAST_STEP / max(cur, 0.5), 0.0)
            v[i] = cur
        return d, v

    def _grip_fn(self) -> Callable[[State, VehicleState, float], float]:
        """``(state, read state, accel) -> demand``: what a step asks of the road's grip
        (:func:`sim.world.vehicle.grip_demand` of a built-in model; ``|a| / (mu g)`` of
        a model of your own)."""
        spec = self.model.kernel(self.vehicle)
        if spec is None:
            mu = self.vehicle.friction
            return lambda x, vs, accel: friction_use(vs[3], vs[6], accel, mu)
        kind, veh = spec.kind, model_params(self.vehicle)
        return lambda x, vs, accel: grip_demand(kind, x, accel, veh)

    def _measure_fn(self) -> Callable[[], LaneModel]:
        sensor, cursor, record = self.sensor, self.cursor, self.record

        def state_at(j: int) -> VehicleState:
            x = record.X[j]
            return VehicleState(float(x[0]), float(x[1]), float(x[2]), float(x[3]), float(x[-1]))

        return lambda: sensor.measure(cursor.k, state_at)

    @property
    def done(self) -> bool:
        """Whether the run is over."""
        return bool(self.end)

    def vehicle_state(self) -> VehicleState:
        """The car now."""
        return self.read(self.cursor.state)

    def positions(self, first: int = 0) -> tuple[FloatArray, FloatArray]:
        """Rear-axle positions [m] at steps ``first`` .. now (the current state last)."""
        rows, state = self.record.X[first : self.cursor.k], self.cursor.state
        return np.append(rows[:, 0], state[0]), np.append(rows[:, 1], state[1])

    def advance(self, steps: int | None = None) -> bool:
        """Run up to ``steps`` steps (all that are left with None); returns :attr:`done`.

        With :attr:`fast` (a controller and model with compiled steps, a planner that says
        how long it holds its path, no traffic) the steps along a held path run compiled
        (:mod:`sim.run.fast`); else one Python step at a time. Both call the same laws.
        """
        if self.end:
            return True
        k = self.cursor.k
        last = self.max_steps if steps is None else min(self.max_steps, k + steps)
        try:
            if self.fast is not None:
                end = self.fast.advance(self.cursor, self.record, self.paths, last)
            else:
                end = self._advance_steps(last)
        except PluginFailure as failure:  # someone else's code broke: say whose, and when
            raise failure.at(self.cursor.k, self.dt) from None
        if not end and self.cursor.k >= self.max_steps:
            end = "duration" if self.route.duration is not None else "max_steps"
        self.end = end
        return bool(end)

    def check_deadline(self, k: int) -> None:
        """Raise :class:`RunTimeoutError` at step ``k`` past the run's deadline."""
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise RunTimeoutError(f"run abandoned at step {k} (t = {k * self.dt:.1f} s): timeout")

    def _advance_steps(self, last: int) -> str:
        """The per-step Python path (any planner, controller and model; traffic)."""
        road, planner, controller = self.road, self.planner, self.controller
        traffic, read, advance, measure = self.traffic, self.read, self._step, self.measure
        paths, cursor, record = self.paths, self.cursor, self.record
        dt, stop = self.dt, self.stop
        gain, a_max = self.speed.gain, self.speed.max_accel
        varying = bool(self.speed.profile) or self.speed.curve_lateral_accel is not None
        constant_speed = None if varying else self.speed.value
        target_speed = self._target_speed
        grip, slide_steps = self.grip, grip_steps(dt)
        lane, body, left_edge, ds = self.lane, self.body, self.left_edge, road.centre.ds
        state, path, hint, s_est = cursor.state, cursor.path, cursor.hint, cursor.s_est
        slide, s_prev = cursor.slide, cursor.s_prev
        path_no = len(paths) - 1
        cap = 0
        end = ""
        k = cursor.k - 1
        for k in range(cursor.k, last):  # k is read after the loop
            if k >= cap:  # room in the record (grown by doubling)
                record.reserve(k + 1)
                X, path_nos, segs, fracs, errs, news, grips = (
                    record.X, record.path_no, record.seg, record.frac, record.err, record.new,
                    record.grip,
                )  # fmt: skip
                cap = record.size
            cursor.k = k  # the step the camera measures at
            X[k] = state
            vs = read(state)
            px, py, v = vs[0], vs[1], vs[3]
            if traffic is not None:
                traffic.step(k, px, py, vs[2], v)
            step = planner.plan(k, vs, measure)
            if step.path is not path:
                path, hint = step.path, 0
                paths.append(path)
                path_no += 1
            hint, frac, err = path.locate(px, py, hint)
            path_nos[k], segs[k], fracs[k], errs[k], news[k] = (
                path_no,
                hint,
                frac,
                err,
                step.replanned,
            )
            command = controller.steer(vs, path, step.replanned)
            if constant_speed is not None:
                v_set, feed = constant_speed, 0.0
            else:
                v_set, feed = target_speed(s_est)
            accel = speed_law(v, v_set, feed, gain, a_max)
            if traffic is not None:  # follow the vehicle ahead, never ram it
                lead = traffic.leader_at(k, v, dt)
                if lead is not None:
                    accel = min(accel, idm_accel(v, v_set, lead[0], lead[1], a_max))
                    if v + accel * dt < 0.0:  # stop, do not reverse
                        accel = -v / dt
            grips[k] = demand = grip(state, vs, accel)
            slide = sliding(demand, slide)
            state = advance(state, (command, accel), dt)
            s_est += v * dt  # dead reckoning between the checks against the road
            if slide >= slide_steps:
                end = END_REASONS[BEYOND_GRIP]
                break
            if k % STOP_CHECK_EVERY == 0:
                s_est, d_est = road.centre.locate_near(state[0], state[1], s_est)
                half, right_edge = lane_at(s_est, ds, lane)
                code = road_check(s_est, d_est, stop, half, body, left_edge, right_edge, s_prev)
                s_prev = max(s_prev, s_est)
                end = END_REASONS.get(code, "")
                if end:
                    break
                self.check_deadline(k)
        k += 1
        cursor.k, cursor.state, cursor.path, cursor.hint, cursor.s_est = (
            k, state, path, hint, s_est
        )  # fmt: skip
        cursor.slide, cursor.s_prev = slide, s_prev
        return end

    def run(self) -> SimResult:
        """Advance to the end and return the record."""
        self.advance()
        return self.result()

    def _first_off(self, s: FloatArray, d: FloatArray) -> int:
        """The steps up to the first one of the last check interval where the run's ending
        (:data:`sim.run.step.OFF_ENDINGS`) held, by the record's own stations and offsets:
        the record ends where the car left its lane or turned back, not up to 20 steps
        later where the check saw it."""
        k = s.size
        lo = max(0, k - STOP_CHECK_EVERY - 1)
        if self.end == "wrong_way":
            ahead = np.maximum.accumulate(s)
            held = s < ahead - BACK_TOLERANCE
        else:
            # the lane as the check looks it up (lane_at: the nearest station's)
            j = np.clip(np.rint(s / self.road.centre.ds), 0, self.lane.shape[1] - 1)
            held = np.abs(d) > self.lane[0][j.astype(np.int64)] + self.body
        hits = np.flatnonzero(held[lo:])
        return lo + int(hits[0]) + 1 if hits.size else k

    def result(self) -> SimResult:
        """The record of the steps so far."""
        if self.k == 0:
            raise ValueError("the simulation has not taken a step")
        sensor, planner, rec = self.sensor, self.planner, self.record
        k = self.k
        sig = self.model.series(rec.X[:k], self.vehicle)
        replans = rec.new[:k]
        if self.fast is not None:  # the compiled steps wrote them
            pxs, pys, pheading, pkappa = (np.ascontiguousarray(rec.at[:k, j]) for j in range(4))
        else:
            pxs, pys, pheading, pkappa = _points_on_paths(
                self.paths, rec.path_no[:k], rec.seg[:k], rec.frac[:k]
            )
        s, d = self.road.to_frenet_track(sig["x"], sig["y"])
        _, path_d = self.road.to_frenet_track(pxs, pys)
        n = int(np.argmax(s >= self.stop)) if np.any(s >= self.stop) else s.size
        if self.end in OFF_ENDINGS:  # the check found it within its last interval: cut there
            n = min(n, self._first_off(s, d))
        n = max(n, 1)
        counters = {
            "steps": n,
            "replans": int(np.sum(replans[:n])),
            "left_road": int(self.end == "left_road"),
        }
        if self.speed.curve_lateral_accel is not None:  # the envelope's limit, where unmet
            kappa = np.interp(s[:n], self.road.s, np.abs(self.road.curvature))
            v = sig["v"][:n]
            over = v * v * kappa > (1.0 + SPEED_LIMIT_TOLERANCE) * self.speed.curve_lateral_accel
            counters["speed_curve_unmet"] = int(np.sum(over))
        for name in ("measurements", "dropouts", "short_fits"):
            counters[f"sensor_{name}"] = int(getattr(sensor, name))
        for name in (
            "fallbacks",
            "stale_skips",
            "event_replans",
            "accel_limited",
            "accel_unmet",
            "margin_kept",
            "margin_unmet",
            "short_preview",
        ):
            if hasattr(planner, name):
                counters[f"planner_{name}"] = int(getattr(planner, name))
        return SimResult(
            t=np.arange(n, dtype=float) * self.dt,
            x=np.ascontiguousarray(sig["x"][:n]),
            y=np.ascontiguousarray(sig["y"][:n]),
            yaw=np.ascontiguousarray(sig["yaw"][:n]),
            v=np.ascontiguousarray(sig["v"][:n]),
            steer=np.ascontiguousarray(sig["steer"][:n]),
            yaw_rate=np.ascontiguousarray(sig["yaw_rate"][:n]),
            s=s[:n],
            d=d[:n],
            path_d=path_d[:n],
            path_x=pxs[:n],
            path_y=pys[:n],
            path_heading=pheading[:n],
            path_curvature=pkappa[:n],
            tracking_error=rec.err[:n].copy(),
            replanned=replans[:n],
            dt=self.dt,
            vehicle=self.vehicle,
            counters=counters,
            end=self.end or "running",
            grip=rec.grip[:n].copy(),
            lateral_accel=self.model.lateral_accel(rec.X[:n], self.dt),
        )

"""What an export takes from a scenario file or a run folder: the road of its route, the
car, where and how fast it starts, where it stops, and (a run) what it drove."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.config.errors import UserError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Driven:
    """A run's per-step rear-axle poses."""

    t: FloatArray  # [s]
    x: FloatArray  # [m]
    y: FloatArray  # [m]
    yaw: FloatArray  # [rad]
    v: FloatArray  # [m/s]
    steer: FloatArray  # [rad]
    ended: str  # how the run ended (metrics.json "end_reason")


@dataclass(frozen=True)
class Source:
    """A scenario (and a run of it) as the exporters need it."""

    path: Path  # the scenario file or the run folder
    name: str
    scenario: Any  # sim.config.scenario.Scenario
    road: Any  # sim.world.road.Road
    net: Path
    start: float  # [m] station of the rear axle at the start
    stop: float  # [m] station where the run stops
    steps: int  # the most steps a run may take
    speed: float  # [m/s] the set-point at the start
    driven: Driven | None

    @property
    def dt(self) -> float:
        return float(self.scenario.dt)

    @property
    def vehicle(self) -> Any:
        return self.scenario.vehicle

    def body_centre(self, x: FloatArray, y: FloatArray, yaw: FloatArray) -> FloatArray:
        """The middle of the car's body for rear-axle poses, shape ``(n, 2)``."""
        ahead = 0.5 * self.vehicle.length - self.vehicle.rear_overhang
        return np.column_stack((x + ahead * np.cos(yaw), y + ahead * np.sin(yaw)))


def read_source(path: str | Path) -> Source:
    """A scenario file (``.toml``) or a run folder of ``ldmsim run``."""
    from sim.config.scenario import from_dict, load
    from sim.run.loop import max_steps, stop_station
    from sim.world.road import scenario_road

    p = Path(path)
    driven = None
    if p.is_dir():
        from pydantic import ValidationError

        from sim.run.folder import read_run

        run = read_run(p)
        data = dict(run.scenario)
        net = Path(str(data.pop("map")))
        data["route"] = {**data["route"], "map": str(net)}
        try:
            sc = from_dict(data, p / "scenario.json")
        except ValidationError as exc:  # from_dict names the file; this is a guard
            raise UserError(f"{p / 'scenario.json'}: not a scenario ({exc})") from None
        f = run.frame
        steer = f["steer"].to_numpy(float) if "steer" in f.columns else np.zeros(len(f))
        t = np.asarray(
            f["t"].to_numpy(float) if "t" in f.columns else np.arange(len(f)) * float(sc.dt),
            dtype=np.float64,
        )
        driven = Driven(
            t, f["x"].to_numpy(float), f["y"].to_numpy(float), f["yaw"].to_numpy(float),
            f["v"].to_numpy(float), steer, str(run.metrics.get("end_reason", "unknown")),
        )  # fmt: skip
        for name in ("t", "x", "y", "yaw", "v"):
            if not np.all(np.isfinite(getattr(driven, name))):
                raise UserError(f"{p / 'timeseries.parquet'}: column {name!r} is not finite")
    elif p.is_file():
        sc = load(p)
        net = sc.map_path()
    else:
        raise UserError(f"{p}: neither a scenario file nor a run folder (no such path)")
    road = scenario_road(net, sc.route)
    stop = stop_station(road, sc.route, sc.sensor.view_range)
    if stop <= sc.route.start:
        raise UserError(
            f"{p}: route.start = {sc.route.start:g} m is at or past where the run stops "
            f"({stop:.0f} m on a {road.length:.0f} m route)"
        )
    speed = sc.speed.value
    if sc.speed.profile:
        s_p = [q[0] for q in sc.speed.profile]
        v_p = [q[1] for q in sc.speed.profile]
        speed = float(np.interp(sc.route.start, s_p, v_p))
    steps = max_steps(sc.route, sc.speed, sc.dt, stop)
    if driven is not None:
        steps = max(steps, len(driven.t))
    return Source(p, sc.name, sc, road, Path(net), sc.route.start, stop, steps, speed, driven)

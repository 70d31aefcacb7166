"""What an export takes from a scenario file or a run folder: the road of its route, the
car, where and how fast it starts, where it stops, and (a run) what it drove."""

from __future__ import annotations

import math
from collections.abc import Sequence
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
    planner: str  # the scenario's planner kind (a plugin's name included)

    def inputs(self) -> list[Path]:
        """The files this source reads: the scenario (or run folder), its net and the
        map's files beside it (an export's ``-o`` never replaces one of them)."""
        from sim.config import map_meta

        out = [self.path, self.net, map_meta.meta_path(self.net)]
        alignment = self.net.parent / "alignment.toml"
        return [*out, alignment] if alignment.exists() else out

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


MIN_EXPORT_STEPS = 2  # a run's steps an export's trajectory needs


def read_source(path: str | Path, sets: Sequence[str] = ()) -> Source:
    """A scenario file (``.toml``) or a run folder of ``ldmsim run``; ``sets``: the
    scenario file's ``--set`` options (a run folder is what it ran: it takes none)."""
    from sim.config.scenario import from_dict
    from sim.run.loop import max_steps, speed_envelope, stop_station
    from sim.world.road import scenario_road

    p = Path(path)
    driven = None
    if p.is_dir() and sets:
        raise UserError(f"{p}: --set changes a scenario file; a run folder is what it ran")
    if p.is_dir():
        from pydantic import ValidationError

        from sim.run.folder import read_run

        run = read_run(p)
        data = dict(run.scenario)
        data.pop("plugins", None)  # the run's record of whose code drove it
        data.pop("overrides", None)  # ... and of its --set options (already in its keys)
        net = Path(str(data.pop("map")))
        data["route"] = {**data["route"], "map": str(net)}
        planner = _kind(data, "planner")
        try:
            sc = from_dict(_without_plugins(data), p / "scenario.json")
        except ValidationError as exc:  # from_dict names the file; this is a guard
            raise UserError(f"{p / 'scenario.json'}: not a scenario ({exc})") from None
        f = run.frame
        steer = f["steer"].to_numpy(float) if "steer" in f.columns else np.zeros(len(f))
        t = np.asarray(
            f["t"].to_numpy(float) if "t" in f.columns else np.arange(len(f)) * float(sc.dt),
            dtype=np.float64,
        )
        ended = run.metrics.get("end_reason", "unknown")
        if not isinstance(ended, str) or not ended.isidentifier():  # "nan", null, a number
            raise UserError(
                f"{p / 'metrics.json'}: end_reason = {ended!r} is no ending of a run "
                "(completed, left_lane, ...)"
            )
        if len(f) < MIN_EXPORT_STEPS:
            raise UserError(
                f"{p / 'timeseries.parquet'}: the run has {len(f)} step(s); an export needs at "
                f"least {MIN_EXPORT_STEPS} (a trajectory, not a point)"
            )
        driven = Driven(
            t, f["x"].to_numpy(float), f["y"].to_numpy(float), f["yaw"].to_numpy(float),
            f["v"].to_numpy(float), steer, ended,
        )  # fmt: skip
        for name in ("t", "x", "y", "yaw", "v"):
            if not np.all(np.isfinite(getattr(driven, name))):
                raise UserError(f"{p / 'timeseries.parquet'}: column {name!r} is not finite")
    elif p.is_file():
        from sim.config.errors import ScenarioError
        from sim.config.tomlio import read_toml

        data = read_toml(p, ScenarioError, "scenario file not found")
        planner = _kind(data, "planner")
        if sets:
            from sim.config.scenario import with_sets

            sc = with_sets(_without_plugins(data), p, sets)
        else:
            sc = from_dict(_without_plugins(data), p)
        net = sc.net()
    else:
        raise UserError(f"{p}: neither a scenario file nor a run folder (no such path)")
    road = scenario_road(net, sc.route)
    stop = stop_station(road, sc.route, sc.sensor.view_range)
    if stop <= sc.route.start:
        raise UserError(
            f"{p}: route.start = {sc.route.start:g} m is at or past where the run stops "
            f"({stop:.0f} m on a {road.length:.0f} m route)"
        )
    speed = float(sc.speed.value)
    if sc.speed.profile or sc.speed.curve_lateral_accel is not None:  # the run's own
        speed = float(np.interp(sc.route.start, road.s, speed_envelope(road, sc.speed)))
    steps = max_steps(sc.route, sc.speed, sc.dt, stop)
    if driven is not None:
        steps = max(steps, len(driven.t))
    return Source(
        p, sc.name, sc, road, Path(net), sc.route.start, stop, steps, speed, driven, planner
    )


@dataclass(frozen=True)
class NetOrigin:
    """What a SUMO net says of where it came from: its ``<location>`` and the OpenDRIVE
    file netconvert read (the header's ``opendrive-files``), if any."""

    offset: tuple[float, float]  # netOffset: net coordinates minus projected ones
    projection: str  # projParameter ("" if none)
    opendrive: str  # the OpenDRIVE input's file name ("" if none)


def net_origin(net: Path) -> NetOrigin:
    """Read from the net's head (its first 64 kB: the header and ``<location>``)."""
    import re

    with open(net, "rb") as f:
        head = f.read(65536).decode("utf-8", "replace")
    offset = (math.nan, math.nan)
    m = re.search(r'<location[^>]*netOffset="([^"]*)"', head)
    if m:
        try:
            a, b = (float(v) for v in m.group(1).split(","))
            offset = (a, b)
        except ValueError:
            pass
    m = re.search(r'<location[^>]*projParameter="([^"]*)"', head)
    proj = m.group(1).strip() if m and m.group(1).strip().startswith("+proj") else ""
    m = re.search(r'<opendrive-files value="([^"]*)"', head)
    opendrive = Path(m.group(1)).name if m else ""
    return NetOrigin(offset, proj, opendrive)


def _kind(data: dict[str, Any], table: str) -> str:
    value = data.get(table)
    kind = value.get("kind") if isinstance(value, dict) else None
    return kind if isinstance(kind, str) else "?"


def _without_plugins(data: dict[str, Any]) -> dict[str, Any]:
    """The scenario with the mid-lane planner, pure pursuit and a built-in vehicle model in
    place of its own: an export takes the road, the route, the car's size and the speed,
    never the code that drives, so neither a plugin, an FMU nor a parameter file need be
    at hand to export a scenario or its runs."""
    from sim.config.scenario import BUILTIN_MODELS

    out = dict(data)
    out["planner"] = {"kind": "midlane"}
    out["controller"] = {"kind": "pure_pursuit"}
    vehicle = out.get("vehicle")
    if isinstance(vehicle, dict) and vehicle.get("model", "kinematic") not in BUILTIN_MODELS:
        out["vehicle"] = {
            k: v for k, v in vehicle.items() if k not in ("model", "entry", "options")
        }
    return out

"""SUMO traffic around the ego through libsumo: the only module that imports libsumo.

``SumoTraffic`` starts SUMO on the scenario's net with seeded background traffic in both
directions: vehicles spread over each direction at the start and arriving at its first
edge afterwards, with exponential headways from the injected generator (a Poisson
stream of ``vehicles_per_hour``). The ego is a SUMO vehicle too, moved every step to the
bicycle model's pose with ``moveToXY(..., keepRoute=3)`` (it keeps its own lane, lateral
offset included, even over the centre line; angle in navigational degrees), and SUMO's
lateral position of it is compared with ours. Each step a context subscription reports
the vehicles within ``sensing_range`` of the ego; their poses are recorded for the
metrics, and whether an oncoming one is near (within ``oncoming_time_gap`` of meeting the
ego) is exposed to the lane sensor for the traffic-aware planner option.

libsumo runs one simulation per process; ``SumoTraffic`` is a context manager and closes
the simulation on every exit path. A libsumo error becomes a :class:`TrafficError`.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


PASSING_WINDOW = 12.0  # [m] half-length of the window in which two cars are passing


class TrafficError(RuntimeError):
    """SUMO could not be started or stepped; the message says what it said."""


@dataclass(frozen=True)
class TrafficParams:
    """Background demand and sensing."""

    vehicles_per_hour: float = 65.0  # per direction
    initial_spacing: float = 1300.0  # [m] between vehicles placed on the road at the start
    speed: float = 25.0  # [m/s] their desired speed (SUMO's speedFactor spread 0.1)
    sensing_range: float = 250.0  # [m] around the ego
    oncoming_time_gap: float = 4.0  # [s] an oncoming vehicle is "near" when this close
    seed: int = 0
    step_every: int = 4  # SUMO steps once per this many loop steps (5 Hz at dt = 0.05 s)


@dataclass
class TrafficLog:
    """What the traffic did, per step: flat lists of the vehicles seen near the ego."""

    step: list[int] = field(default_factory=list)
    vid: list[str] = field(default_factory=list)
    x: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    heading: list[float] = field(default_factory=list)  # [rad], CCW from +x
    speed: list[float] = field(default_factory=list)
    oncoming: list[bool] = field(default_factory=list)
    ego_lateral_sumo: list[float] = field(default_factory=list)  # [m] SUMO's view of d
    collisions: list[tuple[int, str, str]] = field(default_factory=list)
    vehicles_in_sim: list[int] = field(default_factory=list)


def _nav_deg(heading: float) -> float:
    return math.degrees(math.pi / 2.0 - heading) % 360.0


def _heading(nav_deg: float) -> float:
    return math.pi / 2.0 - math.radians(nav_deg)


class SumoTraffic:
    """Background traffic and the ego in one libsumo simulation."""

    EGO = "ego"

    def __init__(
        self,
        net: str | Path,
        routes: dict[str, list[str]],
        lengths: dict[str, float],
        params: TrafficParams,
        dt: float,
        duration: float,
        ego_start: float,
        ego_length: float,
        ego_width: float,
    ) -> None:
        self.params = params
        self.every = params.step_every
        self.log = TrafficLog()
        self.oncoming_near = False
        self._forward_edges = set(routes["forward"])
        self._tmp = tempfile.TemporaryDirectory(prefix="ldmsim-sumo-")
        rou = Path(self._tmp.name) / "traffic.rou.xml"
        rou.write_text(
            self._routes_xml(routes, lengths, duration, ego_start, ego_length, ego_width)
        )
        import libsumo

        self._ls = libsumo
        cmd = [
            "sumo",
            "-n",
            str(net),
            "-r",
            str(rou),
            "--step-length",
            repr(dt * self.every),
            "--seed",
            str(params.seed),
            "--no-step-log",
            "true",
            "--no-warnings",
            "true",
            "--collision.action",
            "warn",
            "--collision.check-junctions",
            "true",
            "--time-to-teleport",
            "-1",
        ]
        try:
            libsumo.start(cmd)
            libsumo.simulationStep()  # the ego departs
            if self.EGO not in libsumo.vehicle.getIDList():
                raise TrafficError("the ego could not be inserted into SUMO")
            libsumo.vehicle.subscribeContext(
                self.EGO,
                libsumo.CMD_GET_VEHICLE_VARIABLE,
                params.sensing_range,
                [libsumo.VAR_POSITION, libsumo.VAR_ANGLE, libsumo.VAR_SPEED, libsumo.VAR_ROAD_ID],
            )
        except TrafficError:
            self.close()
            raise
        except Exception as exc:  # libsumo raises its own TraCIException and others
            self.close()
            raise TrafficError(f"SUMO failed to start on {net}: {exc}") from None
        self._open = True

    def _routes_xml(
        self,
        routes: dict[str, list[str]],
        lengths: dict[str, float],
        duration: float,
        ego_start: float,
        ego_length: float,
        ego_width: float,
    ) -> str:
        p = self.params
        rng = np.random.default_rng(p.seed)
        # The ego keeps its own speed and does not react to traffic, so the traffic in its
        # direction drives faster than it (and away from it); those arriving from behind
        # follow it.
        lines = [
            "<routes>",
            f'  <vType id="car" length="4.6" width="1.8" maxSpeed="{p.speed * 1.5}" '
            f'desiredMaxSpeed="{p.speed}" speedFactor="1.0" speedDev="0.1" '
            'sigma="0.3"/>',
            f'  <vType id="fast" length="4.6" width="1.8" maxSpeed="{p.speed * 1.5}" '
            f'desiredMaxSpeed="{p.speed}" speedFactor="1.25" speedDev="0.02" '
            'sigma="0.3"/>',
            f'  <vType id="egotype" length="{ego_length}" width="{ego_width}" '
            'maxSpeed="60" color="1,0,0"/>',
        ]
        for name, edges in routes.items():
            lines.append(f'  <route id="{name}" edges="{" ".join(edges)}"/>')
        lines.append(
            f'  <vehicle id="{self.EGO}" type="egotype" route="forward" depart="0" '
            f'departPos="{max(ego_start, 0.1) + ego_length:.2f}" departSpeed="0"/>'
        )
        vehicles: list[tuple[float, str]] = []
        for name, edges in routes.items():
            total = lengths[name]
            edge_len = total / len(edges)  # the maps' edges are of equal length
            # spread over the road at the start (not on top of the ego): each starts on its
            # own edge, with the rest of the route ahead of it
            pos = float(rng.uniform(0.0, p.initial_spacing))
            k = 0
            vtype = "car" if name == "backward" else "fast"
            while pos < total - 50.0:
                if name == "backward" or pos > ego_start + 80.0:
                    e = min(int(pos // edge_len), len(edges) - 1)
                    local = min(max(pos - e * edge_len, 5.0), edge_len - 10.0)
                    vehicles.append(
                        (
                            0.0,
                            f'  <vehicle id="{name}_init{k}" type="{vtype}" '
                            f'depart="0" departPos="{local:.1f}" '
                            f'departSpeed="desired"><route edges='
                            f'"{" ".join(edges[e:])}"/></vehicle>',
                        )
                    )
                k += 1
                pos += float(rng.uniform(0.5, 1.5)) * p.initial_spacing
            t, k = float(rng.exponential(3600.0 / p.vehicles_per_hour)), 0
            while t < duration:
                vehicles.append(
                    (
                        t,
                        f'  <vehicle id="{name}_{k}" type="{vtype}" '
                        f'route="{name}" depart="{t:.2f}" departSpeed="desired"/>',
                    )
                )
                t += float(rng.exponential(3600.0 / p.vehicles_per_hour))
                k += 1
        lines += [v for _, v in sorted(vehicles, key=lambda v: v[0])]
        lines.append("</routes>")
        return "\n".join(lines) + "\n"

    def step(self, k: int, x: float, y: float, heading: float, speed: float) -> None:
        """Move the ego to our pose, advance SUMO one step and record the neighbours.

        SUMO runs every ``step_every``-th loop step (its step length is that many loop
        steps); in between the last picture of the traffic holds.
        """
        if k % self.every:
            return
        ls = self._ls
        log = self.log
        try:
            ls.vehicle.moveToXY(self.EGO, "", 0, x, y, _nav_deg(heading), 3)
            ls.vehicle.setSpeed(self.EGO, speed)
            ls.simulationStep()
            near = ls.vehicle.getContextSubscriptionResults(self.EGO)
            log.ego_lateral_sumo.append(ls.vehicle.getLateralLanePosition(self.EGO))
            for c in ls.simulation.getCollisions():
                log.collisions.append((k, c.collider, c.victim))
            if k % 200 == 0:
                log.vehicles_in_sim.append(ls.vehicle.getIDCount())
        except Exception as exc:
            raise TrafficError(f"SUMO failed at step {k}: {exc}") from None
        flag = False
        vp, va, vs, vr = ls.VAR_POSITION, ls.VAR_ANGLE, ls.VAR_SPEED, ls.VAR_ROAD_ID
        c, s = math.cos(heading), math.sin(heading)
        for vid, vals in near.items():
            if vid == self.EGO:
                continue
            px, py = vals[vp]
            onc = vals[vr] not in self._forward_edges and not vals[vr].startswith(":")
            log.step.append(k)
            log.vid.append(vid)
            log.x.append(px)
            log.y.append(py)
            log.heading.append(_heading(vals[va]))
            log.speed.append(vals[vs])
            log.oncoming.append(onc)
            if onc:
                ahead = (px - x) * c + (py - y) * s
                closing = speed + vals[vs]
                if ahead > -5.0 and ahead < self.params.oncoming_time_gap * max(closing, 1.0):
                    flag = True
        self.oncoming_near = flag

    def close(self) -> None:
        """Close the simulation (idempotent)."""
        if getattr(self, "_open", False) or hasattr(self, "_ls"):
            with contextlib.suppress(Exception):  # already closed, or never started
                self._ls.close()
        self._open = False
        self._tmp.cleanup()

    def __enter__(self) -> SumoTraffic:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def traffic_metrics(
    log: TrafficLog,
    result: Any,
    road: Any,
    vehicle: Any,
    other_length: float = 4.6,
    other_width: float = 1.8,
    time_gap: float = 4.0,
    every: int = 4,
) -> dict[str, Any]:
    """Gap, crossing and collision metrics of a run with traffic (vectorised after it)."""
    from sim.run.metrics import corridor

    n = result.t.size
    out: dict[str, Any] = {
        "traffic_vehicles_seen": len(set(log.vid)),
        "traffic_vehicles_in_simulation_mean": float(np.mean(log.vehicles_in_sim))
        if log.vehicles_in_sim
        else 0.0,
    }
    lat_sumo = np.array(log.ego_lateral_sumo)
    sumo_steps = np.arange(lat_sumo.size) * every
    ok = sumo_steps < n
    out["sumo_lateral_mismatch_max_m"] = (
        float(np.abs(lat_sumo[ok] - result.d[sumo_steps[ok]]).max()) if ok.any() else 0.0
    )
    steps = np.array(log.step, dtype=int)
    keep = steps < n
    steps = steps[keep]
    onc = np.array(log.oncoming, dtype=bool)[keep]
    ox, oy = np.array(log.x)[keep], np.array(log.y)[keep]
    ov = np.array(log.speed)[keep]
    cor = corridor(result, road)
    crossing = cor.left_margin < 0.0
    out.update(
        {
            "min_lateral_gap_oncoming_m": math.inf,
            "min_longitudinal_gap_oncoming_m": math.inf,
            "centre_line_crossings_with_oncoming": 0,
            "collisions_sumo": len(log.collisions),
            "collisions_footprint": 0,
        }
    )
    if steps.size:
        s_o, d_o = road.to_frenet(ox, oy)
        s_e, d_e = result.s[steps], result.d[steps]
        ds = s_o - s_e  # ahead of the ego's rear axle
        front = vehicle.length - vehicle.rear_overhang
        # longitudinal overlap of the two bodies (the other car centred on its position)
        overlap = (ds + other_length / 2 > -vehicle.rear_overhang) & (ds - other_length / 2 < front)
        # passing: within a window wide enough that a 5-10 Hz record always holds a sample
        # of it (closing at 50 m/s the cars move 10 m between samples at 5 Hz)
        passing = np.abs(ds - 0.5 * (front - vehicle.rear_overhang)) < PASSING_WINDOW
        ego_left = result.d[steps] + 0.5 * vehicle.width  # approximately, heading small
        lat_gap = (d_o - other_width / 2) - ego_left
        if np.any(onc & passing):
            out["min_lateral_gap_oncoming_m"] = float(lat_gap[onc & passing].min())
            out["mean_lateral_gap_oncoming_m"] = float(lat_gap[onc & passing].mean())
            out["oncoming_passings"] = int(np.unique(np.array(log.vid)[keep][onc & passing]).size)
        cross = crossing[steps] & onc & (ds > 0)
        if np.any(cross):
            out["min_longitudinal_gap_oncoming_m"] = float(
                (ds[cross] - other_length / 2 - front).min()
            )
        closing = result.v[steps] + ov
        soon = onc & (ds > 0) & (ds < time_gap * np.maximum(closing, 1.0))
        out["centre_line_crossings_with_oncoming"] = int(
            np.unique(steps[soon & crossing[steps]]).size
        )
        # footprint overlap: same Frenet box test, any direction
        same_place = overlap & (np.abs(d_o - d_e) < 0.5 * (vehicle.width + other_width))
        out["collisions_footprint"] = int(np.unique(steps[same_place]).size)
    return out

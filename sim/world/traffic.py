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

from sim.config.errors import TrafficError
from sim.config.world import TrafficParams

FloatArray = NDArray[np.float64]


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
    leader: list[tuple[int, float, float, float]] = field(default_factory=list)  # k, gap, v, v_ego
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
        lengths: dict[str, list[float]],
        params: TrafficParams,
        dt: float,
        duration: float,
        ego_start: float,
        ego_length: float,
        ego_width: float,
        ego_lane: int = 0,
    ) -> None:
        """``routes``: the ego's direction ("forward") and the other ("backward", empty on a
        one-way road), edge ids in driving order; ``lengths`` the edges' lengths [m]."""
        self.params = params
        self.every = params.step_every
        self.log = TrafficLog()
        self.oncoming_near = False
        self.leader: tuple[float, float] | None = None  # (gap [m], speed [m/s]) ahead
        self._leader_k = 0
        self._ego_lane = ego_lane
        routes = {k: v for k, v in routes.items() if v}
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
        lengths: dict[str, list[float]],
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
            'maxSpeed="60" minGap="0" color="1,0,0"/>',
        ]
        for name, edges in routes.items():
            lines.append(f'  <route id="{name}" edges="{" ".join(edges)}"/>')
        lines.append(
            f'  <vehicle id="{self.EGO}" type="egotype" route="forward" depart="0" '
            f'departPos="{max(ego_start, 0.1) + ego_length:.2f}" departSpeed="0" '
            f'departLane="{self._ego_lane}"/>'
        )
        vehicles: list[tuple[float, str]] = []
        for name, edges in routes.items():
            ends = np.cumsum(lengths[name])
            total = float(ends[-1])
            # spread over the road at the start (not on top of the ego): each starts on its
            # own edge, with the rest of the route ahead of it
            pos = float(rng.uniform(0.0, p.initial_spacing))
            k = 0
            vtype = "car" if name == "backward" or not p.faster_ahead else "fast"
            while pos < total - 50.0:
                if name == "backward" or pos > ego_start + 80.0:
                    e = min(int(np.searchsorted(ends, pos, side="right")), len(edges) - 1)
                    begin = float(ends[e - 1]) if e else 0.0
                    edge_len = float(ends[e]) - begin
                    local = min(max(pos - begin, 5.0), max(edge_len - 10.0, 5.0))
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
            # a stream of vehicles_per_hour (0: none, only the vehicles placed at the start)
            rate = p.vehicles_per_hour
            t, k = (float(rng.exponential(3600.0 / rate)) if rate > 0.0 else math.inf), 0
            while t < duration:
                vehicles.append(
                    (
                        t,
                        f'  <vehicle id="{name}_{k}" type="{vtype}" '
                        f'route="{name}" depart="{t:.2f}" departSpeed="desired"/>',
                    )
                )
                t += float(rng.exponential(3600.0 / rate))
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
            lead = ls.vehicle.getLeader(self.EGO, self.params.sensing_range)
            if lead and lead[0]:
                self.leader = (float(lead[1]), float(ls.vehicle.getSpeed(lead[0])))
                self._leader_k = k
                log.leader.append((k, self.leader[0], self.leader[1], speed))
            else:
                self.leader = None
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

    def leader_at(self, k: int, speed: float, dt: float) -> tuple[float, float] | None:
        """The vehicle ahead in the ego's lane at loop step ``k``: ``(gap [m], speed [m/s])``
        (bumper to bumper), carried on from SUMO's last step at the two speeds; or None."""
        if self.leader is None:
            return None
        gap, v_lead = self.leader
        return gap - (speed - v_lead) * (k - self._leader_k) * dt, v_lead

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

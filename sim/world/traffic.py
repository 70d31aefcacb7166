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

"""highway-env on our maps: its Road and lane classes, its vehicles and pygame renderer.

:func:`highway_road` builds a ``highway_env.road.road.Road`` whose network holds both
lanes of an ldmsim map as ``PolyLaneFixedWidth`` lanes through the lane centre lines, so
highway-env's vehicles and behaviours drive on Main Road 62. highway-env draws with the
y axis down; the map is mirrored (``y -> -y``, headings negated) on the way in so the
picture is not, and :func:`to_highway` / :func:`from_highway` convert poses.

:func:`render_run` draws a run folder as a GIF with highway-env's ``RoadGraphics`` and
``VehicleGraphics`` on an off-screen pygame surface (``SDL_VIDEODRIVER=dummy``), the view
following the car.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from sim.world.road import Road


def to_highway(x: Any, y: Any, heading: Any) -> tuple[Any, Any, Any]:
    """Our pose to highway-env's (y down)."""
    return x, -np.asarray(y), -np.asarray(heading)


def from_highway(x: Any, y: Any, heading: Any) -> tuple[Any, Any, Any]:
    """highway-env's pose to ours."""
    return x, -np.asarray(y), -np.asarray(heading)


def highway_road(net: str | Path, spacing: float = 20.0) -> Any:
    """A highway-env ``Road`` with the map's two lanes (``fwd`` and ``bwd`` edges)."""
    from highway_env.road.lane import LineType, PolyLaneFixedWidth
    from highway_env.road.road import Road as HRoad
    from highway_env.road.road import RoadNetwork

    network = RoadNetwork()
    for direction, (a, b) in (("forward", ("start", "end")), ("backward", ("end", "start"))):
        road = Road.from_net(net, direction)
        s = np.arange(0.0, road.length, spacing)
        s = np.append(s, road.length)
        x, y = road.to_xy(s, 0.0)
        hx, hy, _ = to_highway(x, y, 0.0)
        lines = (
            (LineType.STRIPED, LineType.CONTINUOUS_LINE)
            if direction == "forward"
            else (LineType.NONE, LineType.CONTINUOUS_LINE)
        )
        lane = PolyLaneFixedWidth(
            list(zip(hx.tolist(), hy.tolist(), strict=True)),
            width=road.lane_width,
            line_types=lines,
        )
        network.add_lane(a, b, lane)
    return HRoad(network=network, np_random=np.random.default_rng(0), record_history=False)


def render_run(
    run_dir: str | Path,
    out: str | Path,
    every: int = 10,
    seconds: float | None = 60.0,
    size: tuple[int, int] = (600, 300),
    scaling: float = 4.0,
) -> Path:
    """A GIF of a run: the car on the road, one frame every ``every`` steps."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    import pandas as pd
    import pygame
    from highway_env.road.graphics import RoadGraphics, WorldSurface
    from highway_env.vehicle.graphics import VehicleGraphics
    from highway_env.vehicle.kinematics import Vehicle
    from PIL import Image

    run = Path(run_dir)
    frame = pd.read_parquet(run / "timeseries.parquet")
    scenario = json.loads((run / "scenario.json").read_text())
    hroad = highway_road(scenario["map"])
    vp = scenario["vehicle"]
    pygame.display.init()
    pygame.display.set_mode(size)  # pixel formats for the vehicle sprites (off-screen)
    surface = WorldSurface(size, 0, pygame.Surface(size))
    surface.scaling = scaling
    surface.centering_position = [0.5, 0.5]
    last = len(frame) if seconds is None else min(len(frame), int(seconds / 0.05))
    images = []
    ego = Vehicle(hroad, [0.0, 0.0], 0.0, 25.0)
    ego.LENGTH, ego.WIDTH = float(vp["length"]), float(vp["width"])
    front = float(vp["length"]) - float(vp["rear_overhang"])
    for k in range(0, last, every):
        row = frame.iloc[k]
        # the body centre, from the rear axle
        cx = row.x + (front - 0.5 * float(vp["length"])) * np.cos(row.yaw)
        cy = row.y + (front - 0.5 * float(vp["length"])) * np.sin(row.yaw)
        hx, hy, hh = to_highway(cx, cy, row.yaw)
        ego.position = np.array([hx, float(hy)])
        ego.heading = float(hh)
        surface.fill(surface.GREY)
        surface.move_display_window_to(ego.position)
        RoadGraphics.display(hroad, surface)
        VehicleGraphics.display(ego, surface)
        raw = pygame.image.tobytes(surface, "RGB")
        images.append(Image.frombytes("RGB", size, raw))
    pygame.quit()
    out_path = Path(out)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(
        out_path, save_all=True, append_images=images[1:], duration=int(every * 50), loop=0
    )
    return out_path

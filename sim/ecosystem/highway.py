"""highway-env on our maps: its Road and lane classes, its vehicles and pygame renderer.

:func:`highway_road` builds a ``highway_env.road.road.Road`` whose network holds the lane
of an ldmsim road (a route of any net) as a ``PolyLaneFixedWidth`` lane through its centre
line, so highway-env's vehicles and behaviours drive on Main Road 62. highway-env draws with the
y axis down; the map is mirrored (``y -> -y``, headings negated) on the way in so the
picture is not, and :func:`to_highway` / :func:`from_highway` convert poses.

:func:`render_run` draws a run folder as a GIF with highway-env's ``RoadGraphics`` and
``VehicleGraphics`` on an off-screen pygame surface (``SDL_VIDEODRIVER=dummy``), the view
following the car.
"""

from __future__ import annotations

import os
from collections.abc import Callable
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


def highway_road(road: Road, spacing: float = 20.0) -> Any:
    """A highway-env ``Road`` of the run's lane (``start`` to ``end``; its drawing is the
    ego lane's own): the route the run drove, one-way roads and junction nets alike."""
    from highway_env.road.lane import LineType, PolyLaneFixedWidth
    from highway_env.road.road import Road as HRoad
    from highway_env.road.road import RoadNetwork

    network = RoadNetwork()
    s = np.append(np.arange(0.0, road.length, spacing), road.length)
    x, y = road.to_xy(s, 0.0)
    hx, hy, _ = to_highway(x, y, 0.0)
    lane = PolyLaneFixedWidth(
        list(zip(hx.tolist(), hy.tolist(), strict=True)),
        width=road.lane_width,
        line_types=(LineType.STRIPED, LineType.CONTINUOUS_LINE),
    )
    network.add_lane("start", "end", lane)
    return HRoad(network=network, np_random=np.random.default_rng(0), record_history=False)


def render_window(
    metrics: dict[str, Any],
    s: Any,
    curve: int | None = None,
    start: float | None = None,
    stop: float | None = None,
    margin: float = 150.0,
    where: str = "the run",
) -> tuple[float, float, str]:
    """The stations ``(from, to)`` to draw and what they are: ``--from/--to``, else the
    evaluation curve asked for, else the worst (smallest border distance) with ``margin``,
    else the whole run."""
    if start is not None or stop is not None:
        a = float(s[0]) if start is None else start
        b = float(s[-1]) if stop is None else stop
        return a, b, f"stations {a:.0f}-{b:.0f} m"
    curves = {c["number"]: c for c in metrics.get("curves", [])}
    number = curve if curve is not None else metrics.get("worst_curve")
    if curve is not None and curve not in curves:
        from sim.config.errors import UserError

        have = sorted(curves)
        raise UserError(f"{where}: the run has no evaluation curve {curve}; it has {have}")
    if number is None or number not in curves:
        return float(s[0]), float(s[-1]), "the whole run"
    c = curves[number]
    label = "the worst curve" if curve is None else "curve"
    return c["s_start"] - margin, c["s_end"] + margin, f"{label} {number}"


def render_run(
    run_dir: str | Path,
    out: str | Path,
    every: int = 10,
    curve: int | None = None,
    start: float | None = None,
    stop: float | None = None,
    size: tuple[int, int] = (720, 360),
    scaling: float = 8.0,
    say: Callable[[str], None] | None = None,
) -> Path:
    """A GIF of a run around its worst evaluation curve (or ``curve``, or ``start`` to
    ``stop`` [m]): the ego lane's borders, the car's footprint (highway-env's vehicle
    graphics on its off-screen surface) and the planned path ahead of it, one frame every
    ``every`` steps. ``say`` hears what looks wrong but is drawn (one frame)."""
    run = Path(run_dir)
    out_path = _gif_path(run, out, every)
    from sim.run.folder import read_run, run_road

    folder = read_run(run)
    frame, scenario, metrics = folder.frame, folder.scenario, folder.metrics
    road = run_road(folder)
    a, b, what, steps = _render_steps(run, frame, metrics, curve, start, stop, every, say)
    images = _draw_frames(road, frame, scenario, a, b, what, steps[::every], size, scaling)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    dt = float(scenario.get("dt", 0.05))
    # real time, within what a GIF's frame delay can hold (a 16-bit count of 10 ms)
    delay = min(max(round(every * dt * 1000.0), 20), 655_350)
    images[0].save(out_path, save_all=True, append_images=images[1:], duration=delay, loop=0)
    return out_path


def _gif_path(run: Path, out: str | Path, every: int) -> Path:
    """Checks ``every`` and ``out``; returns the GIF to write (``out`` or one in it)."""
    from sim.config.errors import UserError

    if every < 1:
        raise UserError(f"--every {every}: allowed a whole number of steps from 1")
    out_path = Path(out)
    if out_path.is_dir():
        out_path = out_path / f"{run.resolve().name}.gif"
    elif out_path.suffix.lower() != ".gif":
        raise UserError(f"-o {out}: the render is a GIF; name a .gif file (or a folder)")
    return out_path


def _render_steps(
    run: Path, frame: Any, metrics: dict[str, Any], curve: int | None, start: float | None,
    stop: float | None, every: int, say: Callable[[str], None] | None,
) -> tuple[float, float, str, Any]:  # fmt: skip
    """The stations to draw, what they are and the run's steps between them (checked)."""
    from sim.config.errors import UserError

    s = frame["s"].to_numpy()
    a, b, what = render_window(metrics, s, curve, start, stop, where=str(run))
    steps = np.flatnonzero((s >= a) & (s <= b))
    if steps.size == 0:
        raise UserError(f"{run}: the run has no step between {a:.0f} and {b:.0f} m")
    if steps.size > 1 and every >= steps.size and say is not None:
        say(f"--every {every} is more than the {steps.size} steps of {what}: one frame")
    return a, b, what, steps


def _draw_frames(
    road: Road, frame: Any, scenario: dict[str, Any], a: float, b: float, what: str,
    steps: Any, size: tuple[int, int], scaling: float,
) -> list[Any]:  # fmt: skip
    """The GIF's frames (PIL images) at ``steps`` on highway-env's off-screen surface."""
    # the renderer is heavy (1-2 s): only once the folder and the options are good
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # its banner is not our output
    import pygame
    from highway_env.road.graphics import WorldSurface
    from highway_env.vehicle.kinematics import Vehicle
    from PIL import Image

    hroad = highway_road(road)
    vp = scenario["vehicle"]
    pygame.display.init()
    pygame.display.set_mode(size)  # pixel formats for the vehicle sprites (off-screen)
    surface = WorldSurface(size, 0, pygame.Surface(size))
    surface.scaling = scaling
    surface.centering_position = [0.5, 0.5]
    font = pygame.font.Font(None, 20) if pygame.font.get_init() or _font_init() else None
    images = []
    ego = Vehicle(hroad, [0.0, 0.0], 0.0, 25.0)
    ego.LENGTH, ego.WIDTH = float(vp["length"]), float(vp["width"])
    front = float(vp["length"]) - float(vp["rear_overhang"])
    px, py = to_highway(frame["path_x"].to_numpy(), frame["path_y"].to_numpy(), 0.0)[:2]
    borders = _borders(road, a, b)
    ahead = int(3.0 / 0.05)  # the planned path's points abreast the car over the next 3 s
    for k in steps:
        row = frame.iloc[k]
        # the body centre, from the rear axle
        cx = row.x + (front - 0.5 * float(vp["length"])) * np.cos(row.yaw)
        cy = row.y + (front - 0.5 * float(vp["length"])) * np.sin(row.yaw)
        hx, hy, hh = to_highway(cx, cy, row.yaw)
        ego.position = np.array([hx, float(hy)])
        ego.heading = float(hh)
        path = list(zip(px[k : k + ahead], py[k : k + ahead], strict=True))
        text = (
            f"{scenario['name']}: {what}, s = {row.s:.0f} m, d = {row.d:+.2f} m"
            if font is not None
            else ""
        )
        raw = _draw_frame(surface, ego, borders, path, font, text, size)
        images.append(Image.frombytes("RGB", size, raw))
    pygame.quit()
    return images


def _borders(road: Road, a: float, b: float) -> list[list[tuple[float, float]]]:
    """The ego lane's borders from ``a - 100`` to ``b + 100`` m, as highway-env points."""
    near = (road.s >= a - 100.0) & (road.s <= b + 100.0)
    borders = []
    for bx, by in (road.left_border(), road.right_border()):
        hx_, hy_, _ = to_highway(bx[near], by[near], 0.0)
        borders.append(list(zip(hx_.tolist(), hy_.tolist(), strict=True)))
    return borders


def _draw_frame(
    surface: Any, ego: Any, borders: list[Any], path: list[Any], font: Any, text: str,
    size: tuple[int, int],
) -> bytes:  # fmt: skip
    """One frame (RGB bytes): the lane's borders, the path ahead, the car and its caption."""
    import pygame
    from highway_env.vehicle.graphics import VehicleGraphics

    surface.fill(surface.GREY)
    surface.move_display_window_to(ego.position)
    for line in borders:  # the ego lane's own borders (its corridor)
        pygame.draw.lines(surface, (255, 255, 255), False, [surface.vec2pix(q) for q in line], 2)
    pts = [surface.vec2pix((float(x), float(y))) for x, y in path]
    if len(pts) > 1:
        pygame.draw.lines(surface, (40, 120, 255), False, pts, 3)
    VehicleGraphics.display(ego, surface)
    if font is not None:
        surface.blit(font.render(text, True, (255, 255, 255)), (8, 8))
        legend = "white: the lane's borders; blue: planned path (next 3 s)"
        surface.blit(font.render(legend, True, (120, 170, 255)), (8, size[1] - 22))
    return pygame.image.tobytes(surface, "RGB")


def _font_init() -> bool:
    import pygame

    try:
        pygame.font.init()
    except Exception:  # no font support in this pygame build
        return False
    return bool(pygame.font.get_init())

"""Shared fixtures: the repository's maps and small maps built on the fly."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

# The suite runs its kernels compiled, as it did before the tiers (planner/jit.py): no
# background compile outlives it, and no test's tier depends on how far one has got.
# tests/test_jit.py runs both tiers and the auto tier's first run on purpose.
os.environ.setdefault("LDMSIM_JIT", "compiled")

from sim.mapbuild.build import build
from sim.world import alignment as alignment_io
from sim.world.alignment import ElementKind, chain
from sim.world.geo import tmerc

ROOT = Path(__file__).resolve().parents[1]
M62_NET = ROOT / "maps" / "m62" / "m62.net.xml"
S_CURVE_NET = ROOT / "maps" / "s_curve" / "s_curve.net.xml"


def drive(road, planner, controller=None, vehicle=None, speed=None, **route):  # type: ignore[no-untyped-def]
    """Run ``planner`` (pure pursuit, kinematic bicycle, clean camera) on ``road``."""
    from controllers.pure_pursuit import PurePursuit
    from sim.config.world import RouteConfig, SensorParams, SpeedConfig, VehicleParams
    from sim.run.loop import Simulation
    from sim.world.sensor import LaneSensor
    from sim.world.vehicle import KINEMATIC

    vehicle = vehicle or VehicleParams()
    controller = controller or PurePursuit(wheelbase=vehicle.wheelbase)
    sensor = LaneSensor(road, SensorParams(), np.random.default_rng(0))
    return Simulation(
        road, planner, controller, KINEMATIC, vehicle, sensor, dt=0.05,
        route=RouteConfig(map=road.source, **route), speed=speed or SpeedConfig(),
    ).run()  # fmt: skip


Pieces = Sequence[tuple[ElementKind, float, float, float]]


@pytest.fixture(autouse=True)
def _private_cache(
    tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("LDMSIM_CACHE", str(tmp_path_factory.getbasetemp() / "road-cache"))


@pytest.fixture
def make_map(tmp_path: Path) -> Callable[..., Path]:
    """Build a map folder from alignment pieces; returns the net path."""

    def _make(
        pieces: Pieces, name: str = "tiny", lane_width: float = 3.7, max_curvature: float = 0.005
    ) -> Path:
        folder = tmp_path / name
        folder.mkdir()
        (folder / "map.toml").write_text(
            f'[map]\nname = "{name}"\nlane_width = {lane_width}\nedge_length = 500.0\n'
        )
        start = (0.0, 0.0, math.radians(30.0))
        a = chain(name, tmerc(47.07, 18.7), start, pieces, max_abs_curvature=max_curvature)
        (folder / "alignment.toml").write_text(alignment_io.dumps(a))
        return build(folder)

    return _make


def winding_pieces(
    radius: float, curves: int = 4, arc: float = 120.0
) -> list[tuple[str, float, float, float]]:
    """Reverse curves of one radius, spirals R/3 long (RAL), 80 m straights between."""
    k, spiral = 1.0 / radius, radius / 3.0
    pieces: list[tuple[str, float, float, float]] = [("line", 300.0, 0.0, 0.0)]
    for i in range(curves):
        sign = 1.0 if i % 2 == 0 else -1.0
        pieces += [("spiral", spiral, 0.0, sign * k), ("arc", arc, sign * k, sign * k)]
        pieces += [("spiral", spiral, sign * k, 0.0), ("line", 80.0, 0.0, 0.0)]
    return [*pieces, ("line", 400.0, 0.0, 0.0)]

"""A population of synthetic drivers and their drives on a map.

``draw_population(count, seed)`` spans calm to sporty: driver ``i`` has the style
``u = i / (count - 1)`` and, from one seeded generator, per-driver draws:

==================  =========================================  ==========================
trait               draw                                       unit
==================  =========================================  ==========================
cut (strength)      ``40 + 200 u``                             m per 1/m
left/right ratio    ``r ~ U(0.6, 1.4)``; cut_left = cut * r,   -
                    cut_right = cut / r
smoothing_length    ``15 + 25 u``                              m
anticipation        ``max(0, 5 + 25 u + N(0, 3))``             m
side_bias           ``clip(N(-0.05, 0.10), -0.3, 0.3)``        m (left +)
wander_sigma        ``0.02 + 0.05 u``                          m
wander_tau          ``U(2, 8)``                                s
==================  =========================================  ==========================

Each driver drives the road in both directions at 25 m/s, 20 Hz: the *forward* drive
(Dunaujvaros to Szekesfehervar) is the reference the models are validated against, the
*backward* drive (the way back) is the training data they are calibrated on.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from sim.config import drive_file as drive_io
from sim.config import map_meta
from sim.config.errors import DriveError
from sim.config.tomlio import dumps_toml, read_toml
from sim.config.validate import FileModel, validate
from sim.study.human import FAMILIES, DriverTraits, human_path
from sim.world.geo import LocalFrame
from sim.world.road import Road

DT = 0.05  # [s]
DIRECTIONS = ("forward", "backward")


def draw_population(count: int, seed: int, family: str = "optimal_control") -> list[DriverTraits]:
    """``count`` drivers from calm to sporty (see the module docstring) of one family, or
    ``"mixed"``: the families in turn (optimal control, minimum curvature, two-point)."""
    if family != "mixed" and family not in FAMILIES:
        raise DriveError(f"drivers generate: --family {family!r}; allowed {[*FAMILIES, 'mixed']}")
    if not 1 <= count <= 1000:
        raise DriveError(f"drivers generate: --count {count}: allowed 1 to 1000 drivers")
    rng = np.random.default_rng(seed)
    extra = np.random.default_rng([seed, 2])  # the two-point traits: the others' draws stay
    out = []
    for i in range(count):
        u = i / (count - 1) if count > 1 else 0.5
        cut = 40.0 + 200.0 * u
        ratio = float(rng.uniform(0.6, 1.4))
        out.append(
            DriverTraits(
                name=f"driver{i + 1:02d}",
                cut_left=cut * ratio,
                cut_right=cut / ratio,
                smoothing_length=15.0 + 25.0 * u,
                anticipation=max(0.0, 5.0 + 25.0 * u + float(rng.normal(0.0, 3.0))),
                side_bias=float(np.clip(rng.normal(-0.05, 0.10), -0.3, 0.3)),
                wander_sigma=0.02 + 0.05 * u,
                wander_tau=float(rng.uniform(2.0, 8.0)),
                family=FAMILIES[i % len(FAMILIES)] if family == "mixed" else family,
                # two_point: a near point 6-12 m, a far point 1.5-3 s ahead, gains +-20 %
                near_distance=6.0 + 6.0 * u,
                far_time=float(extra.uniform(1.5, 3.0)),
                k_far=5.0 * float(extra.uniform(0.8, 1.2)),
                k_near=2.0 * float(extra.uniform(0.8, 1.2)),
                k_int=1.5 * float(extra.uniform(0.8, 1.2)),
                delay=float(extra.uniform(0.1, 0.2)),
            )
        )
    if family == "min_curvature" or family == "mixed":  # straighten over 60-140 m
        out = [
            replace(t, smoothing_length=60.0 + 80.0 * (i / max(count - 1, 1)))
            if t.family == "min_curvature"
            else t
            for i, t in enumerate(out)
        ]
    return out


def drive_columns(
    road: Road,
    traits: DriverTraits,
    rng: np.random.Generator,
    projection: str | None,
    stop_margin: float = 160.0,
) -> dict[str, Any]:
    """The signals of one drive over the road (``ldmsim-drive/1`` columns)."""
    from scipy.interpolate import CubicSpline

    hp = human_path(road, traits, rng)
    n = int((road.length - stop_margin) / (traits.speed * DT))
    t = np.arange(n) * DT
    s = traits.speed * t
    # a C2 spline through the driver's offsets: its slope and curvature are smooth (linear
    # interpolation of a 2 m grid made the yaw rate chatter between grid points)
    spline = CubicSpline(hp.s, hp.d)
    d = spline(s)
    slope = spline(s, 1)
    x, y = road.to_xy(s, d)
    # the path's curvature from the road's exact curvature and the offset's (small angles):
    # the heading of the net's polyline steps every vertex and would make the yaw rate chatter
    kappa_road = road.curvature_at(s)
    kappa = kappa_road / (1.0 - kappa_road * d) + spline(s, 2)
    half = 0.5 * road.lane_width
    cols: dict[str, Any] = {
        "t": t,
        "x": x,
        "y": y,
        "speed": np.full(n, traits.speed),
        "yaw_rate": traits.speed * kappa,
        "lane_left": half - d,
        "lane_right": -half - d,
        "lane_heading": -np.arctan(slope),
        "lane_curvature": kappa_road,
    }
    if projection:
        lat, lon = LocalFrame(projection).to_latlon(x, y)
        cols["lat"], cols["lon"] = lat, lon
    return cols


def generate(
    net: str | Path,
    count: int,
    seed: int,
    out_dir: str | Path,
    progress: Callable[[int, int, str], None] | None = None,
    family: str = "optimal_control",
) -> list[Path]:
    """Draw the population and write each driver's drives and ``drivers.toml``;
    ``progress(done, total, name)`` after each driver."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    net_path = Path(net).resolve()
    projection = map_meta.projection_of(net_path)
    population = draw_population(count, seed, family)
    children = np.random.default_rng(seed).spawn(count)
    roads = {d: Road.from_net(net_path, d) for d in DIRECTIONS}
    written = []
    header = (
        "Synthetic drivers made by `ldmsim drivers generate`\n"
        "(sim/study/drivers.py, sim/study/human.py).\n"
        f"count = {count}, seed = {seed}; not real drivers. net: relative to this file."
    )
    table: dict[str, Any] = {"net": os.path.relpath(net_path, out.resolve()), "driver": []}
    for traits, rng in zip(population, children, strict=True):
        files = {}
        for direction in DIRECTIONS:
            cols = drive_columns(roads[direction], traits, rng, projection)
            path = out / f"{traits.name}_{direction}.parquet"
            drive_io.write(
                path,
                cols,
                {
                    "map": str(net_path),
                    "direction": direction,
                    "driver": traits.name,
                    "family": traits.family,
                },
            )
            files[direction] = path.name
            written.append(path)
        table["driver"].append({**traits.as_dict(), **files})
        if progress is not None:
            progress(len(written) // len(DIRECTIONS), count, traits.name)
    (out / "drivers.toml").write_text(dumps_toml(table, header))
    return written


def read_population(folder: str | Path) -> tuple[Path, list[dict[str, Any]]]:
    """The net and the driver records of a ``drivers.toml``."""
    p = Path(folder) / "drivers.toml"
    data = read_toml(p, DriveError, "not found; run `ldmsim drivers generate` first")
    f = validate(DriversFile, data, p, DriveError)
    return (p.parent / f.net).resolve(), [dict(r) for r in data["driver"]]


def _record_model() -> type[FileModel]:
    """A ``[[driver]]`` record: its traits (:class:`DriverTraits`) and its two drives."""
    from pydantic import create_model

    fields: dict[str, Any] = {k: (Any, None) for k in DriverTraits.__dataclass_fields__}
    fields["name"] = (str, Field(min_length=1))
    for d in DIRECTIONS:
        fields[d] = (str, Field(min_length=1, description=f"its {d} drive, a file"))
    return create_model("DriverRecord", __base__=FileModel, **fields)


DriverRecord = _record_model()


class DriversFile(FileModel):
    """A ``drivers.toml``: the net the drives were made on and a record per driver."""

    net: str = Field(min_length=1, description="the net, relative to this file")
    driver: list[DriverRecord] = Field(  # type: ignore[valid-type]
        min_length=1, description="[[driver]] records"
    )


def traits_of(record: dict[str, Any]) -> DriverTraits:
    """The traits in a ``drivers.toml`` record."""
    fields = DriverTraits.__dataclass_fields__
    return DriverTraits(**{k: v for k, v in record.items() if k in fields})

"""Random rural roads, designed the way roads are: straights and clothoid-arc-clothoid
curves, some of them reverse curves, written as OpenDRIVE and converted to a SUMO net.

A road of about ``length`` metres (from one seeded generator):

- it starts and ends with a straight (150-300 m) and alternates straights (80-400 m) and
  curves; with ``reverse_probability`` a curve is followed at once by one of the other
  hand (an S-curve with no straight between, the spirals meeting at zero curvature);
- a curve has a radius drawn log-uniformly from ``[radius_min, radius_max]``, a
  deflection of 20-90 degrees, spirals of ``A = R / sqrt(3)`` (length ``R / 3``, inside
  the German RAL 2012 guidance ``R / 3 <= A <= R``) and an arc of at least 50 m (RAL); where
  the heading has turned more than 60 degrees from the start, the next curve turns back,
  so the road does not wind onto itself;
- one lane width, drawn from ``[lane_width_min, lane_width_max]`` (5 cm steps), and
  ``lanes_per_direction`` lanes each way.

Elements join with continuous position, heading and curvature by construction (the
alignment checks it on load). ``ldmsim map generate --seed N -o DIR`` writes ``DIR/map.toml``
(with the recipe as its ``[design]``, so ``ldmsim map design DIR`` makes the same road
again), ``alignment.toml``, the ``.xodr`` and the net.
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from sim.config.errors import MapError
from sim.config.validate import FileModel, validate
from sim.mapbuild.design import MIN_ARC_LENGTH
from sim.mapbuild.recipe import Recipe
from sim.world.alignment import Alignment, ElementKind, chain
from sim.world.geo import tmerc

Piece = tuple[ElementKind, float, float, float]
#: a suite road's name: one folder inside the output (no path, no "..", nothing to escape)
SUITE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}")


def _curve(radius: float, deflection: float, sign: float) -> list[Piece]:
    """Clothoid-arc-clothoid of radius ``radius`` turning ``deflection`` [rad]."""
    k = sign / radius
    spiral = radius / 3.0
    arc = max(radius * deflection - spiral, MIN_ARC_LENGTH)
    return [("spiral", spiral, 0.0, k), ("arc", arc, k, k), ("spiral", spiral, k, 0.0)]


def _turn(pieces: list[Piece]) -> float:
    """Total heading change of pieces [rad]."""
    return sum(0.5 * (k0 + k1) * length for _, length, k0, k1 in pieces)


def random_pieces(recipe: Recipe, rng: np.random.Generator) -> tuple[list[Piece], float]:
    """The road's planView pieces and its lane width (see the module docstring)."""
    pieces: list[Piece] = [("line", float(rng.uniform(150.0, 300.0)), 0.0, 0.0)]
    total = pieces[0][1]
    heading = 0.0
    log_r = (math.log(recipe.radius_min), math.log(recipe.radius_max))
    while total < recipe.length - 300.0:
        sign = float(rng.choice([-1.0, 1.0]))
        if abs(heading) > math.radians(60.0):
            sign = -math.copysign(1.0, heading)
        group = _curve(
            math.exp(float(rng.uniform(*log_r))), math.radians(float(rng.uniform(20.0, 90.0))), sign
        )
        if rng.random() < recipe.reverse_probability:  # an S-curve: the other hand at once
            group += _curve(
                math.exp(float(rng.uniform(*log_r))),
                math.radians(float(rng.uniform(20.0, 90.0))),
                -sign,
            )
        group.append(("line", float(rng.uniform(80.0, 400.0)), 0.0, 0.0))
        pieces += group
        heading += _turn(group)
        total += sum(p[1] for p in group)
    pieces.append(("line", max(150.0, recipe.length - total), 0.0, 0.0))
    steps = round((recipe.lane_width_max - recipe.lane_width_min) / 0.05)
    width = recipe.lane_width_min + 0.05 * int(rng.integers(0, steps + 1))
    return pieces, round(width, 2)


def random_alignment(recipe: Recipe, name: str) -> tuple[Alignment, float]:
    """The alignment of a recipe's road (in a local frame near the M62's) and its width."""
    rng = np.random.default_rng(recipe.seed)
    pieces, width = random_pieces(recipe, rng)
    start = (0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
    limit = 1.0 / recipe.radius_min * 1.001
    return chain(name, tmerc(47.07, 18.7), start, pieces, max_abs_curvature=limit), width


def map_toml(name: str, recipe: Recipe, width: float, note: str = "") -> str:
    """The ``map.toml`` of a generated road."""
    from sim.config.tomlio import dumps_toml

    table = {
        "map": {
            "name": name,
            "lane_width": width,
            "edge_length": 500.0,
            "curve_resolution": 2.0,
            "speed_limit": recipe.speed_limit,
            "lanes_per_direction": recipe.lanes_per_direction,
            "lane_pattern": recipe.lane_pattern,
        },
        "design": {"method": "random", **asdict(recipe)},
    }
    return dumps_toml(table, note)


def _suite_road() -> type[FileModel]:
    """A suite's ``[[road]]``: its ``name`` and the keys of a :class:`Recipe` (whose values
    :meth:`Recipe.from_table` checks)."""
    from dataclasses import fields

    from pydantic import create_model

    keys: dict[str, Any] = {f.name: (Any, None) for f in fields(Recipe)}
    return create_model("SuiteRoad", __base__=FileModel, name=(Any, None), **keys)


SuiteRoad = _suite_road()


class SuiteFile(FileModel):
    """A suite file: ``[[road]]`` tables, each a ``name`` and the keys of a :class:`Recipe`."""

    road: list[SuiteRoad] = Field(  # type: ignore[valid-type]
        min_length=1, description="[[road]] tables"
    )


def read_suite(path: str | Path) -> list[tuple[str, Recipe]]:
    """The ``[[road]]`` recipes of a suite file: ``name`` and the keys of :class:`Recipe`."""
    from sim.config.tomlio import read_toml

    p = Path(path)
    data = read_toml(p, MapError, "suite file not found")
    validate(SuiteFile, data, p, MapError)
    roads = data["road"]
    out = []
    seen: set[str] = set()
    for i, table in enumerate(roads):
        if not isinstance(table, dict) or not isinstance(table.get("name"), str):
            raise MapError(f"{p}: road {i + 1} needs a 'name'")
        name = table["name"]
        if not SUITE_NAME.fullmatch(name) or name in (".", ".."):
            raise MapError(
                f"{p}: road {i + 1} name {name!r}: allowed a folder name of letters, digits, "
                "'_', '-' and '.' (it is written inside the output folder)"
            )
        if name in seen:
            raise MapError(f"{p}: road name {name!r} is given twice (the second would overwrite)")
        seen.add(name)
        rest = {k: v for k, v in table.items() if k != "name"}
        out.append((name, Recipe.from_table(rest, f"{p}: road {name!r}")))
    return out

"""The recipe of a generated road (light: the command line reads its defaults for its
help without importing numpy; :mod:`sim.mapbuild.generate` draws the road)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from sim.config.errors import MapError


@dataclass(frozen=True)
class Recipe:
    """What kind of road to draw (the ``[design]`` of a generated map, ``method = "random"``)."""

    seed: int = 0
    length: float = 3000.0  # [m] about
    radius_min: float = 150.0  # [m]
    radius_max: float = 1000.0  # [m]
    lane_width_min: float = 3.0  # [m]
    lane_width_max: float = 3.75  # [m]
    lanes_per_direction: int = 1
    reverse_probability: float = 0.3  # [-]
    speed_limit: float = 90.0  # [km/h]
    #: lanes that begin and end: none, 2+1, climbing, drop (sim.mapbuild.xodr.lane_counts)
    lane_pattern: str = "none"

    def check(self, where: str) -> None:
        """Ranges, with errors that name ``where`` (the file or option)."""
        rules: dict[str, tuple[float, float]] = {
            "seed": (0, 2**31 - 1),
            "length": (500.0, 100_000.0),
            "radius_min": (30.0, 20_000.0),
            "radius_max": (30.0, 20_000.0),
            "lane_width_min": (2.5, 5.0),
            "lane_width_max": (2.5, 5.0),
            "lanes_per_direction": (1, 4),
            "reverse_probability": (0.0, 1.0),
            "speed_limit": (10.0, 200.0),
        }
        patterns = ("none", "2+1", "climbing", "drop")  # sim.mapbuild.xodr.LANE_PATTERNS
        if self.lane_pattern not in patterns:
            raise MapError(
                f"{where}: lane_pattern = {self.lane_pattern!r} is not one of {list(patterns)}"
            )
        for f in fields(self):
            if f.name == "lane_pattern":
                continue
            v = getattr(self, f.name)
            lo, hi = rules[f.name]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                raise MapError(f"{where}: {f.name} = {v!r} is outside [{lo:g}, {hi:g}]")
            if f.name in ("seed", "lanes_per_direction") and float(v) != int(v):
                raise MapError(f"{where}: {f.name} = {v!r}: allowed a whole number")
        if self.radius_min > self.radius_max:
            raise MapError(f"{where}: radius_min {self.radius_min} > radius_max {self.radius_max}")
        if self.lane_width_min > self.lane_width_max:
            raise MapError(
                f"{where}: lane_width_min {self.lane_width_min} > lane_width_max "
                f"{self.lane_width_max}"
            )

    @classmethod
    def from_table(cls, table: dict[str, Any], where: str) -> Recipe:
        """A recipe from a TOML table; unknown keys are an error naming ``where``."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(table) - names)
        if unknown:
            raise MapError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(names)}")
        recipe = cls(**table)
        recipe.check(where)
        return recipe

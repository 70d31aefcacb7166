"""Frenetic's own search against ldmsim: an executor for freneticlib (1.0).

freneticlib's ``Executor`` base class calls ``_execute(test) -> dict`` with a test in its
road representation (curvatures, for the kappa ones); :class:`LdmsimExecutor` turns it
into road points (the representation's ``to_cartesian``), places them with their
bounding box centred in the competition's map (Frenetic's roads start at the origin),
checks them as the competition does and drives them with the system under test
(:mod:`sim.ecosystem.sbft.execute`). The result is the objective's feature aggregated
over the test's records, the outcome, and what ldmsim said:

- ``distance_from_center`` [m]: the body centre's distance from its lane's centre line
  (Frenetic's usual objective, maximised to push the car out of its lane);
- every field of the competition's records (``oob_percentage``, ``oob_distance``,
  ``vel_kmh``...), per record;
- ``info``: the competition's description (or why the road is invalid), and
  ``ldmsim_end_reason``.

freneticlib is a development dependency of ldmsim (it pulls BeamNGpy and more), so this
module imports it at its top: import it only where freneticlib is installed.

May import: what ``sim.ecosystem.sbft`` may, and freneticlib.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from freneticlib.executors.executor import Executor
from freneticlib.executors.outcome import Outcome

from sim.ecosystem.sbft import road as sbft_road
from sim.ecosystem.sbft.execute import FIELDS, execute, sut_table


def centred(points: list[tuple[float, float]], map_size: float) -> list[tuple[float, float]]:
    """The points moved so that their bounding box is centred in the square map."""
    xy = np.asarray(points, dtype=float)
    shift = 0.5 * map_size - 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    return [(float(x), float(y)) for x, y in xy + shift]


class LdmsimExecutor(Executor):  # type: ignore[misc]
    """freneticlib's executor driving its roads in ldmsim (the module docstring)."""

    def __init__(
        self,
        *args: Any,
        scenario: str | Path | None = None,
        speed_limit: float = 70.0,
        map_size: float = 200.0,
        oob_tolerance: float = 0.95,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.sut, self.source = sut_table(scenario, speed_limit)
        self.map_size, self.oob_tolerance = map_size, oob_tolerance
        self.executed = 0  # valid tests driven

    def _execute(self, test: Any) -> dict[str, Any]:
        feature = self.objective.feature
        points = centred(self.representation.to_cartesian(test), self.map_size)
        checked = sbft_road.check(points, self.map_size)
        if not checked.valid:
            return {feature: None, "outcome": Outcome.INVALID, "info": checked.message}
        done = execute(checked.nodes, self.sut, self.source, self.oob_tolerance)
        self.executed += 1
        if not done.records:
            return {feature: None, "outcome": done.outcome, "info": done.description}
        records = pd.DataFrame(done.records, columns=list(FIELDS))
        records["distance_from_center"] = 0.25 * sbft_road.ROAD_WIDTH - records["oob_distance"]
        if feature not in records.columns:
            raise KeyError(
                f"the objective's feature {feature!r} is not in ldmsim's records; they have "
                f"{sorted(records.columns)}"
            )
        value = records[feature].aggregate(self.objective.aggregator)
        return {
            feature: float(value), "outcome": done.outcome, "info": done.description,
            "ldmsim_end_reason": str(done.metrics.get("end_reason", "")),
        }  # fmt: skip

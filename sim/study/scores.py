"""The evaluation's results, typed: one :class:`ModelScore` per driver and model, and the
column specs that every output is made from.

One spec, every output: the CSV tables (:data:`TABLES`), ``summary.json``
(:data:`SUMMARY`), the report's tables (:data:`COMPACT`, and :data:`TABLES` again) and
the table ``ldmsim evaluate`` prints (:data:`PRINTED`) all read a :class:`Column`
(the score's field, the column's name, its label with the unit, the display scale), so a
figure is named, scaled and labelled in one place.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.config.catalog import BY_KEY

#: the models of the evaluation, in the order of every table
MODEL_ORDER = ("ldm", "ldm_heldout", "ldm_smooth", "eldm", "midlane", "plugin")

# The paper's Table 1 and 2 (real drivers, lane width 3.70 m): border violation [%],
# minimum border distance [m], average distance [m], side correctness [%].
PAPER = {
    1: (0.0, 0.458, 0.0204, 66.56),
    2: (0.0, 0.422, 0.0702, 59.96),
    3: (0.0, 0.627, 0.0529, 52.57),
    4: (0.0, 0.313, 0.0458, 52.79),
    5: (0.0, 0.156, 0.0391, 55.45),
    6: (0.0, 0.578, 0.0185, 64.79),
    7: (0.0, 0.143, 0.0519, 56.42),
    8: (0.0, 0.448, 0.0842, 52.44),
    9: (0.0, 0.473, 0.0379, 59.17),
    10: (0.0, 0.38, 0.0482, 45.1),
    11: (0.0, 0.439, 0.023, 68.32),
    12: (0.0, 0.025, 0.071, 60.78),
    13: (0.19, 0.0, 0.0577, 53.28),
    14: (0.0, 0.439, 0.0343, 55.4),
    15: (0.0, 0.438, 0.029, 53.0),
}
#: where each of the paper's four figures sits in :data:`PAPER`'s rows
PAPER_INDEX = {
    "border_violation_ratio": 0,
    "min_border_distance_m": 1,
    "avg_distance_m": 2,
    "side_correctness": 3,
}


@dataclass(frozen=True)
class ModelScore:
    """One model's scores against one human, on the scored stations (evaluation curves).

    Distances are lateral, planned (or driven) path to the human's at the same station
    unless named ``index`` (the same sample counted from each curve's entry, the authors'
    alignment; ``avg_drift_m`` the along-road distance of the two at that sample, which
    that figure includes: near zero, it measures lateral human-likeness); ratios are shares of
    the scored steps in [0, 1]; the safety and comfort figures are
    :func:`sim.run.metrics.summarize` over the scored steps.
    """

    avg_distance_m: float
    avg_distance_index_m: float
    max_distance_m: float
    avg_driven_distance_m: float
    max_driven_distance_m: float
    side_correctness: float  # [-] share of samples on the human's side of the mid-lane
    border_violation_ratio: float
    min_border_distance_m: float
    lateral_only_violation_ratio: float
    lateral_only_min_border_distance_m: float
    planned_border_violation_ratio: float
    planned_min_border_distance_m: float
    max_lateral_accel_mps2: float
    max_lateral_jerk_0p5s_mps3: float
    comfort_violation_ratio: float
    replans: int
    planner_fallbacks: int
    avg_drift_m: float = math.nan  # [m] along the road, same sample from the curve entry

    def as_dict(self) -> dict[str, Any]:
        """The scores by name."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Column:
    """One figure of a table: the :class:`ModelScore` field it shows, the column's name in
    the CSV files (after ``{model}_``), its label with the unit, and the display scale."""

    key: str
    name: str
    label: str
    scale: float = 1.0

    def value(self, score: ModelScore) -> float:
        """The figure in its display unit."""
        v = float(getattr(score, self.key))
        return v if self.scale == 1.0 else self.scale * v


def _col(key: str, label: str, pct: bool = False, name: str | None = None) -> Column:
    stem = name or (key.replace("_ratio", "_pct") if pct else key)
    return Column(key, stem, label, 100.0 if pct else 1.0)


def _run_col(key: str) -> Column:
    """A run metric's column: its label and unit from the catalog, a ratio in percent."""
    m = BY_KEY[key]
    return _col(key, m.heading, pct=m.ratio)


BORDER_VIOLATION = _run_col("border_violation_ratio")
MIN_BORDER = _run_col("min_border_distance_m")
LATERAL_ONLY_VIOLATION = _run_col("lateral_only_violation_ratio")
LATERAL_ONLY_MIN = _run_col("lateral_only_min_border_distance_m")
AVG_DISTANCE = _col("avg_distance_m", "avg distance, station-aligned [m]")
AVG_DISTANCE_INDEX = _col(
    "avg_distance_index_m", "avg distance, same sample from each curve's entry (the authors') [m]"
)
AVG_DRIFT = _col("avg_drift_m", "along-road drift at that sample [m]")
MAX_DISTANCE = _col("max_distance_m", "max distance, planned [m]")
AVG_DRIVEN = _col("avg_driven_distance_m", "avg distance, driven [m]")
MAX_DRIVEN = _col("max_driven_distance_m", "max distance, driven [m]")
SIDE = _col("side_correctness", "side correctness [%]", pct=True, name="side_correctness_pct")
PLANNED_VIOLATION = _run_col("planned_border_violation_ratio")
PLANNED_MIN = _run_col("planned_min_border_distance_m")
MAX_ACCEL = _run_col("max_lateral_accel_mps2")
MAX_JERK = _run_col("max_lateral_jerk_0p5s_mps3")
COMFORT = _run_col("comfort_violation_ratio")

#: the paper's Tables 1-3 as CSV columns (and the report's tables)
TABLES: dict[str, tuple[Column, ...]] = {
    "table1": (BORDER_VIOLATION, MIN_BORDER, LATERAL_ONLY_VIOLATION, LATERAL_ONLY_MIN),
    "table2": (AVG_DISTANCE, MAX_DISTANCE, AVG_DRIVEN, MAX_DRIVEN, SIDE),
    "table3": (PLANNED_VIOLATION, PLANNED_MIN, MAX_ACCEL, MAX_JERK, COMFORT),
}
#: the paper's own figures beside a table (its drivers of the same number)
PAPER_COLUMNS: dict[str, tuple[Column, ...]] = {
    "table1": (BORDER_VIOLATION, MIN_BORDER),
    "table2": (AVG_DISTANCE, SIDE),
}
#: the scores in ``summary.json``
SUMMARY: tuple[str, ...] = (
    "avg_distance_m",
    "avg_distance_index_m",
    "avg_drift_m",
    "max_distance_m",
    "side_correctness",
    "border_violation_ratio",
    "min_border_distance_m",
    "planned_border_violation_ratio",
    "planned_min_border_distance_m",
    "max_lateral_accel_mps2",
    "max_lateral_jerk_0p5s_mps3",
    "comfort_violation_ratio",
)
#: the report's first table (population means)
COMPACT = (AVG_DISTANCE, AVG_DISTANCE_INDEX, AVG_DRIFT, SIDE, BORDER_VIOLATION, MIN_BORDER,
           PLANNED_MIN, MAX_ACCEL)  # fmt: skip
#: the table ``ldmsim evaluate`` prints, with each column's width and format
PRINTED: tuple[tuple[Column, str, int, str], ...] = (
    (BORDER_VIOLATION, "viol. %", 8, ".3f"),
    (MIN_BORDER, "min border m", 13, ".3f"),
    (AVG_DISTANCE, "avg dist m", 11, ".4f"),
    (SIDE, "side corr. %", 13, ".1f"),
    (MAX_ACCEL, "max a_y m/s²", 13, ".2f"),
    (COMFORT, "R79 viol. %", 12, ".2f"),
)


def models_of(results: list[dict[str, Any]]) -> list[str]:
    """The models every driver of ``results`` has, in table order."""
    return [m for m in MODEL_ORDER if all(m in r["models"] for r in results)]


def paper_value(driver_number: int, column: Column) -> float | None:
    """The paper's figure of its driver ``driver_number`` (1-based) in the display unit."""
    row = PAPER.get(driver_number)
    return None if row is None else row[PAPER_INDEX[column.key]]


def table(
    results: list[dict[str, Any]], name: str, paper: bool = True
) -> tuple[list[str], list[list[Any]]]:
    """One of :data:`TABLES`: the header and a row per driver and their mean (``paper``:
    the paper's own figures beside, ``""`` where it has none)."""
    models = models_of(results)
    cols = TABLES[name]
    extra = PAPER_COLUMNS.get(name, ()) if paper else ()
    header = ["driver", *(f"{m}_{c.name}" for m in models for c in cols)]
    header += [f"paper_{c.name}" for c in extra]
    rows: list[list[Any]] = []
    for i, r in enumerate(results, start=1):
        row: list[Any] = [r["driver"]]
        row += [c.value(r["models"][m]) for m in models for c in cols]
        for c in extra:
            v = paper_value(i, c)
            row.append("" if v is None else v)
        rows.append(row)
    columns = list(zip(*rows, strict=True))[1:]
    mean: list[Any] = ["mean"]
    for col in columns:
        seen = [v for v in col if v != ""]
        mean.append(float(np.mean(seen)) if seen else "")
    rows.append(mean)
    return header, rows


def means(results: list[dict[str, Any]], model: str, columns: tuple[Column, ...]) -> (
    dict[str, float] | None
):  # fmt: skip
    """The mean over the drivers of each column (display unit) for ``model``; None if no
    driver has it."""
    scores = [r["models"][model] for r in results if model in r["models"]]
    if not scores:
        return None
    return {c.key: float(np.mean([c.value(s) for s in scores])) for c in columns}


def paper_means(n_drivers: int | None = None) -> dict[str, float]:
    """The paper's figures averaged over its drivers 1 .. ``n_drivers`` (all: None)."""
    rows = [v for k, v in PAPER.items() if n_drivers is None or k <= n_drivers]
    return {key: float(np.mean([r[i] for r in rows])) for key, i in PAPER_INDEX.items()}

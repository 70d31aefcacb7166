"""The metric catalog holds every number a run reports, and every surface selects from it."""

from __future__ import annotations

import pytest

from sim.config import scenario as scenario_io
from sim.config.catalog import (
    BY_KEY,
    CATALOG,
    CURVE_KEYS,
    KINDS,
    RECORDS,
    metric,
    unknown_metric,
)
from sim.run.runner import run_scenario
from tests.conftest import ROOT

SMOKE = ROOT / "scenarios" / "smoke"


@pytest.fixture(scope="module")
def ldm_metrics() -> dict[str, object]:
    """The LDM (its planner counters) on the smoke S-curve."""
    return run_scenario(scenario_io.load(SMOKE / "s_curve_ldm_pure_pursuit.toml")).metrics


def test_entries_are_well_formed() -> None:
    assert len(BY_KEY) == len(CATALOG), "a key is defined twice"
    for m in CATALOG:
        assert m.kind in KINDS, m.key
        assert m.label and m.label == m.label.strip(), m.key
        assert m.unit in ("m", "m/s²", "m/s³", "rad/s", "s", "-", "count"), m.key
        assert len(m.short) <= 14, m.key
        assert m.format(0.25) and m.format(None) == "n/a"
        assert not m.ratio or m.unit == "-", f"{m.key}: a ratio has no unit"
        assert m.key.endswith("_ratio") == m.ratio, f"{m.key}: ratios are named *_ratio"


def test_a_run_reports_exactly_the_catalogs_keys(ldm_metrics: dict[str, object]) -> None:
    """Every key of a run's metrics is in the catalog (or is one of its records), every
    metric the catalog does not call optional is there, and each curve has exactly the
    catalog's curve figures."""
    numbers = set(ldm_metrics) - set(RECORDS)
    assert numbers <= set(BY_KEY), f"not in the catalog: {sorted(numbers - set(BY_KEY))}"
    required = {m.key for m in CATALOG if not m.optional}
    assert required <= numbers, f"not reported: {sorted(required - numbers)}"
    curves = ldm_metrics["curves"]
    assert isinstance(curves, list) and curves
    for c in curves:
        assert set(c) - {"number", "name", "s_start", "s_end"} == set(CURVE_KEYS)
    # the LDM's own counters are optional metrics of the catalog
    assert {"planner_accel_limited", "planner_short_preview"} <= numbers


def test_every_metric_is_a_search_objective_and_a_curve_figure_by_number() -> None:
    from sim.batch.search import unknown_metric as search_unknown

    for m in CATALOG:
        assert search_unknown(m.key) is None
        assert metric(m.key) is m
    for key in CURVE_KEYS:
        assert unknown_metric(f"curves.3.{key}") is None
    assert "did you mean 'min_border_distance_m'" in str(unknown_metric("min_border_distanse_m"))
    assert "a curve has no metric 'end_time_s'" in str(unknown_metric("curves.1.end_time_s"))
    with pytest.raises(KeyError, match=r"not a numeric key of metrics\.json"):
        metric("nope")


def test_the_printed_summary_and_the_study_take_their_labels_from_the_catalog() -> None:
    from sim.run.runner import SUMMARY_COLUMNS
    from sim.study.scores import TABLES

    assert [m.short for m in SUMMARY_COLUMNS][:2] == ["viol. [%]", "plan viol.[%]"]
    for columns in TABLES.values():
        for c in columns:
            if c.key in BY_KEY:
                assert c.label == BY_KEY[c.key].heading
                assert c.scale == (100.0 if BY_KEY[c.key].ratio else 1.0)

"""[expect] bounds (sim/config/bounds.py): parsing, comparisons and metric lookup."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.config.bounds import Bound, metric_value, parse_bounds


def test_parsing_known_answers() -> None:
    b = parse_bounds({"a": 0, "b": "<= 0.05", "c": ">=-1e3", "curves.2.x": " > 0.5 "})
    assert b == [Bound("a", "==", 0.0), Bound("b", "<=", 0.05), Bound("c", ">=", -1000.0),
                 Bound("curves.2.x", ">", 0.5)]  # fmt: skip
    assert Bound("a", "==", 0.1).holds(0.1 + 1e-13) and not Bound("a", "==", 0.1).holds(0.1001)
    assert Bound("b", "<", 1.0).holds(0.999) and not Bound("b", "<", 1.0).holds(1.0)


@pytest.mark.parametrize("spec", [True, "about 3", "<= x", "=> 1", ""])
def test_malformed_bounds_name_their_key(spec: object) -> None:
    with pytest.raises(ValueError, match="'key'"):
        parse_bounds({"key": spec})  # type: ignore[dict-item]


@given(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6))
def test_each_operator_is_its_comparison(x: float, v: float) -> None:
    assert Bound("k", "<=", v).holds(x) == (x <= v)
    assert Bound("k", ">", v).holds(x) == (x > v)


def test_metric_lookup_by_key_and_by_curve() -> None:
    metrics = {"rms": 0.1, "curves": [{"number": 2, "min_border_distance_m": 0.4}]}
    assert metric_value(metrics, "rms") == 0.1
    assert metric_value(metrics, "curves.2.min_border_distance_m") == 0.4
    with pytest.raises(KeyError, match="no curve 3"):
        metric_value(metrics, "curves.3.min_border_distance_m")
    with pytest.raises(KeyError, match="no metric 'nope'"):
        metric_value(metrics, "nope")


def test_keys_that_name_no_number_say_why() -> None:
    metrics = {"name": "x", "end_curve": None, "curves": [{"number": 2, "steps": 10}]}
    for key, why in (
        ("curves.2", "names no metric"),
        ("curves", "names no metric"),
        ("curves.2.nope", "curve 2 has no metric 'nope'"),
        ("name", r"is not a number \(it is str\)"),
        ("end_curve", r"is not a number \(it is none\)"),
    ):
        with pytest.raises(KeyError, match=why):
            metric_value(metrics, key)
    assert metric_value(metrics, "curves.2.steps") == 10.0

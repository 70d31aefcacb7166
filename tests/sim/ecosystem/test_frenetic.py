"""Frenetic's own search (freneticlib 1.0, a development dependency) with ldmsim as its
executor (sim/ecosystem/sbft/frenetic.py, examples/frenetic_ldmsim.py)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]


def _example() -> object:
    spec = importlib.util.spec_from_file_location("frenetic_ldmsim", ROOT / "examples" /
                                                  "frenetic_ldmsim.py")  # fmt: skip
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["frenetic_ldmsim"] = module
    spec.loader.exec_module(module)
    return module


def test_frenetics_search_runs_against_ldmsim_and_repeats_with_its_seed(tmp_path: Path) -> None:
    """At least 50 simulations: a kappa representation, the distance from the lane centre
    maximised, the mutation phase after the random one; the same seed, the same history."""
    example = _example()
    one = example.search(20, 55, seed=3)  # type: ignore[attr-defined]
    assert one.executor.executed >= 50
    history = one.core.history
    valid = history[history["outcome"] != "INVALID"]
    assert len(valid) >= 50 and set(valid["outcome"]) <= {"PASS", "FAIL", "ERROR"}
    d = valid["distance_from_center"].to_numpy(dtype=float)
    assert np.all(np.isfinite(d)) and np.all(d >= 0.0) and np.all(d < 8.0)
    assert (valid["method"] != "random").any()  # the mutation phase ran
    again = example.search(20, 55, seed=3)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(
        again.core.history["distance_from_center"].to_numpy(dtype=float),
        history["distance_from_center"].to_numpy(dtype=float),
    )


def test_a_car_too_fast_for_frenetics_curves_fails_them(tmp_path: Path) -> None:
    """A system under test that keeps 120 km/h into a 67 m curve (no curve speed): the
    oracle fails the road, the value says how far the car went from its lane, and an
    objective on a feature ldmsim does not record is said."""
    fast = tmp_path / "fast.toml"
    fast.write_text(
        'name = "fast"\n[route]\nmap = "x.net.xml"\n[planner]\nkind = "midlane"\n'
        '[controller]\nkind = "pure_pursuit"\n[vehicle]\nmodel = "dynamic"\n'
    )
    from freneticlib.core.objective import MaxObjective
    from freneticlib.representations.kappa_representation import FixStepKappaRepresentation
    from freneticlib.utils.random import reset_rng

    from sim.ecosystem.sbft.frenetic import LdmsimExecutor

    reset_rng(5)
    rep = FixStepKappaRepresentation(length=20, step=10.0, global_bound=0.02, local_bound=0.01)
    objective = MaxObjective(feature="distance_from_center", per_simulation_aggregator="max")
    ex = LdmsimExecutor(representation=rep, objective=objective, scenario=fast,
                        speed_limit=120.0)  # fmt: skip
    # a left curve of 67 m and a right one (12 steps of 10 m): valid, and 33 m/s into it
    result = ex.execute_test({"test": [0.015] * 6 + [-0.015] * 6, "method": "fixed"})
    assert result["outcome"] == "FAIL", result
    assert result["distance_from_center"] > 1.0
    assert result["ldmsim_end_reason"] in ("left_lane", "left_road", "beyond_grip")
    with pytest.raises(KeyError, match="not in ldmsim's records"):
        bad = LdmsimExecutor(representation=rep, objective=MaxObjective(
            feature="nope", per_simulation_aggregator="max"))  # fmt: skip
        bad.execute_test({"test": [0.0] * 10, "method": "fixed"})

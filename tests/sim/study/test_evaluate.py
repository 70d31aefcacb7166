"""The evaluation runs its models through the one run path."""

from __future__ import annotations

import numpy as np

from sim.config import scenario as scenario_io
from sim.run.result import SERIES
from sim.run.runner import run_scenario
from sim.study.evaluate import model_scenario
from tests.conftest import ROOT, S_CURVE_NET


def test_the_evaluations_midlane_baseline_is_ldmsim_runs() -> None:
    ours = run_scenario(model_scenario(str(S_CURVE_NET), "midlane", None, None)).result
    shipped = scenario_io.load(ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml")
    theirs = run_scenario(shipped).result
    for name in SERIES:
        np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name))
    # a replan every 30 cycles, as the LDM it is compared with
    assert int(ours.replanned.sum()) == (ours.t.size + 29) // 30

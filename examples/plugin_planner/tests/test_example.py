"""The example plugins on their own (pure functions, no ldmsim run) and in ldmsim's loop."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE))

from ldmsim_example_plugins.controllers import LateralP  # noqa: E402
from ldmsim_example_plugins.planners import PreviewQuintic, lateral_quintic  # noqa: E402


def test_the_lateral_quintic_meets_its_end_conditions() -> None:
    x = np.linspace(0.0, 60.0, 6001)
    q = lateral_quintic(0.3, 0.01, -0.2, 50.0, x)
    dq, d2q = np.gradient(q, x), np.gradient(np.gradient(q, x), x)
    assert q[0] == pytest.approx(0.3) and dq[1] == pytest.approx(0.01, abs=1e-4)
    assert abs(d2q[5]) < 1e-4
    end = int(np.searchsorted(x, 50.0))
    assert q[end] == pytest.approx(-0.2, abs=1e-9) and abs(dq[end]) < 1e-4
    assert np.all(q[x >= 50.0] == pytest.approx(-0.2))


def test_options_are_validated_and_the_controller_steers_onto_a_line() -> None:
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        PreviewQuintic.Options(preview_time=-1.0)
    from planner.types import PlannedPath, VehicleState

    x = np.arange(0.0, 200.0, 1.0)
    z = np.zeros_like(x)
    c = LateralP(k_lateral=0.05, k_heading=0.8)
    # 0.4 m right of a straight, heading along it: steer left, k_lateral * 0.4
    steer = c.steer(
        VehicleState(50.0, -0.4, 0.0, 20.0, 0.0), PlannedPath.from_points(x, z, z, z), True
    )
    assert steer == pytest.approx(0.05 * 0.4, rel=1e-9)
    assert math.isfinite(steer)


def test_the_example_scenario_passes_its_gate(monkeypatch: pytest.MonkeyPatch) -> None:
    """Through ldmsim, by entry (the package need not be installed for kind = 'python')."""
    from sim.config import scenario as scenario_io
    from sim.run.runner import run_scenario

    text = (HERE / "scenario.toml").read_text()
    text = text.replace(
        'kind = "preview_quintic"',
        'kind = "python"\nentry = "ldmsim_example_plugins.planners:PreviewQuintic"',
    )
    text = text.replace(
        'kind = "p_lateral"',
        'kind = "python"\nentry = "ldmsim_example_plugins.controllers:LateralP"',
    )
    sc = scenario_io.from_dict(__import__("tomllib").loads(text), HERE / "scenario.toml")
    m = run_scenario(sc).metrics
    assert m["border_violation_ratio"] == 0.0 and m["min_border_distance_m"] >= 0.3
    assert m["max_lateral_accel_mps2"] <= 3.0

"""The planners' parameter sets, their defaults and errors (planner/params.py,
planner/defaults.py, planner/errors.py)."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from planner import defaults
from planner.errors import CalibrationError, PlannerConfigError, PlannerError
from planner.params import LDMParams, MidlaneParams


def test_the_parameter_classes_take_their_defaults_from_one_place() -> None:
    assert LDMParams().node_distances == defaults.NODE_DISTANCES == (10.0, 39.0, 137.0)
    assert LDMParams().period == MidlaneParams().period == defaults.PERIOD == 30
    # 30 cycles at 20 Hz: the paper's 1.5 s retrigger
    assert pytest.approx(1.5) == defaults.PERIOD * 0.05


def test_parameter_sets_are_frozen_strict_and_finite() -> None:
    p = LDMParams()
    with pytest.raises(ValidationError):
        p.period = 10  # type: ignore[misc]
    with pytest.raises(ValidationError, match="Extra inputs"):
        LDMParams(periode=10)  # type: ignore[call-arg]
    with pytest.raises(ValidationError):
        LDMParams(offset_limit=float("nan"))
    with pytest.raises(ValidationError):
        MidlaneParams(period=0)


def test_planner_errors_are_value_errors_the_command_line_reports() -> None:
    assert issubclass(PlannerConfigError, PlannerError)
    assert issubclass(CalibrationError, PlannerError)
    assert issubclass(PlannerError, ValueError)
    from sim.cli import USER_ERRORS

    assert PlannerError in USER_ERRORS  # exit 2, one line, not a traceback

"""Errors of the planners and their calibration: light, so a command line can catch them
without importing the planners."""

from __future__ import annotations


class PlannerError(ValueError):
    """Inputs a planner or a fit cannot work with; the message says which and why."""


class PlannerConfigError(PlannerError):
    """Parameters of a planner that cannot work; the message says which and why."""


class CalibrationError(PlannerError):
    """The data cannot determine the model; the message says why."""


class JitModeError(PlannerError):
    """``LDMSIM_JIT`` names no tier of the kernels (:mod:`planner.jit`)."""

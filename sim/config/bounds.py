"""Metric bounds of a scenario's ``[expect]`` table (the CI gates of :mod:`sim.batch.check`).

::

    [expect]
    border_violation_ratio = 0          # a number: equal (to 1e-12)
    rms_tracking_error_m = "<= 0.05"    # a string: <=, <, >=, >, == and a number
    "curves.2.min_border_distance_m" = ">= 0.5"   # a curve's metric, by curve number
"""

from __future__ import annotations

import operator
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

OPS: dict[str, Callable[[float, float], bool]] = {
    "<=": operator.le,
    "<": operator.lt,
    ">=": operator.ge,
    ">": operator.gt,
    "==": lambda a, b: abs(a - b) <= 1e-12,
}


@dataclass(frozen=True)
class Bound:
    """One metric bound."""

    key: str
    op: str
    value: float

    def holds(self, x: float) -> bool:
        """Whether a metric value satisfies the bound."""
        return OPS[self.op](x, self.value)


def parse_bounds(expect: dict[str, float | str]) -> list[Bound]:
    """Bounds from an ``[expect]`` table; a malformed bound raises ``ValueError``."""
    out = []
    for key, spec in expect.items():
        if isinstance(spec, bool):
            raise ValueError(f"'{key}' = {spec!r}: a bound is a number or an 'OP number' string")
        if isinstance(spec, (int, float)):
            out.append(Bound(key, "==", float(spec)))
            continue
        text = str(spec).strip()
        for op in ("<=", ">=", "==", "<", ">"):
            if text.startswith(op):
                try:
                    out.append(Bound(key, op, float(text[len(op) :])))
                except ValueError:
                    raise ValueError(f"'{key}' = {spec!r}: not a number after {op}") from None
                break
        else:
            raise ValueError(f"'{key}' = {spec!r}: use one of {list(OPS)} and a number")
    return out


def metric_value(metrics: dict[str, Any], key: str) -> float:
    """A metric by key; ``curves.N.name`` picks curve N's value. A key that names no
    number of the run raises ``KeyError`` saying why (the check reports it as a failed
    bound, naming the key)."""
    if key == "curves" or key.startswith("curves."):
        parts = key.split(".", 2)
        if len(parts) < 3 or not parts[2]:
            raise KeyError(f"'{key}' names no metric: write curves.<number>.<metric>")
        _, number, name = parts
        for c in metrics.get("curves") or []:
            if str(c.get("number")) == number:
                if name not in c:
                    raise KeyError(_absent(metrics, key, f"curve {number} has no metric '{name}'"))
                return _number(c[name], key)
        raise KeyError(f"the run has no curve {number}")
    if key not in metrics:
        raise KeyError(_absent(metrics, key, f"no metric '{key}'"))
    return _number(metrics[key], key)


def _absent(metrics: dict[str, Any], key: str, otherwise: str) -> str:
    """Why a run has no ``key``: it could not be computed (the run's ``unmeasured`` says
    why), it does not apply to this run (a catalog metric), or there is no such metric."""
    from sim.config.catalog import unknown_metric

    why = (metrics.get("unmeasured") or {}).get(key)
    if why:
        return f"'{key}' was not measured in this run: {why}"
    if unknown_metric(key) is None:
        return f"'{key}' does not apply to this run (it is not measured: none)"
    return otherwise


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "none" if value is None else type(value).__name__
        raise KeyError(f"'{key}' is not a number (it is {kind}): a bound needs a numeric metric")
    return float(value)

"""CI smoke gates: scenario files with an ``[expect]`` table of metric bounds.

::

    [expect]
    border_violation_ratio = 0          # a number: equal (to 1e-12)
    rms_tracking_error_m = "<= 0.05"    # a string: <=, <, >=, >, == and a number
    "curves.2.min_border_distance_m" = ">= 0.5"   # a curve's metric, by curve number

``ldmsim check scenarios/smoke/`` runs every scenario of a folder, prints each metric
against its bound and exits non-zero naming what broke; a scenario that raises is
reported and the others still run.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable
from pathlib import Path

from sim.config.bounds import metric_value, parse_bounds


def check_folder(folder: str | Path, out: Callable[[str], None] = print) -> list[str]:
    """Run the scenarios of a folder against their bounds; returns the failures."""
    from sim.config import scenario as scenario_io
    from sim.run.runner import run_scenario

    files = sorted(Path(folder).glob("*.toml"))
    if not files:
        return [f"{folder}: no scenario files"]
    failures: list[str] = []
    for f in files:
        try:
            sc = scenario_io.load(f)
            bounds = parse_bounds(sc.expect)
            if not bounds:
                out(f"{f.name}: no [expect] bounds; run only")
            metrics = run_scenario(sc).metrics
        except Exception as exc:  # a broken scenario is reported, the batch goes on
            msg = f"{f.name}: raised {type(exc).__name__}: {exc}"
            failures.append(msg)
            out(msg)
            out("".join(traceback.format_exception_only(exc)).rstrip())
            continue
        for b in bounds:
            try:
                v = metric_value(metrics, b.key)
            except KeyError as exc:
                failures.append(f"{f.name}: {exc}")
                out(f"{f.name}: {b.key}: {exc}  FAIL")
                continue
            ok = b.holds(v)
            out(f"{f.name}: {b.key} = {v:.6g} {b.op} {b.value:g}  {'ok' if ok else 'FAIL'}")
            if not ok:
                failures.append(f"{f.name}: {b.key} = {v:.6g} breaks {b.op} {b.value:g}")
    return failures

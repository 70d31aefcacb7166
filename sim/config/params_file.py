"""Driver-model parameter files (``params.toml``), as written by ``ldmsim calibrate``.

::

    [ldm]
    node_distances = [10.0, 39.0, 137.0]   # [m]
    curvature_unit = "1/m"                 # P in metres per (1/m)
    P = [[...], [...], [...]]              # rows: nodes
    r2 = [...]                             # fit quality, per node (information only)
    residual_std = [...]                   # [m]
    samples = 123

    [eldm]
    node_distances = [...]
    curvature_unit = "1/m"
    P_left = [[...]]
    P_right = [[...]]
    straight = [...]                       # [m]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from planner.calibration import ELDMFit, FitQuality, LDMFit
from planner.params import MAX_NODE, check_node_distances
from sim.config.errors import ParamsError
from sim.config.tomlio import dumps_toml, read_toml
from sim.config.validate import FileModel, validate


def _quality(q: FitQuality) -> dict[str, Any]:
    return {
        "r2": np.nan_to_num(q.r2).tolist(),
        "residual_std": np.asarray(q.residual_std, dtype=float).tolist(),
        "std_error": np.asarray(q.std_error, dtype=float).tolist(),
        "condition": float(q.condition),
        "samples": int(q.samples),
    }


QUALITY_NOTE = (
    "r2, residual_std [m] per node; std_error: of the coefficients, in P's layout;\n"
    "condition: of the curvature inputs scaled to unit RMS; samples: planning cycles fitted."
)


def dumps(
    nodes: tuple[float, ...], ldm: LDMFit | None, eldm: ELDMFit | None, header: str = ""
) -> str:
    """The parameter file's text."""
    data: dict[str, Any] = {}
    node_list = [float(v) for v in nodes]
    if ldm is not None:
        data["ldm"] = {
            "node_distances": node_list,
            "curvature_unit": "1/m",
            "P": np.asarray(ldm.P, dtype=float).tolist(),
            **_quality(ldm.quality),
        }
    if eldm is not None:
        data["eldm"] = {
            "node_distances": node_list,
            "curvature_unit": "1/m",
            "P_left": np.asarray(eldm.P_left, dtype=float).tolist(),
            "P_right": np.asarray(eldm.P_right, dtype=float).tolist(),
            "straight": np.asarray(eldm.straight, dtype=float).tolist(),
            **_quality(eldm.quality),
        }
    return dumps_toml(data, f"{header}\n{QUALITY_NOTE}" if header else QUALITY_NOTE)


class _Table(FileModel):
    """The keys of a model's table (their values are checked by :func:`load`)."""

    node_distances: Any = Field(None, description="the node distances, [m]")
    curvature_unit: Any = None
    r2: Any = None  # the fit's quality: information only
    residual_std: Any = None
    std_error: Any = None
    condition: Any = None
    samples: Any = None


class LDMTable(_Table):
    """``[ldm]``: one gain matrix."""

    P: Any = None


class ELDMTable(_Table):
    """``[eldm]``: a matrix per curve direction and the straight-road offsets."""

    P_left: Any = None
    P_right: Any = None
    straight: Any = None


class ParamsFile(FileModel):
    """A parameter file: ``[ldm]``, ``[eldm]`` or both."""

    ldm: LDMTable | None = None
    eldm: ELDMTable | None = None


def load(path: str | Path, model: str) -> dict[str, Any]:
    """The ``[ldm]`` or ``[eldm]`` table of a parameter file."""
    p = Path(path)
    data = read_toml(p, ParamsError, "parameter file not found")
    if model in data and isinstance(data[model], dict):
        validate(ParamsFile, data, p, ParamsError)  # no key it does not know
    if model not in data:
        raise ParamsError(f"{p}: has no [{model}] table (it has {sorted(data)})")
    if not isinstance(data[model], dict):
        raise ParamsError(f"{p}: [{model}] must be a table")
    table = dict(data[model])
    need = {"ldm": ("node_distances", "P"), "eldm": ("node_distances", "P_left", "P_right")}
    for key in need[model]:
        if key not in table:
            raise ParamsError(f"{p}: [{model}] needs the key '{key}'")
    nodes = _numbers(p, f"[{model}] node_distances", table["node_distances"], lo=0.0, hi=MAX_NODE)
    try:
        check_node_distances(nodes)
    except ValueError as exc:
        raise ParamsError(f"{p}: [{model}] node_distances = {nodes}: {exc}") from None
    unit = table.get("curvature_unit", "1/m")
    if unit not in ("1/m", "1e-3/m"):
        raise ParamsError(f"{p}: [{model}] curvature_unit = {unit!r}; allowed: '1/m', '1e-3/m'")
    limit = 1e5 * (1e-3 if unit == "1e-3/m" else 1.0)
    n = len(nodes)
    for key in ("P", "P_left", "P_right"):
        if key not in table:
            continue
        rows = table[key]
        if (
            not isinstance(rows, list)
            or len(rows) != n
            or any(not isinstance(r, list) or len(r) != n for r in rows)
        ):
            raise ParamsError(
                f"{p}: [{model}] {key} must be {n} x {n} (a row and a column per node)"
            )
        for i, row in enumerate(rows):
            _numbers(p, f"[{model}] {key} row {i + 1}", row, lo=-limit, hi=limit)
    if "straight" in table:
        s = _numbers(p, f"[{model}] straight", table["straight"], lo=-3.0, hi=3.0)
        if len(s) != n:
            raise ParamsError(f"{p}: [{model}] straight must have {n} values")
    return table


def _numbers(p: Path, key: str, values: Any, lo: float, hi: float) -> list[float]:
    """A list of finite numbers in ``[lo, hi]``, or an error naming the file and key."""
    if not isinstance(values, list) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
    ):
        raise ParamsError(f"{p}: {key} must be a list of numbers, got {values!r}"[:300])
    bad = [v for v in values if not (lo <= v <= hi)]  # NaN fails both comparisons
    if bad:
        raise ParamsError(f"{p}: {key} has {bad[0]!r}; allowed range [{lo:g}, {hi:g}]")
    return [float(v) for v in values]

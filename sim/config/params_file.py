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

from planner.calibration import ELDMFit, FitQuality, LDMFit
from sim.config.errors import ParamsError
from sim.config.tomlio import read_toml


def _rows(m: np.ndarray) -> str:
    return "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in r) + "]" for r in m) + "]"


def _vec(v: np.ndarray) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def _quality(q: FitQuality) -> list[str]:
    return [
        f"r2 = {_vec(np.nan_to_num(q.r2))}",
        f"residual_std = {_vec(q.residual_std)}",
        f"samples = {q.samples}",
    ]


def dumps(
    nodes: tuple[float, ...], ldm: LDMFit | None, eldm: ELDMFit | None, header: str = ""
) -> str:
    """The parameter file's text."""
    out = [f"# {ln}" for ln in header.splitlines()]
    if ldm is not None:
        out += [
            "[ldm]",
            f"node_distances = {_vec(np.array(nodes))}",
            'curvature_unit = "1/m"',
            f"P = {_rows(ldm.P)}",
            *_quality(ldm.quality),
            "",
        ]
    if eldm is not None:
        out += [
            "[eldm]",
            f"node_distances = {_vec(np.array(nodes))}",
            'curvature_unit = "1/m"',
            f"P_left = {_rows(eldm.P_left)}",
            f"P_right = {_rows(eldm.P_right)}",
            f"straight = {_vec(eldm.straight)}",
            *_quality(eldm.quality),
            "",
        ]
    return "\n".join(out)


def load(path: str | Path, model: str) -> dict[str, Any]:
    """The ``[ldm]`` or ``[eldm]`` table of a parameter file."""
    p = Path(path)
    data = read_toml(p, ParamsError, "parameter file not found")
    if model not in data:
        raise ParamsError(f"{p}: has no [{model}] table (it has {sorted(data)})")
    table = dict(data[model])
    need = {"ldm": ("node_distances", "P"), "eldm": ("node_distances", "P_left", "P_right")}
    for key in need[model]:
        if key not in table:
            raise ParamsError(f"{p}: [{model}] needs the key '{key}'")
    return table

"""Where the shipped maps and scenarios are: a checkout, an installed copy, or a setting.

``LDMSIM_DATA`` (a folder holding ``maps/`` and ``scenarios/``) wins; else the source
checkout this package runs from; else the copy installed with the package
(``pip install .`` puts both folders into the ``ldmsim_data`` package).
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path


def data_root() -> Path:
    """The folder that holds ``maps/`` and ``scenarios/``."""
    env = os.environ.get("LDMSIM_DATA")
    if env:
        return Path(env)
    checkout = Path(__file__).resolve().parents[2]
    if (checkout / "maps").is_dir() and (checkout / "scenarios").is_dir():
        return checkout
    spec = importlib.util.find_spec("ldmsim_data.maps")
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations))).parent
    return checkout


def shipped_map(name: str) -> Path:
    """The net of a shipped map, e.g. ``shipped_map("m62")``."""
    return data_root() / "maps" / name / f"{name}.net.xml"

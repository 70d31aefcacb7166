"""The planners' defaults, in a module without dependencies: the parameter classes
(:mod:`planner.params`) are defined with them, and the command line shows them in its help
without importing pydantic (``ldmsim --help`` stays fast)."""

from __future__ import annotations

import os
from pathlib import Path

NODE_DISTANCES = (10.0, 39.0, 137.0)  # [m] the paper's node distances, Eq. 8
PERIOD = 30  # [cycles] between replans: 1.5 s at 20 Hz, the paper's retrigger
#: [m] where the node-distance optimisation (the paper's ref. [25]) starts
OPTIMIZE_INITIAL = (50.0, 100.0, 150.0)
OPTIMIZE_WINDOW = 400  # [samples] of a drive per window of the node optimisation (8 s)
OPTIMIZE_STEP = 400  # [samples] between its windows


def cache_root() -> Path:
    """Where ldmsim keeps what it can make again (roads, compiled kernels, LQR designs):
    ``$LDMSIM_CACHE``, or ``~/.cache/ldmsim``."""
    return Path(os.environ.get("LDMSIM_CACHE") or Path.home() / ".cache" / "ldmsim")

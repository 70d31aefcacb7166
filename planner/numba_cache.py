"""Where numba keeps ldmsim's compiled kernels: a folder keyed by the source of every
module a kernel is compiled from, so a cached kernel can never be stale.

numba's own cache is keyed by the file of the function it compiles: ``advance_held``
in ``sim/run/fast.py`` inlines the laws of ``controllers/laws.py``, the models of
``sim/world/vehicle.py`` and the steps of ``sim/run/step.py``, and an edit of those kept
the old kernel running until ``fast.py`` changed. Here the folder is
``<NUMBA_CACHE_DIR or $LDMSIM_CACHE/numba or ~/.cache/ldmsim/numba>/<hash>``, the hash
of the sources of ``planner``, ``controllers`` and ``sim``'s ``config``, ``world`` and
``run`` packages (every module a kernel reads a function or a constant from): an edit
of any of them is a new folder, compiled afresh. It is set by the first of ldmsim's
packages imported, before numba is (too late after: numba then keeps its own). A CI job
that caches this folder between runs (key: the hash, ``ldmsim compile`` prints it)
starts with its kernels compiled.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("planner", "controllers", "sim/config", "sim/world", "sim/run")


def source_hash() -> str:
    """The hash of every source a kernel is compiled from (16 hex digits)."""
    h = hashlib.sha256()
    for folder in SOURCES:
        for f in sorted((ROOT / folder).rglob("*.py")):
            h.update(str(f.relative_to(ROOT)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def kernel_folder() -> Path:
    """The folder of this source's compiled kernels."""
    base = os.environ.get("LDMSIM_NUMBA_BASE")  # set here: the user's own NUMBA_CACHE_DIR
    if base is None:
        base = os.environ.get("NUMBA_CACHE_DIR") or str(
            Path(os.environ.get("LDMSIM_CACHE", Path.home() / ".cache" / "ldmsim")) / "numba"
        )
    return Path(base) / source_hash()


def steer() -> None:
    """Point numba's cache at :func:`kernel_folder` (once, before numba is imported)."""
    if "numba" in sys.modules or "LDMSIM_NUMBA_BASE" in os.environ:
        return
    base = os.environ.get("NUMBA_CACHE_DIR") or str(
        Path(os.environ.get("LDMSIM_CACHE", Path.home() / ".cache" / "ldmsim")) / "numba"
    )
    os.environ["LDMSIM_NUMBA_BASE"] = base  # children (pools, forks) keep the same folder
    os.environ["NUMBA_CACHE_DIR"] = str(Path(base) / source_hash())

"""Where numba keeps ldmsim's compiled kernels: a folder keyed by the source of every
module a kernel is compiled from, so a cached kernel can never be stale.

numba's own cache is keyed by the file of the function it compiles: ``advance_held``
in ``sim/run/held.py`` inlines the laws of ``controllers/laws.py``, the models of
``sim/world/vehicle.py`` and the steps of ``sim/run/step.py``, and an edit of those kept
the old kernel running until its own file changed. Here the folder is
``<NUMBA_CACHE_DIR or $LDMSIM_CACHE/numba or ~/.cache/ldmsim/numba>/<hash>``, the hash
of the sources of ``planner``, ``controllers`` and ``sim``'s ``config``, ``world`` and
``run`` packages (every module a kernel reads a function or a constant from), numba's
version and the CPU: an edit of any of them, a numba upgrade or a cache restored on
another CPU is a new folder, compiled afresh. It is set when :mod:`planner.jit`, which
makes every kernel, is imported (in numba's config too, where numba was imported first). A CI job
that caches this folder between runs (key: the hash, ``ldmsim compile`` prints it)
starts with its kernels compiled.
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
from importlib.metadata import version
from pathlib import Path

from planner.defaults import cache_root

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("planner", "controllers", "sim/config", "sim/world", "sim/run")


@functools.cache
def source_hash() -> str:
    """The key of this source's kernels on this machine (16 hex digits): the hash of every
    source a kernel is compiled from, numba's version and the CPU numba compiles for (its
    name and features: a cache restored on another CPU is another folder). Once a process."""
    import llvmlite.binding as llvm  # type: ignore[import-untyped]

    h = hashlib.sha256()
    for folder in SOURCES:
        for f in sorted((ROOT / folder).rglob("*.py")):
            h.update(str(f.relative_to(ROOT)).encode())
            h.update(f.read_bytes())
    cpu = (version("numba"), llvm.get_host_cpu_name(), llvm.get_host_cpu_features().flatten())
    h.update(repr(cpu).encode())
    return h.hexdigest()[:16]


def _base() -> str:
    """The folder the kernel folders are kept in (a child process inherits it)."""
    return (
        os.environ.get("LDMSIM_NUMBA_BASE")
        or os.environ.get("NUMBA_CACHE_DIR")
        or str(cache_root() / "numba")
    )


def kernel_folder() -> Path:
    """The folder of this source's compiled kernels."""
    return Path(_base()) / source_hash()


def steer() -> None:
    """Point numba's cache at :func:`kernel_folder`: its base kept for child processes
    (``LDMSIM_NUMBA_BASE``), the key recomputed in each (a child may run other source);
    where numba is imported already, its config is set too (before ldmsim's kernels are
    defined, which read it)."""
    base = _base()
    os.environ["LDMSIM_NUMBA_BASE"] = base
    folder = str(Path(base) / source_hash())
    os.environ["NUMBA_CACHE_DIR"] = folder
    if "numba" in sys.modules:
        sys.modules["numba"].config.CACHE_DIR = folder

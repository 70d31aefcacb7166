"""Benchmarks (run as ``python -m bench.<name>``); each writes one JSON file."""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

# the benchmarks time compiled kernels (planner.jit's auto tier would interpret them on a
# machine that has not compiled them yet); bench.startup times the first runs themselves
os.environ.setdefault("LDMSIM_JIT", "compiled")


def machine() -> dict[str, Any]:
    """What ran the benchmark."""
    return {"python": platform.python_version(), "cpu_count": os.cpu_count()}


def write_json(path: str | Path, result: dict[str, Any]) -> None:
    """Write a benchmark's result and print it."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


def least(f: Callable[..., Any], repeat: int) -> tuple[float, Any]:
    """The least wall time [s] of ``repeat`` calls of ``f``, and the last call's value."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out

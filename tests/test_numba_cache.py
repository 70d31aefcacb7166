"""A compiled kernel can never be stale (planner/numba_cache.py): the fast path's kernels
in sim/run/held.py and sim/run/replans.py inline controllers/laws.py; an edit of the law
in a copy of the package is compiled afresh (numba's own cache, keyed by the kernel's
file alone, kept running the old kernel)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN = f"""
import json, sys
from sim.config import scenario
from sim.run.runner import run_scenario
sc = scenario.load({str(ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml")!r},
                   ["route.stop=900.0"])
m = run_scenario(sc).metrics
import os
from planner import jit
assert jit.tier() == "compiled"
print(json.dumps([m["max_tracking_error_m"], os.environ["NUMBA_CACHE_DIR"]]))
"""


def _run(src: Path, cache: Path) -> tuple[float, str]:
    import json

    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "LDMSIM_NUMBA_BASE", "PYTHONPATH")}  # fmt: skip
    # compiled: an interpreted run (planner.jit) would run the edit whatever the cache held
    env.update(PYTHONPATH=str(src), LDMSIM_CACHE=str(cache), LDMSIM_JIT="compiled")
    done = subprocess.run([sys.executable, "-c", RUN], cwd=src, env=env, capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    value, folder = json.loads(done.stdout.strip().splitlines()[-1])
    return float(value), str(folder)


@pytest.mark.slow
def test_an_edit_of_an_inlined_law_is_compiled_afresh(tmp_path: Path) -> None:
    src = tmp_path / "src"
    for package in ("planner", "controllers", "sim"):
        shutil.copytree(ROOT / package, src / package,
                        ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    cache = tmp_path / "cache"
    before, folder = _run(src, cache)
    again, same = _run(src, cache)  # warm: the same kernel from the same folder
    assert (again, same) == (before, folder)
    laws = src / "controllers" / "laws.py"
    text = laws.read_text()
    edited = text.replace(
        "    return math.atan(2.0 * wheelbase * math.sin(alpha) / ld), i",
        "    return 0.5 * math.atan(2.0 * wheelbase * math.sin(alpha) / ld), i",
    )
    assert edited != text, "pure pursuit's law moved: update the edit"
    laws.write_text(edited)
    after, other = _run(src, cache)
    assert other != folder  # a new key for the new source
    assert after != before  # the law that runs is the edited one
    assert Path(folder).parent == Path(other).parent == cache / "numba"

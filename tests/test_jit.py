"""The kernels' two tiers (planner/jit.py): interpreted and compiled give the same numbers
to the bit, on every shipped smoke scenario and every law on both models; the tier is
chosen as the docstring says; a first run on an empty kernel cache is interpreted while a
background process compiles, and ``ldmsim compile`` waits for it."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import jit
from planner.kernels import hypot, square
from sim.config import scenario as scenario_io
from sim.run.runner import run_scenario
from sim.run.warmup import compile_set

ROOT = Path(__file__).resolve().parents[1]
SMOKE = sorted((ROOT / "scenarios" / "smoke").glob("*.toml"))


def _in_tier(monkeypatch: pytest.MonkeyPatch, which: str, sc: Any) -> Any:
    monkeypatch.setenv("LDMSIM_JIT", which)
    run = run_scenario(sc)
    assert jit.tier() == which
    return run


def _arrays(result: Any) -> dict[str, np.ndarray]:
    return {k: v for k, v in vars(result).items() if isinstance(v, np.ndarray)}


@pytest.mark.parametrize(
    ("path", "sets"),
    [(f, s) for f, s in compile_set() if not f.stem.endswith("traffic")],
    ids=lambda v: v.stem if isinstance(v, Path) else "+".join(v) or "as shipped",
)
def test_both_tiers_give_the_same_run_to_the_bit(
    monkeypatch: pytest.MonkeyPatch, path: Path, sets: list[str]
) -> None:
    sc = scenario_io.load(path, sets)
    compiled = _in_tier(monkeypatch, "compiled", sc)
    interpreted = _in_tier(monkeypatch, "interpreted", sc)
    a, b = _arrays(compiled.result), _arrays(interpreted.result)
    assert a.keys() == b.keys() and len(a) > 10
    for name in a:
        assert a[name].shape == b[name].shape, name
        assert np.array_equal(a[name], b[name], equal_nan=True), name
    assert repr(compiled.metrics) == repr(interpreted.metrics)
    monkeypatch.delenv("LDMSIM_JIT")


@numba.njit(cache=False)
def _numba_rounds(a: float, b: float) -> tuple[float, float, float]:
    """numba's own ``math.hypot`` and ``a ** 2``, and the helper as numba compiles it."""
    return math.hypot(a, b), a**2, hypot(a, b)


finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e150, max_value=1e150)


@settings(max_examples=300, deadline=None)
@given(finite, finite)
def test_the_kernels_arithmetic_helpers_round_as_numba_does(a: float, b: float) -> None:
    """Interpreted, ``hypot`` and ``square`` give what numba's ``math.hypot`` and ``a ** 2``
    give compiled (CPython's own ``math.hypot`` and ``**`` round otherwise, in the last
    bit); compiled, ``hypot`` is numba's ``math.hypot``."""
    h, q, compiled_h = _numba_rounds(a, b)
    assert hypot(a, b) == h == compiled_h and square(a) == q
    assert math.isclose(h, math.hypot(a, b), rel_tol=4e-16, abs_tol=0.0)


#: kernels made from a function, not marked where defined (sim.run.held, sim.run.replans)
TEMPLATES = ("advance_held", "_advance_replanning", "_advance_g1")


def test_no_kernel_rounds_as_only_python_does() -> None:
    """No kernel's source holds ``math.hypot`` or ``**`` with an integer exponent (each
    rounds otherwise interpreted than compiled: planner.kernels.hypot, square)."""
    import ast

    files = ["planner/kernels.py", "sim/world/polyline.py", "sim/world/sensor.py",
             "sim/world/vehicle.py", "sim/run/held.py", "sim/run/replans.py",
             "sim/run/step.py", "sim/run/loop.py", "sim/run/plugins.py",
             "controllers/laws.py"]  # fmt: skip
    bad, read = [], 0
    for name in files:
        tree = ast.parse((ROOT / name).read_text())
        kernels = {c.args[0].id for c in ast.walk(tree) if isinstance(c, ast.Call)
                   and getattr(c.func, "id", "") in ("kernel", "_jit", "register_jitable")
                   and c.args and isinstance(c.args[0], ast.Name)}  # fmt: skip
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef):
                continue
            marks = {getattr(d, "id", getattr(getattr(d, "func", None), "id", ""))
                     for d in fn.decorator_list}  # fmt: skip
            if not (marks & {"kernel", "register_jitable"} or fn.name in kernels
                    or fn.name in TEMPLATES):  # fmt: skip
                continue
            read += 1
            for node in ast.walk(fn):
                pow_int = (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow)
                           and isinstance(node.right, ast.Constant)
                           and isinstance(node.right.value, int))  # fmt: skip
                hyp = isinstance(node, ast.Attribute) and node.attr == "hypot" and (
                    getattr(node.value, "id", "") == "math")
                if pow_int or hyp:
                    bad.append(f"{name}:{node.lineno} in {fn.name}")
    assert read >= 45 and not bad, (read, bad)  # the 52 kernel functions read, none rounds so


def test_the_tier_follows_ldmsim_jit_and_the_ready_marker(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    started: list[Path] = []
    monkeypatch.setattr(jit, "kernel_folder", lambda: tmp_path)
    monkeypatch.setattr(jit, "start_background",
                        lambda folder: started.append(folder) or folder / jit.LOG)  # fmt: skip
    monkeypatch.setitem(jit._state, "spawned", False)
    monkeypatch.setenv("LDMSIM_JIT", "auto")
    jit.use("interpreted")
    assert jit.refresh() == "interpreted" and started == [tmp_path]
    assert jit.refresh() == "interpreted" and started == [tmp_path]  # one spawn a process
    (tmp_path / jit.READY).write_text("")
    assert jit.refresh() == "compiled"  # the next run (of a batch, too) goes compiled
    (tmp_path / jit.READY).unlink()
    assert jit.refresh() == "compiled"  # and stays so
    monkeypatch.setenv("LDMSIM_JIT", "interpreted")
    assert jit.refresh() == "interpreted"
    jit.use("interpreted")
    monkeypatch.setenv("LDMSIM_JIT", "auto")
    (tmp_path / jit.FAILED).write_text("Traceback ...")
    assert jit.refresh() == "compiled"  # a failed background compile: compile here
    (tmp_path / jit.FAILED).unlink()
    jit.use("interpreted")
    monkeypatch.setitem(jit._state, "spawned", False)
    monkeypatch.setattr(jit, "start_background", lambda folder: None)
    assert jit.refresh() == "compiled"  # a compile that cannot be started: compile here
    jit.use("interpreted")
    monkeypatch.setitem(jit._state, "spawned", False)
    (tmp_path / jit.ATTEMPTS).write_text("1\n2\n3\n")
    assert jit.refresh() == "compiled"  # three that died without a word: compile here
    monkeypatch.setenv("LDMSIM_JIT", "fast")
    with pytest.raises(ValueError, match=r"LDMSIM_JIT='fast': expected one of auto, compiled"):
        jit.refresh()


def _cli(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "sim.cli", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900)  # fmt: skip


def test_a_bad_ldmsim_jit_is_one_line_and_exit_2(tmp_path: Path) -> None:
    env = {**os.environ, "LDMSIM_JIT": "turbo"}
    smoke = str(ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml")
    done = _cli(["run", smoke, "-o", str(tmp_path / "r")], env)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        "ldmsim: error: LDMSIM_JIT='turbo': expected one of auto, compiled, interpreted "
        "(default auto)"
    ]


@pytest.mark.slow
def test_a_first_run_is_interpreted_while_the_kernels_compile_behind_it(tmp_path: Path) -> None:
    """An empty kernel cache: the run says so, is interpreted, and finishes while the
    background compile goes on; ``ldmsim compile`` waits for it; the next run is compiled
    and gives the same metrics."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "LDMSIM_NUMBA_BASE", "LDMSIM_JIT")}  # fmt: skip
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba")
    smoke = str(ROOT / "scenarios" / "smoke" / "s_curve_ldm_pure_pursuit.toml")
    first = _cli(["run", smoke, "-o", str(tmp_path / "first")], env)
    assert first.returncode == 0, first.stderr
    assert "this run is interpreted" in first.stderr and "in the background" in first.stderr
    folders = list((tmp_path / "numba").iterdir())
    assert len(folders) == 1 and not (folders[0] / jit.READY).exists()
    done = _cli(["compile"], env)
    assert done.returncode == 0, done.stderr
    assert (folders[0] / jit.READY).exists() and not (folders[0] / jit.FAILED).exists()
    assert "compiling (pid" in (folders[0] / jit.LOG).read_text()
    again = _cli(["run", smoke, "-o", str(tmp_path / "again")], env)
    assert again.returncode == 0 and "compil" not in again.stderr, again.stderr
    first_m = (tmp_path / "first" / "metrics.json").read_text()
    again_m = (tmp_path / "again" / "metrics.json").read_text()
    strip = [line for line in first_m.splitlines() if "seconds" not in line]
    assert strip == [line for line in again_m.splitlines() if "seconds" not in line]


RUN = """
import sys
from sim.config import scenario
from sim.run.runner import run_scenario
run_scenario(scenario.load(sys.argv[1], []))
"""
LOAD_TARGET = """
import sys, numba, numpy as np
from planner import jit
from sim.config import scenario
from sim.run.runner import run_scenario
run = run_scenario(scenario.load(sys.argv[1], []))
assert jit.tier() == "compiled" and run.metrics["end_reason"] == "completed", run.metrics
assert "scipy.linalg" not in sys.modules, "scipy.linalg imported for a run"
from numba.np import arraymath
assert arraymath._HAVE_BLAS is True  # as numba finds it where scipy is installed
a = np.random.default_rng(3).normal(size=40)
dot = numba.njit(lambda x, y: np.dot(x, y))  # BLAS: imports scipy.linalg when compiled
corr = numba.njit(lambda x, y: np.correlate(x, y))  # its inner product: BLAS's np.dot
assert dot(a, a[::-1].copy()) == np.dot(a, a[::-1].copy())
assert np.allclose(corr(a, a[:6].copy()), np.correlate(a, a[:6]), rtol=1e-14, atol=0)
assert "scipy.linalg" in sys.modules
print("ok")
"""


def test_a_compiled_run_loads_numbas_target_without_scipy_linalg(tmp_path: Path) -> None:
    """:func:`planner.jit.load_target`: a compiled run of a fresh process leaves
    scipy.linalg unimported, numba's BLAS flag is set as numba's own check sets it, and
    kernels that call BLAS still compile (importing scipy.linalg then) and agree with
    numpy."""
    env = {**os.environ, "LDMSIM_JIT": "compiled", "LDMSIM_CACHE": str(tmp_path)}
    for script in (RUN, LOAD_TARGET):  # the first builds the road (scipy.signal: a build's)
        done = subprocess.run(
            [sys.executable, "-c", script, str(SMOKE[0])], cwd=ROOT, env=env,
            capture_output=True, text=True, timeout=600,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().endswith("ok"), done.stdout


def test_the_blas_deferral_holds_only_in_its_own_thread() -> None:
    """Another thread imports scipy.linalg as ever while the deferral is in place."""
    import threading

    defer = jit._DeferBlas()
    with pytest.raises(ModuleNotFoundError, match=r"scipy\.linalg: deferred"):
        defer.find_spec("scipy.linalg")
    assert defer.find_spec("scipy.signal") is None and defer.find_spec("numpy") is None
    seen: list[Any] = []
    other = threading.Thread(target=lambda: seen.append(defer.find_spec("scipy.linalg")))
    other.start()
    other.join()
    assert seen == [None]

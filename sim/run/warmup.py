"""Compile the kernels into this machine's cache (:mod:`planner.jit`): what ``ldmsim
compile`` does in the foreground and what a first run starts in the background
(``python -m sim.run.warmup --background``).

Each scenario is driven for 2 s compiled: every kernel its planner, controller, vehicle
model and camera use is compiled and cached (numba compiles what a call needs, so a run
is the one sure list). The set: the shipped smoke scenarios (every shipped planner with
pure pursuit, Stanley and LQR on the kinematic model) and the mid-lane ones on the
dynamic model, then any the caller names. When the set is done, :data:`planner.jit.READY`
says so and runs in the ``auto`` tier go compiled.
"""

from __future__ import annotations

import argparse
import fcntl
import os
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path

from planner import jit
from planner.numba_cache import kernel_folder

#: the smoke scenarios also driven on the dynamic model (every steering law)
DYNAMIC = ("s_curve_midlane_pure_pursuit", "s_curve_midlane_stanley", "s_curve_midlane_lqr")


def compile_set(files: Sequence[Path] = ()) -> list[tuple[Path, list[str]]]:
    """The scenarios (and their ``--set`` options) whose kernels :func:`compile_kernels`
    compiles: the shipped set, then ``files``."""
    from sim.config.data import data_root

    smoke = data_root() / "scenarios" / "smoke"  # a checkout's, or the installed data's
    out: list[tuple[Path, list[str]]] = [(f, []) for f in sorted(smoke.glob("*.toml"))]
    out += [(smoke / f"{name}.toml", ['vehicle.model="dynamic"']) for name in DYNAMIC]
    return out + [(Path(f), []) for f in files]


def compile_kernels(
    files: Sequence[Path] = (), say: Callable[[str], None] | None = None
) -> tuple[float, float]:
    """Compile every kernel :func:`compile_set` uses (waiting for a compile that holds the
    lock), then write :data:`planner.jit.READY`. Returns the seconds waited for the lock
    and the seconds the set took after it."""
    folder = kernel_folder()
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / jit.LOCK, "a") as lock:
        t0 = time.perf_counter()
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # a background compile holds it
            if say:
                say(f"waiting for the background compile (log {folder / jit.LOG})")
            fcntl.flock(lock, fcntl.LOCK_EX)
        waited = time.perf_counter() - t0
        return waited, _compile_locked(folder, files, say)


def _compile_locked(
    folder: Path, files: Sequence[Path], say: Callable[[str], None] | None
) -> float:
    from sim.config import scenario as scenario_io
    from sim.run.runner import run_scenario

    t0 = time.perf_counter()
    before = os.environ.get("LDMSIM_JIT")
    os.environ["LDMSIM_JIT"] = "compiled"  # each run's refresh() keeps to it
    try:
        jit.refresh()
        for f, sets in compile_set(files):
            sc = scenario_io.load(f, [*sets, "route.duration=2.0"])
            if sc.traffic.enabled:  # SUMO's traffic compiles nothing of ours
                traffic = sc.traffic.model_copy(update={"enabled": False})
                sc = sc.model_copy(update={"traffic": traffic})
            t = time.perf_counter()
            run_scenario(sc, metrics=True)
            if say:
                with_sets = "".join(f" --set {s}" for s in sets)
                say(f"  {f.name}{with_sets}: {time.perf_counter() - t:.1f} s")
    finally:
        if before is None:
            os.environ.pop("LDMSIM_JIT", None)
        else:
            os.environ["LDMSIM_JIT"] = before
    (folder / jit.FAILED).unlink(missing_ok=True)
    (folder / jit.READY).write_text(f"compiled in {time.perf_counter() - t0:.1f} s\n")
    return time.perf_counter() - t0


def main(argv: Sequence[str] | None = None) -> int:
    """The background compile: one at a time (another holding the lock, or the kernels
    ready once it is held: nothing to do); a failure is written to
    :data:`planner.jit.FAILED` (runs then compile in the foreground)."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--background", action="store_true", help="started by a first run")
    parser.parse_args(argv)
    folder = kernel_folder()
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / jit.LOCK, "a") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # another compile holds it
            return 0
        if (folder / jit.READY).exists():
            return 0
        print(f"{time.strftime('%Y-%m-%d %H:%M:%S')} compiling (pid {os.getpid()})", flush=True)
        try:
            seconds = _compile_locked(folder, (), lambda line: print(line, flush=True))
        except BaseException:
            (folder / jit.FAILED).write_text(traceback.format_exc())
            traceback.print_exc()
            return 1
    print(f"compiled in {seconds:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

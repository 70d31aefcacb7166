"""Benchmark: a search's own overhead, and what a generated road costs.

- ``m62`` and ``smoke``: ``ldmsim search`` (TPE, 2 workers) of ``--trials`` trials
  (speed, retrigger period and the middle node searched) on the paper preset (40 km
  M62) and on the S-curve smoke scenario, then the very same runs (the trials'
  scenarios) as a sweep on 2 workers. The search's extra wall time over the sweep's, and
  the time its own bookkeeping took in the parent (sampling, the study, rows): the
  issue's bound is 15 % of the sweep's time.
- ``startup``: once per process, optuna's import and the study database's creation.
- ``roads``: a generated road (3 km) built on a cache miss (design, OpenDRIVE,
  netconvert) and found on a hit, and the first run on it (the road read from the net).

Run as ``python -m bench.search``; writes JSON (``-o``). Not a test: nothing here asserts
a time.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from bench import machine, write_json
from sim.batch.search import read_search, run_search
from sim.batch.sweep import Expansion, Run, load_rows, run_sweep

ROOT = Path(__file__).resolve().parents[1]


def _search_file(folder: Path, name: str, base: Path, trials: int) -> Path:
    f = folder / f"{name}.toml"
    f.write_text(
        f'[search]\nname = "{name}"\nbase = "{base}"\n'
        'objective = { metric = "min_border_distance_m", direction = "minimize" }\n'
        f'trials = {trials}\nseed = 0\nsampler = "tpe"\n[space]\n'
        '"speed.value" = { low = 15.0, high = 30.0 }\n'
        '"planner.period" = { low = 5, high = 60, step = 1 }\n'
        '"planner.node_distances.1" = { low = 20.0, high = 100.0 }\n'
    )
    return f


def overhead(folder: Path, name: str, base: Path, trials: int, workers: int) -> dict[str, Any]:
    """The search against a sweep of its own trials (module docstring), both with this
    process's imports warm (their first cost is ``startup``)."""
    spec = read_search(_search_file(folder, name, base, trials))
    t0 = time.perf_counter()
    outcome = run_search(spec, folder / f"{name}_search", workers=workers)
    searched = time.perf_counter() - t0
    rows = load_rows(folder / f"{name}_search").sort_values("trial")
    runs = [
        Run(str(r.scenario_key), {"trial": int(r.trial)}, json.loads(r.scenario), str(base))
        for r in rows.itertuples()
    ]
    exp = Expansion(name, runs, [], spec.timeout, str(spec.path), ["trial"])
    t0 = time.perf_counter()
    run_sweep(exp, folder / f"{name}_sweep", workers=workers)
    swept = time.perf_counter() - t0
    return {
        "trials": trials,
        "workers": workers,
        "run_mean_s": float(rows.elapsed_s.mean()),
        "search_s": searched,
        "sweep_of_the_same_runs_s": swept,
        "extra_wall_s": searched - swept,
        "extra_wall_ratio": (searched - swept) / swept,
        "bookkeeping_s": outcome.bookkeeping_s,
        "bookkeeping_ratio": outcome.bookkeeping_s / swept,
        "bookkeeping_per_trial_ms": 1e3 * outcome.bookkeeping_s / trials,
    }


def startup(folder: Path) -> dict[str, Any]:
    """What a search costs before its first trial, once per process: optuna's import and
    the study database's creation (a 1-trial search of a 2 s run, less the run)."""
    t0 = time.perf_counter()
    import optuna  # noqa: F401

    imported = time.perf_counter() - t0
    from sim.batch.search import open_study

    spec = read_search(_search_file(folder, "startup", SMOKE, 1))
    t0 = time.perf_counter()
    open_study(folder / "startup.db", spec, 1, create=True)
    created = time.perf_counter() - t0
    return {"import_optuna_s": imported, "create_study_db_s": created}


SMOKE = ROOT / "scenarios" / "smoke" / "s_curve_ldm_pure_pursuit.toml"
M62 = ROOT / "scenarios" / "m62_ldm_pure_pursuit.toml"


def roads(folder: Path) -> dict[str, Any]:
    """A generated road on a cache miss and a hit, and a run's first read of it."""
    os.environ["LDMSIM_CACHE"] = str(folder / "cache")
    from sim.config import scenario as scenario_io
    from sim.mapbuild import generated
    from sim.mapbuild.recipe import Recipe
    from sim.run.runner import run_scenario

    recipe = Recipe(seed=7, length=3000.0, radius_min=120.0)
    t0 = time.perf_counter()
    net = generated.cached_road(recipe)
    miss = time.perf_counter() - t0
    t0 = time.perf_counter()
    generated.cached_road(recipe)
    hit = time.perf_counter() - t0
    text = (ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml").read_text()
    sc = scenario_io.from_dict(
        {**_toml(text), "route": {"map": str(net)}}, ROOT / "scenarios" / "smoke" / "x.toml"
    )
    t0 = time.perf_counter()
    run_scenario(sc)
    first = time.perf_counter() - t0
    return {
        "road_length_m": recipe.length,
        "build_on_a_miss_s": miss,
        "found_on_a_hit_s": hit,
        "first_run_on_it_s": first,
    }


def _toml(text: str) -> dict[str, Any]:
    import tomllib

    return tomllib.loads(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-o", "--output", default="results/bench_search.json")
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        first = startup(folder)
        import pandas  # noqa: F401  (warm for both, as optuna is after startup())
        out = {
            "machine": machine(),
            "startup": first,
            # the paper preset on the 40 km M62: what a planner-timing search runs
            "m62": overhead(folder, "m62", M62, args.trials, args.workers),
            # 2.6 km S-curve runs of a few hundredths of a second: the worst case
            "smoke": overhead(folder, "smoke", SMOKE, args.trials, args.workers),
            "roads": roads(folder),
        }
    write_json(args.output, out)


if __name__ == "__main__":
    main()

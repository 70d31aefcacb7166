"""Where a planner fails: an adaptive search over a scenario's keys and generated roads.

A search file has the form of a sweep file, ``[search]`` for ``[sweep]`` and ``[space]``
for ``[axes]``::

    [search]
    name = "smooth_worst_road"
    base = "../m62_ldm_smooth_pure_pursuit.toml"      # relative to this file
    objective = { metric = "min_border_distance_m", direction = "minimize" }
    trials = 200
    seed = 0
    sampler = "tpe"                 # tpe | cmaes | random | grid
    timeout = 300                   # [s] per trial
    worst = 5                       # trials kept in DIR/worst/
    bound = "min_border_distance_m >= 0.2"   # drawn on the report's map (optional)

    [road]                          # fixed options of the generated road (optional)
    length = 2000.0

    [space]
    "speed.value" = { low = 15.0, high = 30.0 }
    "planner.period" = { low = 5, high = 60, step = 1 }
    "road.radius_min" = { low = 60.0, high = 400.0, log = true }
    "controller.kind" = { choices = ["pure_pursuit", "stanley"] }

The objective is any numeric key of ``metrics.json`` (``curves.N.<metric>`` for a curve)
to minimise or maximise, or a bound to break: ``objective = { violate =
"min_border_distance_m >= 0.2" }`` minimises the bound's robustness (how far it holds;
negative where it is broken) and, with ``stop_at_first = true``, stops at the first
counter-example. optuna does the sampling, keeps the state (``DIR/study.db``, SQLite) and
rates the parameters (its default importance evaluator).

Determinism: at most ``W`` trials are out at once (:func:`window`: twice the workers, so
that none waits for the parent between two trials); trial ``n + W`` is asked right after
trial ``n`` is told, and trials are told in their order, so the sampler sees the same
history whichever worker finishes first: the same file, seed and worker count give the
same trials. The sampler works on a copy of the study in memory; a thread writes each
trial to ``study.db`` as it is asked and told (:class:`Mirror`). Every finished trial is
a row like a sweep's (``DIR/runs/``, flushed at once); a killed search resumes
(``--resume``) by running the trials it had asked for and not told (a row already
written is taken, not run again), then goes on.

The package, by stage: :mod:`.spec` (the value objects), :mod:`.read` (the file),
:mod:`.samplers`, :mod:`.task` (what a trial is: a scenario run, or a node fit on a
drive), :mod:`.storage` (the study database and its copy in memory), :mod:`.engine`
(ask, run, tell) and :mod:`.worst` (the worst trials as CI gates).

May import: ``sim.batch.sweep`` (a trial is a sweep's run) and what ``sim.batch`` may.
"""

from __future__ import annotations

from sim.batch.search.engine import SearchOutcome, run_search
from sim.batch.search.read import bound_of, check_initial, node_search, read_search
from sim.batch.search.samplers import make_sampler, window
from sim.batch.search.spec import (
    MAX_GRID,
    MAX_TRIALS,
    NODE_METRIC,
    SAMPLERS,
    STUDY,
    NodeTask,
    Objective,
    Param,
    SearchError,
    SearchSpec,
    breaks,
    robustness,
)
from sim.batch.search.storage import best_trial, importances, open_study, quiet_optuna
from sim.batch.search.task import trial_row
from sim.batch.search.worst import expectation, rank_rows, ranked, write_worst
from sim.config.catalog import unknown_metric

__all__ = [
    "MAX_GRID",
    "MAX_TRIALS",
    "NODE_METRIC",
    "SAMPLERS",
    "STUDY",
    "NodeTask",
    "Objective",
    "Param",
    "SearchError",
    "SearchOutcome",
    "SearchSpec",
    "best_trial",
    "bound_of",
    "breaks",
    "check_initial",
    "expectation",
    "importances",
    "make_sampler",
    "node_search",
    "open_study",
    "quiet_optuna",
    "rank_rows",
    "ranked",
    "read_search",
    "robustness",
    "run_search",
    "trial_row",
    "unknown_metric",
    "window",
    "write_worst",
]

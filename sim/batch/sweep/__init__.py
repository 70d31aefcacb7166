"""Scenario batches and sweeps: expansion, execution, resumable results.

A sweep file (TOML) names a base scenario and axes over its keys::

    [sweep]
    name = "retrigger"
    base = "../m62_ldm_pure_pursuit.toml"   # relative to this file
    mode = "product"                        # or "zip" (axes of equal length, in step)
    timeout = 300                           # [s] per run

    [axes]
    "planner.period" = { range = [5, 60, 5] }          # start, stop (inclusive), step
    "planner.node_distances" = [[10, 39, 137], [10, 50, 137]]
    seed = [0, 1, 2]

An axis is a dotted key of the scenario (``planner.period``, ``controller.kind``,
``sensor.noise_std``, ``seed``, ...) with a list of values, a ``range`` or a
``linspace = [a, b, n]``. Every combination becomes a scenario, validated like a scenario
file; invalid combinations are listed with the reason before anything runs.

Each run has a key: the SHA-256 of its fully resolved scenario (JSON, sorted keys). Its
result is one row (:class:`RowStore`): appended as one line of ``<dir>/runs/rows.jsonl``
the moment the run ends (flushed: a killed sweep keeps every row it finished), and every
``ROW_BATCH`` rows moved into one ``<dir>/runs/part-*.parquet`` (written beside and
swapped in whole, then the journal emptied; a row caught in both is read once).
:func:`load_rows` reads them all (and the one-file-per-row folders of earlier versions).
A run that raises or passes its timeout becomes a row with ``status = "failed"`` and the
error; the sweep goes on. ``--resume`` skips keys that already have a row, so a killed
sweep finishes where it stopped and no run appears twice.

Executors: ``local`` (a process pool; libsumo allows one simulation per process) and
``dask`` (``distributed``: a ``LocalCluster``, or a running scheduler by address, e.g.
one started by ``dask-jobqueue``'s ``SLURMCluster``; see the README).

Stages (each a module of this package):

- :mod:`~sim.batch.sweep.keys`: the dotted keys, the axes and their expansion (``expand``);
- :mod:`~sim.batch.sweep.rows`: the rows journal, its Parquet parts and ``load_rows``;
- :mod:`~sim.batch.sweep.lock`: the folder lock a sweep or a search holds while it writes;
- :mod:`~sim.batch.sweep.engine`: ``run_sweep``, each run executed into a row on the worker
  pool (:mod:`sim.run.pool`).

May import: ``sim.run`` (its pool and runner), ``sim.config``; never ``sim.batch.search``.
"""

from sim.batch.sweep.engine import execute, lost, plugin_changes, run_sweep
from sim.batch.sweep.keys import (
    MAX_RUNS,
    Expansion,
    Run,
    build_run,
    check_keys,
    expand,
    known_key,
    materialise,
    read_base,
    road_table,
    run_key,
    split_road,
)
from sim.batch.sweep.lock import folder_lock
from sim.batch.sweep.rows import JOURNAL, ROW_BATCH, RowStore, done_keys, load_rows
from sim.config.errors import SweepError

__all__ = [
    "JOURNAL",
    "MAX_RUNS",
    "ROW_BATCH",
    "Expansion",
    "RowStore",
    "Run",
    "SweepError",
    "build_run",
    "check_keys",
    "done_keys",
    "execute",
    "expand",
    "folder_lock",
    "known_key",
    "load_rows",
    "lost",
    "materialise",
    "plugin_changes",
    "read_base",
    "road_table",
    "run_key",
    "run_sweep",
    "split_road",
]

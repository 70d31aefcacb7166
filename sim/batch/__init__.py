"""Batches of runs: sweeps (expansion, local and dask execution, resumable rows), searches
(optuna: where a planner fails; node distances on a drive) and the CI gates of
``ldmsim check``.

May import: ``sim.study``, ``sim.mapbuild``, ``sim.run``, ``sim.world``, ``sim.config``.
"""

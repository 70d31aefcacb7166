"""Batches of runs: sweeps (expansion, local and dask execution, resumable rows) and the
CI gates of ``ldmsim check``.

May import: ``sim.run``, ``sim.world``, ``sim.config``.
"""

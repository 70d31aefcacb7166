"""Lateral controllers that steer a bicycle model along a planned path."""

from planner.numba_cache import steer as _steer

_steer()  # numba's cache keyed by the kernels' sources (planner/numba_cache.py)

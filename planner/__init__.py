"""Path planners: the Linear Driver Model, its extensions and baselines.

This package never imports :mod:`sim`; the world reaches it only through the
types defined here.
"""

from planner.numba_cache import steer as _steer

_steer()  # numba's cache keyed by the kernels' sources (planner/numba_cache.py)

"""The controller seam (controllers/base.py): a built-in controller's search hint and its
compiled law's description."""

from __future__ import annotations

import numpy as np

from controllers.base import Controller, PathTracker
from controllers.laws import PURE_PURSUIT, STANLEY
from controllers.pure_pursuit import PurePursuit
from controllers.stanley import Stanley
from planner.types import KernelSpec, PlannedPath, VehicleState


def test_a_built_in_controller_describes_its_law_and_keeps_a_search_hint() -> None:
    pp = PurePursuit(wheelbase=2.7)
    assert pp.kernel() == KernelSpec(PURE_PURSUIT, (2.7, 0.34, 3.0))
    assert Stanley(wheelbase=2.7).kernel().kind == STANLEY
    x = np.arange(0.0, 300.0, 1.0)
    z = np.zeros_like(x)
    path = PlannedPath.from_points(x, z, z, z)
    pp.steer(VehicleState(120.4, 0.0, 0.0, 25.0, 0.0), path, True)
    assert pp.hint == 120  # where the search ended: the next step starts there
    pp.reset()
    assert pp.hint == 0


def test_any_object_with_reset_and_steer_is_a_controller() -> None:
    class Zero:
        def reset(self) -> None: ...

        def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
            return 0.0

    c: Controller = Zero()  # the Protocol: no base class needed
    assert c.steer(VehicleState(0, 0, 0, 0, 0), None, True) == 0.0  # type: ignore[arg-type]
    assert not isinstance(c, PathTracker)

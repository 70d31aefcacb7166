"""The controller seam (controllers/base.py): a built-in controller's search hint and its
compiled law's description."""

from __future__ import annotations

import numpy as np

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


def test_a_controller_of_ones_own_keeps_the_python_path() -> None:
    """Only a controller whose class defines ``steer`` and ``kernel`` together is run by the
    compiled law: one of one's own, or a subclass that changes ``steer``, is not."""
    from sim.run.fast import controller_kernel

    class Zero:
        def reset(self) -> None: ...

        def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
            return 0.0

    class Tweaked(PurePursuit):  # a changed steer, an inherited kernel that no longer says it
        def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
            return 2.0 * super().steer(state, path, replanned)

    assert controller_kernel(PurePursuit(wheelbase=2.7)) == KernelSpec(
        PURE_PURSUIT, (2.7, 0.34, 3.0)
    )
    assert controller_kernel(Zero()) is None
    assert controller_kernel(Tweaked(wheelbase=2.7)) is None

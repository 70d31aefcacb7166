"""The LDM's offset models: node offsets from the mid-lane [m, left +] from the
subsections' curvatures (the paper's Eq. 7, the ELDM's split by turn direction, and a
reference path's offsets for the model's estimation); :class:`planner.ldm.LDMPlanner`
asks one each replan."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: the node positions given to an offset model that does not read them (``uses_positions``)
NO_NODES: FloatArray = np.empty(0)
NO_NODES.flags.writeable = False


class OffsetModel(Protocol):
    """Node offsets from the curvature inputs (and, for estimation, the node positions).

    A model whose class says ``uses_positions = False`` is given no positions (empty
    arrays) where the path does not need them either; one that does not say is given
    them always. One that says ``no_offsets = True`` (the mid-lane's) is not asked: its
    offsets are zero, within any bound."""

    def offsets(self, kappa: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
        """Offsets [m, left +] at the nodes; ``x``, ``y``: the nodes on the mid-lane (world)."""
        ...


@dataclass(frozen=True)
class LinearOffsets:
    """LDM, Eq. 7: ``delta = P kappa``; ``P`` in metres per (1/m)."""

    P: FloatArray
    uses_positions: ClassVar[bool] = False

    def offsets(self, kappa: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
        """``P @ kappa``."""
        return np.asarray(self.P @ kappa, dtype=float)


@dataclass(frozen=True)
class ExtendedOffsets:
    """ELDM: ``P_left max(kappa, 0) + P_right min(kappa, 0) + straight``."""

    P_left: FloatArray  # [m per 1/m]
    P_right: FloatArray  # [m per 1/m]
    straight: FloatArray  # [m]
    uses_positions: ClassVar[bool] = False

    def offsets(self, kappa: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
        """Left and right curvature through their own matrices, plus the constant."""
        return np.asarray(
            self.P_left @ np.maximum(kappa, 0.0)
            + self.P_right @ np.minimum(kappa, 0.0)
            + self.straight,
            dtype=float,
        )


@dataclass(frozen=True)
class ReferenceOffsets:
    """Model estimation: the offsets a reference path has at the nodes.

    ``lookup(x, y)`` gives the reference path's lateral offset from the mid-lane at world
    points on the mid-lane (the caller builds it from the road and the human path).
    """

    lookup: Callable[[FloatArray, FloatArray], FloatArray]
    uses_positions: ClassVar[bool] = True

    def offsets(self, kappa: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
        """The reference's offsets at the nodes."""
        return np.asarray(self.lookup(x, y), dtype=float)

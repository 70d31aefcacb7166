"""The record of one run: aligned per-step arrays and counters."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sim.config.world import VehicleParams

if TYPE_CHECKING:
    import pyarrow as pa

FloatArray = NDArray[np.float64]

SERIES = (
    "t",
    "x",
    "y",
    "yaw",
    "v",
    "steer",
    "yaw_rate",
    "s",
    "d",
    "path_d",
    "path_x",
    "path_y",
    "path_heading",
    "path_curvature",
    "tracking_error",
    "replanned",
    "grip",
    "lateral_accel",
)


@dataclass(frozen=True)
class SimResult:
    """Aligned per-step arrays of one run, and its counters.

    Step ``k`` is at ``t = k * dt``; positions are the rear-axle centre in the world frame,
    ``s``/``d`` its Frenet coordinates on the road.
    """

    t: FloatArray  # [s]
    x: FloatArray  # [m] rear-axle centre
    y: FloatArray  # [m]
    yaw: FloatArray  # [rad]
    v: FloatArray  # [m/s]
    steer: FloatArray  # [rad] road-wheel angle
    yaw_rate: FloatArray  # [rad/s]
    s: FloatArray  # [m] station of the rear axle on the road
    d: FloatArray  # [m] lateral offset of the rear axle from the lane centre, left +
    path_d: FloatArray  # [m] the planned path's offset from the lane centre at the car
    path_x: FloatArray  # [m] the planned path's point abreast the car (nearest the rear axle)
    path_y: FloatArray  # [m]
    path_heading: FloatArray  # [rad] the planned path's heading there
    path_curvature: FloatArray  # [1/m] the planned path's curvature there
    tracking_error: FloatArray  # [m] car's offset from the planned path, left +
    replanned: NDArray[np.bool_]
    dt: float
    vehicle: VehicleParams
    counters: dict[str, int] = field(default_factory=dict)
    end: str = ""  # why: stop, duration, left_lane, left_road, wrong_way, beyond_grip, max_steps
    #: what each step asked of the road's grip (sim.world.vehicle.grip_demand; above 1:
    #: more than it gives); None: ``|a| / (mu g)`` from the speed and yaw rate
    grip: FloatArray | None = None
    #: [m/s^2] the body's acceleration normal to its velocity, where it is not ``v r``
    #: (:meth:`sim.world.vehicle.VehicleModel.lateral_accel`: the dynamic model's)
    lateral_accel: FloatArray | None = None

    def a_lat(self) -> FloatArray:
        """The lateral acceleration [m/s^2] of every step: :attr:`lateral_accel`, or ``v r``
        (exact for the kinematic bicycle and a model of one's own that does not slip)."""
        if self.lateral_accel is not None:
            return self.lateral_accel
        return np.asarray(self.v * self.yaw_rate, dtype=float)

    def grip_demand(self) -> FloatArray:
        """:attr:`grip`, or where a run did not record it, ``|a| / (mu g)`` of the lateral
        acceleration (:meth:`a_lat`) and the speed's rate."""
        if self.grip is not None:
            return self.grip
        accel = np.gradient(self.v, self.dt) if self.v.size > 1 else np.zeros_like(self.v)
        g = 9.81 * self.vehicle.friction
        return np.asarray(np.hypot(self.a_lat(), accel) / g, dtype=float)

    def to_table(self) -> pa.Table:
        """The per-step arrays as a pyarrow Table (one row per step)."""
        import pyarrow as pa

        names = [n for n in SERIES if getattr(self, n) is not None]
        return pa.Table.from_arrays([_column(getattr(self, n)) for n in names], names=names)

    def to_frame(self):  # type: ignore[no-untyped-def]
        """The per-step arrays as a pandas DataFrame (one row per step)."""
        return self.to_table().to_pandas()


def _column(a: NDArray[np.generic]) -> pa.Array:
    """A numpy column as an Arrow array from its buffer (``pa.array`` would import pandas)."""
    import pyarrow as pa

    if a.dtype == np.bool_:
        bits = np.packbits(np.asarray(a, dtype=np.bool_), bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), a.size, [None, pa.py_buffer(bits)])
    data = np.ascontiguousarray(a, dtype=np.float64)
    return pa.Array.from_buffers(pa.float64(), a.size, [None, pa.py_buffer(data)])

"""The LDM's inputs from a lane model: the node points on the mid-lane at straight-line
distances from the path's origin, and the mean curvature of the subsections before them
(from the camera's cubic, or a curvature preview's means)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.errors import PlannerConfigError
from planner.kernels import lane_nodes
from planner.types import LaneModel

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LaneGeometry:
    """Node points on the mid-lane in the vehicle frame, and the subsection curvatures."""

    x: FloatArray  # [m]
    y: FloatArray  # [m]
    heading: FloatArray  # [rad] mid-lane heading at the nodes
    kappa: FloatArray  # [1/m] mean curvature of each subsection


def lane_geometry(
    lane: LaneModel, ox: float, oy: float, distances: FloatArray, source: str = "cubic"
) -> LaneGeometry:
    """Nodes at straight-line ``distances`` from ``(ox, oy)`` and the curvature inputs.

    The first subsection starts on the mid-lane abreast of the origin (``x = ox``). With
    ``source`` "corridor" or "road" the inputs are the means of the lane model's curvature
    preview over each subsection's arc (the nodes still come from the cubic).
    """
    g = lane_nodes(lane.mid, ox, oy, distances)
    kappa = g[4]
    if source != "cubic":
        if lane.preview is None:
            raise PlannerConfigError(
                f"curvature_source {source!r} needs a curvature preview from the lane sensor"
            )
        kappa = preview_means(lane.preview, np.concatenate(([0.0], g[3])))
    return LaneGeometry(g[0], g[1], g[2], kappa)


def preview_means(preview: FloatArray, arcs: FloatArray) -> FloatArray:
    """Means of a curvature preview (one value per metre ahead) between consecutive ``arcs``
    [m] (trapezoids; past the preview's end its last value holds).

    >>> preview_means(np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 1.0, 3.0])).tolist()
    [0.5, 2.0]
    """
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (preview[1:] + preview[:-1]))))
    stations = np.arange(preview.size, dtype=float)
    end = stations[-1]
    at = np.interp(np.minimum(arcs, end), stations, cum) + np.maximum(arcs - end, 0.0) * preview[-1]
    return np.asarray(np.diff(at) / np.maximum(np.diff(arcs), 1e-9), dtype=float)

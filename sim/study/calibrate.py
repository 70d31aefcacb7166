"""Calibration and node-distance optimisation on a drive (a human path on a road).

**Planning cycles.** Every ``period`` planner cycles (1.5 s at 20 Hz; converted to the
drive's own sample rate from its time column) the planner
is placed where the human is (the rear axle at the drive's point, heading along the
drive), the lane camera is read there (no noise), and the planner's own inputs are
computed: the node points and subsection curvatures (:func:`planner.geometry.lane_geometry`).
``U`` collects the curvatures, ``D`` the human's offsets at the nodes, measured across
the lane from the (perceived) mid-lane node to the human path. Then
:mod:`planner.calibration` fits the matrices.

**Node distances** (the paper's ref. [25] procedure, Sec. 5.5). Windows of ``window``
samples (400 = 8 s) every ``step`` samples along the drive; in each, nodes at trial
distances take the human's offsets (model estimation), clothoids are fitted through them
and the cost is the distance between the fitted path and the human points of the window
that it covers: the mean (the paper) or mean + max / 1.85 (the authors' code). Each
window's distances are optimised with scipy (Nelder-Mead, increasing distances inside the
view range enforced by a penalty) and the optimal vectors are averaged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from planner.clothoid import FitFailure, G1Fitter, sample_chain
from planner.defaults import OPTIMIZE_INITIAL, OPTIMIZE_STEP, OPTIMIZE_WINDOW
from planner.errors import CalibrationError, PlannerConfigError
from planner.geometry import lane_geometry
from planner.params import check_node_distances
from planner.types import PlannedPath, VehicleState, to_world
from sim.config.drive_file import Drive
from sim.config.errors import DriveError
from sim.config.world import SensorParams
from sim.world.road import OffsetLookup, Road, check_on_road, offset_lookup
from sim.world.sensor import LaneSensor

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PlanningSamples:
    """Inputs and human offsets at the planning cycles of a drive."""

    U: FloatArray  # (N, M) [1/m]
    D: FloatArray  # (N, M) [m]
    index: NDArray[np.intp]  # drive sample of each cycle
    offsets: str = "position"  # where D came from: "camera" or "position"


PLANNER_DT = 0.05  # [s] the planner's cycle: `period` counts these


def _nodes(distances: Sequence[float], view_range: float) -> tuple[float, ...]:
    """The parameter model's node rule, its error naming the node distances."""
    try:
        return check_node_distances(distances, view_range)
    except PlannerConfigError as exc:
        raise PlannerConfigError(f"node distances {list(distances)}: {exc}") from None


def _samples_per_cycle(drive: Drive, period: int) -> int:
    """Drive samples per ``period`` planner cycles, from the drive's own sample time."""
    t = drive.columns.get("t")
    if t is None or t.size < 2:
        return period  # a plain x, y table: its samples are taken as the planner's cycles
    dt = float(np.median(np.diff(t)))
    return max(1, round(period * PLANNER_DT / dt))


def planning_samples(
    road: Road,
    drive: Drive,
    node_distances: tuple[float, ...],
    period: int = 30,
    sensor: SensorParams | None = None,
    curvature_source: str = "cubic",
    offsets: str = "auto",
) -> PlanningSamples:
    """``U`` and ``D`` of the drive's planning cycles (see the module docstring), the
    curvature inputs from ``curvature_source`` as the planner would read them.

    ``offsets``: ``"position"`` measures the human's offsets from the drive's x, y against
    the road; ``"camera"`` takes them from the drive's own lane camera (the authors' way:
    ``-(lane_left + lane_right) / 2`` at the station of each node, lost-lane samples left
    out; x, y only place the drive); ``"auto"`` the camera when the drive has lane edges.
    """
    from sim.run.assemble import curvature_map

    params = sensor or SensorParams()
    nodes = np.array(_nodes(node_distances, params.view_range))
    check_on_road(road, drive)
    step = _samples_per_cycle(drive, period)
    cam = LaneSensor(
        road,
        params,
        np.random.default_rng(0),
        curvature_map=curvature_map(road, params, curvature_source),
    )
    s_drive, _ = road.to_frenet(drive.x, drive.y)
    source = offsets_source(drive, offsets)
    camera, lookup = None, None
    if source == "camera":
        # x, y only place the drive: the car stands where its camera says, across the lane
        # at its (smoothed) station, heading the lane's way less the camera's lane heading
        s_drive, d_cam, camera = camera_offsets(drive, s_drive)
        px, py = road.to_xy(s_drive, np.nan_to_num(d_cam))
        lane_heading = drive.columns.get("lane_heading", np.zeros_like(s_drive))
        heading = road.heading_at(s_drive) - lane_heading
    else:
        px, py, heading = drive.x, drive.y, drive.heading()
        lookup = offset_lookup(road, drive)
    cam.reset(float(s_drive[0]))
    u_cols, d_cols, used = [], [], []
    for i in range(0, drive.x.size, step):
        if s_drive[i] + params.view_range > road.length:
            break
        state = VehicleState(float(px[i]), float(py[i]), float(heading[i]), 25.0, 0.0)
        cam.reset(float(s_drive[i]))
        lane = cam.fit(state, i)
        geo = lane_geometry(lane, 0.0, 0.0, nodes, curvature_source)
        wx, wy = to_world(state.x, state.y, state.yaw, geo.x, geo.y)
        if camera is not None:
            s_nodes, _ = road.to_frenet(wx, wy)
            if not (camera[0][0] <= s_nodes[0] and s_nodes[-1] <= camera[0][-1]):
                continue  # the drive's camera does not reach the nodes
            d = np.interp(s_nodes, *camera)
            if not np.all(np.isfinite(d)):
                continue  # a node where the camera lost the lane
        else:
            assert lookup is not None
            d = lookup(wx, wy)
        u_cols.append(geo.kappa)
        d_cols.append(d)
        used.append(i)
    if not used:
        raise DriveError(
            f"{drive.source}: the drive has no planning cycle with {params.view_range:g} m of "
            "road ahead of it"
        )
    return PlanningSamples(np.array(u_cols).T, np.array(d_cols).T, np.array(used), source)


OFFSET_SOURCES = ("auto", "camera", "position")


def offsets_source(drive: Drive, offsets: str = "auto") -> str:
    """``"camera"`` or ``"position"``: where the human's offsets come from for ``drive``."""
    has_camera = "lane_left" in drive.columns and "lane_right" in drive.columns
    if offsets == "camera" and not has_camera:
        raise DriveError(f"{drive.source}: offsets from the camera need lane_left and lane_right")
    if offsets not in OFFSET_SOURCES:
        raise DriveError(f"offsets {offsets!r}; allowed: {', '.join(OFFSET_SOURCES)}")
    valid = drive.columns.get("lane_valid")
    if has_camera and valid is not None and not np.any(valid > 0.5):
        if offsets == "camera":
            raise DriveError(
                f"{drive.source}: column 'lane_valid' is 0 at every sample: the camera never "
                "saw the lane (--offsets position takes the offsets from x, y)"
            )
        has_camera = False  # auto: a camera that never saw the lane is no camera
    return "camera" if offsets == "camera" or (offsets == "auto" and has_camera) else "position"


def camera_offsets(
    drive: Drive, s_drive: FloatArray
) -> tuple[FloatArray, FloatArray, tuple[FloatArray, FloatArray]]:
    """The drive's stations smoothed over 2 s (GPS noise), the human's offset from the
    mid-lane by its camera (NaN where it lost the lane), and both sorted by station."""
    from scipy.ndimage import uniform_filter1d

    c = drive.columns
    offset = -0.5 * (c["lane_left"] + c["lane_right"])
    valid = c.get("lane_valid")
    if valid is not None:
        offset = np.where(valid > 0.5, offset, np.nan)
    t = c.get("t")
    width = max(1, round(2.0 / float(np.median(np.diff(t))))) if t is not None else 1
    s = uniform_filter1d(s_drive, width, mode="nearest") if width > 1 else s_drive
    order = np.argsort(s, kind="stable")
    return s, offset, (s[order], offset[order])


# -- node distances ------------------------------------------------------------------------


@dataclass(frozen=True)
class NodeOptimum:
    """Result of the node-distance optimisation."""

    node_distances: tuple[float, ...]  # [m] the average of the windows' optima
    windows: int
    cost_initial: float  # [m] mean cost over windows at the initial distances
    cost_optimal: float  # [m] mean cost over windows at the averaged optimum
    per_window: FloatArray  # (windows, N) optimal distances


class _Window:
    """One window of the drive: the human's pose, lane and points ahead."""

    def __init__(
        self,
        road: Road,
        drive: Drive,
        cam: LaneSensor,
        lookup: OffsetLookup,
        i0: int,
        window: int,
        heading: FloatArray,
        s_drive: FloatArray,
    ) -> None:
        self.state = VehicleState(
            float(drive.x[i0]), float(drive.y[i0]), float(heading[i0]), 25.0, 0.0
        )
        cam.reset(float(s_drive[i0]))
        self.lane = cam.fit(self.state, i0)
        self.lookup = lookup
        self.hx = drive.x[i0 : i0 + window]
        self.hy = drive.y[i0 : i0 + window]
        self.fitter = G1Fitter()

    def cost(self, distances: FloatArray, kind: str) -> float:
        st = self.state
        geo = lane_geometry(self.lane, 0.0, 0.0, distances)
        if not np.all(np.isfinite(geo.x)):
            return math.inf
        wx, wy = to_world(st.x, st.y, st.yaw, geo.x, geo.y)
        delta = self.lookup(wx, wy)
        wh = st.yaw + geo.heading
        nx, ny = wx - np.sin(wh) * delta, wy + np.cos(wh) * delta
        segs = self.fitter.fit_chain(st.x, st.y, st.yaw, nx.tolist(), ny.tolist(), wh.tolist())
        if isinstance(segs, FitFailure):
            return math.inf
        c, s = math.cos(st.yaw), math.sin(st.yaw)
        smp = sample_chain(segs, 1.0)
        path = PlannedPath(smp.s, smp.x, smp.y, smp.theta, smp.kappa)
        # the human points the path covers (ahead of the origin, before its end)
        ex, ey = math.cos(wh[-1]), math.sin(wh[-1])
        covered = ((self.hx - st.x) * c + (self.hy - st.y) * s >= 0.0) & (
            (self.hx - nx[-1]) * ex + (self.hy - ny[-1]) * ey <= 0.0
        )
        if covered.sum() < 2:
            return math.inf
        hint = 0
        dist = []
        for px, py in zip(self.hx[covered].tolist(), self.hy[covered].tolist(), strict=True):
            hint, _, d = path.locate(px, py, hint)
            dist.append(abs(d))
        e = np.array(dist)
        return float(e.mean() + (e.max() / 1.85 if kind == "authors" else 0.0))


class NodeCost:
    """The node-distance cost of a drive: its windows (module docstring) and the mean over
    them of the fitted-path-to-human distance at given node distances. The objective of
    both the per-window Nelder-Mead (:func:`optimize_nodes`) and the search engine
    (``ldmsim search`` with ``kind = "nodes"``, which ``optimize-nodes`` runs on)."""

    def __init__(
        self,
        road: Road,
        drive: Drive,
        window: int = OPTIMIZE_WINDOW,
        step: int = OPTIMIZE_STEP,
        cost: Literal["paper", "authors"] = "paper",
        sensor: SensorParams | None = None,
        max_windows: int | None = None,
    ) -> None:
        params = sensor or SensorParams()
        check_on_road(road, drive)
        self.view = params.view_range
        self.kind = cost
        cam = LaneSensor(road, params, np.random.default_rng(0))
        lookup = offset_lookup(road, drive)
        heading = drive.heading()
        s_drive, _ = road.to_frenet(drive.x, drive.y)
        starts = [
            i
            for i in range(0, drive.x.size - window, step)
            if s_drive[i] + self.view + 10.0 < road.length
        ]
        if max_windows is not None:
            starts = starts[:max_windows]
        if not starts:
            raise ValueError(f"{drive.source}: the drive is shorter than one window")
        self.windows = [
            _Window(road, drive, cam, lookup, i, window, heading, s_drive) for i in starts
        ]

    def feasible(self, d: FloatArray) -> str:
        """Why ``d`` is no set of node distances here ('' : it is one)."""
        gaps = np.diff(np.concatenate(([0.0], d)))
        if np.any(gaps < 1.0):
            return f"node distances {np.round(d, 3).tolist()} are not 1 m apart and increasing"
        if d[-1] > self.view:
            return f"node distance {d[-1]:.3f} m is beyond the view range {self.view:g} m"
        return ""

    def per_window(self, d: FloatArray) -> list[float]:
        """The cost of each window at ``d`` (inf where the fit fails)."""
        return [w.cost(d, self.kind) for w in self.windows]

    def mean(self, d: FloatArray) -> tuple[float, int]:
        """The mean cost over the windows where the fit succeeds, and how many those are."""
        costs = [c for c in self.per_window(d) if math.isfinite(c)]
        return (float(np.mean(costs)) if costs else math.inf), len(costs)


def optimize_nodes(
    road: Road,
    drive: Drive,
    initial: tuple[float, ...] = OPTIMIZE_INITIAL,
    window: int = OPTIMIZE_WINDOW,
    step: int = OPTIMIZE_STEP,
    cost: Literal["paper", "authors"] = "paper",
    sensor: SensorParams | None = None,
    max_windows: int | None = None,
) -> NodeOptimum:
    """Node distances by the paper's ref. [25] procedure: each window's optimum by
    Nelder-Mead, averaged (module docstring). ``ldmsim optimize-nodes --method
    nelder-mead``; the search engine minimises the mean cost itself."""
    params = sensor or SensorParams()
    x0 = np.array(_nodes(initial, params.view_range))
    nc = NodeCost(road, drive, window, step, cost, params, max_windows)

    def penalised(w: _Window, d: FloatArray) -> float:
        gaps = np.diff(np.concatenate(([0.0], d)))
        if np.any(gaps < 1.0) or d[-1] > nc.view:
            return 1e3 + float(np.sum(np.maximum(1.0 - gaps, 0.0)) + max(d[-1] - nc.view, 0.0))
        return w.cost(d, cost)

    optima = []
    for w in nc.windows:
        res = minimize(
            lambda d, w=w: penalised(w, d),
            x0,
            method="Nelder-Mead",
            options={"xatol": 0.5, "fatol": 1e-4, "maxiter": 400},
        )
        optima.append(res.x)
    per_window = np.array(optima)
    best = per_window.mean(axis=0)
    return NodeOptimum(
        node_distances=tuple(float(v) for v in best),
        windows=len(nc.windows),
        cost_initial=nc.mean(x0)[0],
        cost_optimal=nc.mean(best)[0],
        per_window=per_window,
    )


def check_gains(fits: dict[str, Any], eldm: Any, ref: Any, offsets: str) -> None:
    """A matrix fitted (``fits`` by model, the ELDM's ``eldm``) that no scenario takes
    (an entry beyond ``MAX_GAIN``) is the drive's: its offsets do not follow the road's
    curvature (a mislabelled or mis-scaled camera edge, say). It is named with the drive
    and the columns the offsets came from, not with the scenario that would refuse it."""
    from sim.config.scenario import MAX_GAIN

    matrices = {name: fit.P for name, fit in fits.items()}
    if eldm is not None:
        matrices.update(eldm_left=eldm.P_left, eldm_right=eldm.P_right)
    for name, m in matrices.items():
        big = float(np.max(np.abs(m))) if np.size(m) else 0.0
        if not big <= MAX_GAIN:
            columns = (
                "the lane camera's columns 'lane_left' and 'lane_right'"
                if offsets == "camera" else "the columns 'x' and 'y'"
            )  # fmt: skip
            raise CalibrationError(
                f"{ref.source}: the {name} matrix fitted on this drive has an entry of "
                f"{big:.3g} m per 1/m (a driver's are within {MAX_GAIN:g}): its offsets "
                f"from the lane, from {columns}, do not follow the road's curvature; check "
                "their sign, unit and which edge each names"
            )

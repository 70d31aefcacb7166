"""Rebuilding the road of a recorded drive: ``ldmsim map from-drive DRIVE -o DIR``.

A drive (``ldmsim-drive/1``: positions, speed, yaw rate, the lane camera's edges) becomes
a map folder (``map.toml``, ``alignment.toml``, OpenDRIVE, SUMO net with the opposite
lane) and a closed-loop scenario beside it. The steps:

1. **The car's path.** Dead reckoning from speed and yaw rate (smooth, no GPS noise, but
   drifting) is laid onto the GPS track by a rigid fit (rotation + translation, Kabsch);
   the remaining difference, GPS noise plus the drift, is smoothed over ``gps_smoothing``
   metres (Gaussian sigma) and added back. 1.5 m of GPS noise leaves about 0.1 m.
2. **The mid-lane**: the car's position plus the camera's lane centre
   ``(lane_left + lane_right) / 2`` across the car (the camera is taken to sit at the rear
   axle: its offset along the car is not in the drive), lost-lane samples bridged by
   interpolation, smoothed over ``lane_smoothing`` metres.
3. **The lane width**: the median of ``lane_left - lane_right`` over the valid samples (a
   map has one width); the road's centre line (the map's reference line) is the mid-lane
   moved half a width to the left.
4. **The alignment**: arcs of ``element_length`` metres whose curvatures carry the
   centre line's heading from knot to knot (the heading is exact at every knot, so the
   chain does not drift from the polyline), then the usual OpenDRIVE -> netconvert chain.
5. **Its own check.** A drive whose path crosses or runs back over itself (a lap and
   more) is refused before anything is built: one road cannot be both. The built road is
   measured against the GPS track (each fix's distance from the rebuilt lane's centre,
   the first and last 50 m left out): beyond ``TRACK_REFUSE`` (95th percentile) it is
   refused, beyond ``TRACK_WARN`` it is built with a warning; the figures go to
   ``from_drive.json`` and ``ldmsim map from-drive`` prints them. (GPS of 1.5 m leaves a
   95th percentile near 2.5 m; a 1 km GPS step or a speed in the wrong unit, tens to
   hundreds of metres.)
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.config.errors import MapError
from sim.config.tomlio import dumps_toml
from sim.world.geo import LOCAL_PROJECTION

FloatArray = NDArray[np.float64]
MIN_LENGTH = 400.0  # [m] a rebuilt road shorter than this cannot host a 150 m preview run
TRACK_WARN = 4.0  # [m] 95th percentile of the GPS fixes' distance from the rebuilt lane
TRACK_REFUSE = 10.0  # [m] ... beyond which the rebuilt road is not the drive's
OVERLAP_GAP = 60.0  # [m] along the road: points this far apart must not meet


def _overlap(x: FloatArray, y: FloatArray, reach: float) -> tuple[float, float] | None:
    """Two stations [m] of a 1 m polyline that come within ``reach`` of each other while
    ``OVERLAP_GAP`` or more apart along it (the path crosses or runs back over itself)."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(np.column_stack([x, y])).query_pairs(reach, output_type="ndarray")
    if pairs.size == 0:
        return None
    far = np.abs(pairs[:, 0] - pairs[:, 1]) >= OVERLAP_GAP
    if not far.any():
        return None
    i, j = sorted(pairs[far][0].tolist())
    return float(i), float(j)


def track_fit(drive: object, net: Path) -> dict[str, float]:
    """How far the drive's GPS fixes are from the rebuilt lane's centre [m]."""
    from sim.world.road import Road

    road = Road.from_net(net, cache=False)
    s, d = road.to_frenet(drive.x, drive.y)  # type: ignore[attr-defined]
    inside = (s > 50.0) & (s < road.length - 50.0)
    off = np.abs(d[inside]) if inside.any() else np.abs(d)
    return {
        "median_m": float(np.median(off)),
        "p95_m": float(np.percentile(off, 95.0)),
        "max_m": float(off.max()),
        "road_length_m": float(road.length),
    }


def _dead_reckoning(t: FloatArray, v: FloatArray, r: FloatArray) -> tuple[FloatArray, ...]:
    from scipy.integrate import cumulative_trapezoid

    psi = cumulative_trapezoid(r, t, initial=0.0)
    x = cumulative_trapezoid(v * np.cos(psi), t, initial=0.0)
    y = cumulative_trapezoid(v * np.sin(psi), t, initial=0.0)
    return x, y, psi


def car_path(
    t: FloatArray,
    x: FloatArray,
    y: FloatArray,
    speed: FloatArray,
    yaw_rate: FloatArray,
    gps_smoothing: float = 150.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The car's path (x, y, heading) from dead reckoning corrected by the GPS track."""
    from scipy.ndimage import gaussian_filter1d

    dx, dy, psi = _dead_reckoning(t, speed, yaw_rate)
    # rigid fit of the dead-reckoned path onto the GPS (Kabsch in 2-D)
    a = np.column_stack([dx - dx.mean(), dy - dy.mean()])
    b = np.column_stack([x - x.mean(), y - y.mean()])
    u, _, vt = np.linalg.svd(a.T @ b)
    rot = (u @ vt).T
    if np.linalg.det(rot) < 0:
        raise MapError(
            "the dead-reckoned path is a mirror image of the GPS track: check the yaw rate's "
            "sign, or whether x and y (latitude and longitude) are swapped"
        )
    fit = a @ rot.T + np.array([x.mean(), y.mean()])
    angle = math.atan2(rot[1, 0], rot[0, 0])
    # what is left: GPS noise and the slow drift of the dead reckoning, smoothed by distance
    step = max(float(np.median(speed[1:] * np.diff(t))), 1e-3)  # [m] per sample
    sigma = gps_smoothing / step
    ex = gaussian_filter1d(x - fit[:, 0], sigma, mode="nearest")
    ey = gaussian_filter1d(y - fit[:, 1], sigma, mode="nearest")
    px, py = fit[:, 0] + ex, fit[:, 1] + ey
    return px, py, psi + angle


def _extended(v: FloatArray, pad: int) -> FloatArray:
    """``v`` continued linearly for ``pad`` samples at each end (slope over 10 samples)."""
    k = min(10, v.size - 1)
    head = v[0] - (v[k] - v[0]) / k * np.arange(pad, 0, -1)
    tail = v[-1] + (v[-1] - v[-1 - k]) / k * np.arange(1, pad + 1)
    return np.concatenate((head, v, tail))


#: what a rebuilt road's map.toml says of itself (build.refuse_others_map)
REBUILT = "rebuilt by `ldmsim map from-drive"


def rebuild(
    drive_path: str | Path,
    folder: str | Path,
    name: str | None = None,
    gps_smoothing: float = 150.0,
    lane_smoothing: float = 10.0,
    element_length: float = 2.0,
) -> Path:
    """Write the map folder of ``drive_path``'s road and build its net; returns the net."""
    from scipy.ndimage import gaussian_filter1d

    from sim.config import drive_file
    from sim.mapbuild.build import build, refuse_others_map
    from sim.world import alignment as alignment_io
    from sim.world.alignment import Alignment, Element

    drive = drive_file.load_checked(drive_path)
    c = drive.columns
    root = Path(folder)
    refuse_others_map(root, REBUILT, "map from-drive")
    name = name or root.name.replace("-", "_") or "drive"
    t, speed, yaw_rate = c["t"], c["speed"], c["yaw_rate"]
    if float(np.median(speed)) < 1.0:
        raise MapError(f"{drive.source}: the car hardly moves (median speed < 1 m/s)")
    try:
        px, py, heading = car_path(t, drive.x, drive.y, speed, yaw_rate, gps_smoothing)
    except MapError as exc:  # say which drive
        raise MapError(f"{drive.source}: {exc}") from None
    valid = c["lane_valid"] > 0.5 if "lane_valid" in c else np.ones(t.size, dtype=bool)
    if valid.sum() < 10:
        raise MapError(f"{drive.source}: the lane camera sees the lane in too few samples")
    idx = np.arange(t.size)
    centre = 0.5 * (c["lane_left"] + c["lane_right"])
    y_mid = np.interp(idx, idx[valid], centre[valid])
    width = _lane_width(drive.source, c, valid)
    mx, my = px - np.sin(heading) * y_mid, py + np.cos(heading) * y_mid
    # resample the mid-lane by distance, smooth, move half a width left: the centre line
    seg = np.hypot(np.diff(mx), np.diff(my))
    keep = np.concatenate(([True], seg > 1e-6))
    mx, my = mx[keep], my[keep]
    s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(mx), np.diff(my)))))
    if s[-1] < MIN_LENGTH:
        raise MapError(f"{drive.source}: the drive covers {s[-1]:.0f} m; at least {MIN_LENGTH:g} m")
    grid = np.arange(0.0, s[-1], 1.0)
    met = _overlap(np.interp(grid, s, mx), np.interp(grid, s, my), max(width, 2.0))
    if met is not None:
        raise MapError(
            f"{drive.source}: the drive's path comes back over itself (at {met[0]:.0f} m and "
            f"{met[1]:.0f} m along it): one road cannot be both; cut the drive before that"
        )
    # the ends extended straight by three filter widths, so the filter does not bend them
    pad = int(3 * lane_smoothing) + 1
    gx = _extended(np.interp(grid, s, mx), pad)
    gy = _extended(np.interp(grid, s, my), pad)
    gx = gaussian_filter1d(gx, lane_smoothing, mode="nearest")[pad:-pad]
    gy = gaussian_filter1d(gy, lane_smoothing, mode="nearest")[pad:-pad]
    h = np.unwrap(np.arctan2(np.gradient(gy), np.gradient(gx)))
    cx, cy = gx - np.sin(h) * width / 2.0, gy + np.cos(h) * width / 2.0
    # the centre line as arcs between knots every element_length metres
    cs = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(cx), np.diff(cy)))))
    knots = np.arange(0.0, cs[-1], element_length)
    kx, ky = np.interp(knots, cs, cx), np.interp(knots, cs, cy)
    kh = np.unwrap(np.arctan2(np.gradient(ky), np.gradient(kx)))
    elements: list[Element] = []
    x0, y0, h0, s0 = float(kx[0]), float(ky[0]), float(kh[0]), 0.0
    for k in range(knots.size - 1):
        length = float(math.hypot(kx[k + 1] - kx[k], ky[k + 1] - ky[k]))
        curv = float(kh[k + 1] - kh[k]) / length
        if abs(curv) < 1e-9:
            e = Element("line", s0, x0, y0, h0, length)
        else:
            e = Element("arc", s0, x0, y0, h0, length, curv, curv)
        elements.append(e)
        x0, y0, h0 = e.end_pose()
        s0 += length
    peak = max(abs(e.curv_start) for e in elements)
    projection = _projection(drive_path)
    align = Alignment(name, projection, tuple(elements), max_abs_curvature=max(0.005, 1.2 * peak))
    root.mkdir(parents=True, exist_ok=True)
    note = (
        f"The road of the drive {Path(drive.source).name}, {REBUILT}`\n"
        "(sim/mapbuild/from_drive.py): mid-lane from pose + the lane camera, one lane width."
    )
    table = {"name": name, "lane_width": round(width, 3), "edge_length": 500.0}
    table["curve_resolution"] = 1.0
    (root / "map.toml").write_text(dumps_toml({"map": table}, note), encoding="utf-8")
    (root / "alignment.toml").write_text(alignment_io.dumps(align, note))
    net = build(root)
    fit = track_fit(drive, net)
    fit["drive_length_m"] = float(s[-1])
    (root / "from_drive.json").write_text(json.dumps(fit, indent=2) + "\n")
    if fit["p95_m"] > TRACK_REFUSE:
        raise MapError(
            f"{drive.source}: the rebuilt road is {fit['p95_m']:.1f} m from the GPS track (95th "
            f"percentile; at most {TRACK_REFUSE:g} m): a GPS jump, or speed or yaw rate in "
            "the wrong unit? (the map folder is left for a look)"
        )
    _write_scenario(root, net)
    return net


def _projection(drive_path: str | Path) -> str:
    import pyarrow.parquet as pq

    meta = pq.read_schema(drive_path).metadata or {}
    proj = str(meta.get(b"ldmsim.projection", b"").decode())
    if proj.startswith("+proj"):
        return proj
    return LOCAL_PROJECTION


def _write_scenario(root: Path, net: Path) -> Path:
    """A closed-loop scenario on the rebuilt road: the mid-lane baseline at 25 m/s."""
    path = root / "midlane_pure_pursuit.toml"
    note = (
        "The mid-lane baseline on the road rebuilt from a drive (ldmsim map from-drive).\n"
        "Calibrate an LDM on the drive (ldmsim calibrate DRIVE --map NET) and set\n"
        '[planner] kind = "ldm", params = "..." to run it here.'
    )
    scenario = {
        "name": f"{root.name}_midlane",
        "seed": 0,
        "route": {"map": net.name},
        "speed": {"value": 25.0},
        "planner": {"kind": "midlane"},
        "controller": {"kind": "pure_pursuit"},
    }
    path.write_text(dumps_toml(scenario, note), encoding="utf-8")
    return path


def _lane_width(source: str, c: Any, valid: Any) -> float:
    """The drive's lane width [m]: the median of ``lane_left - lane_right`` where the camera
    sees the lane, within the widths a map takes (map.toml's ``[map] lane_width``: the
    drive is named, not a map.toml the user never wrote)."""
    from sim.mapbuild.build import MapConfig

    width = float(np.median((c["lane_left"] - c["lane_right"])[valid]))
    meta = MapConfig.model_fields["lane_width"].metadata
    lo = next(m.ge for m in meta if getattr(m, "ge", None) is not None)
    hi = next(m.le for m in meta if getattr(m, "le", None) is not None)
    if not lo <= width <= hi:
        raise MapError(
            f"{source}: its lane is {width:.2f} m wide (the median of lane_left - lane_right "
            f"where the camera sees it); a map's lane is {lo:g}-{hi:g} m"
        )
    return width


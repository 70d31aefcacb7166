"""Road geometry of one driving direction, read from a SUMO net with sumolib.

``Road.from_net(net, direction)`` gives the ego lane's centre line as aligned arrays
(``s``, ``x``, ``y``, ``heading``, ``curvature``), the lane width, both lane borders and
the opposite lane, with a vectorised Frenet frame (``to_frenet`` / ``to_xy``).

Conventions: ``s`` is arc length along the ego lane's centre line from the start of the
route in the driving direction; ``d`` is the signed lateral offset, positive to the
left; heading is counter-clockwise from +x; curvature is positive in left curves. The
left border is the road's centre line (towards the oncoming lane), the right border the
road edge.

Curvature. Where the map's ``<name>.map.json`` and ``alignment.toml`` stand beside the
net, curvature is exact: each lane point is projected onto the alignment's reference
line (station ``s_ref``, offset ``d_ref``) and the lane, an offset curve, has curvature
``kappa_ref / (1 - kappa_ref * d_ref)`` (sign flipped when driving against the
reference direction). Otherwise it is estimated from the net's vertices: the lane is
resampled every metre and the heading is differentiated with a Savitzky-Golay filter
(second order, 21 m window), which keeps a 0.5 % error on a 50 m arc and removes the
jitter of rounded coordinates.

The road of a net is cached (``$LDMSIM_CACHE`` or ``~/.cache/ldmsim``), keyed by the
contents of the net, its metadata and alignment.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.defaults import cache_root
from sim.config import map_meta
from sim.config.drive_file import Drive
from sim.config.errors import AlignmentError, DriveError, RoadError
from sim.world import alignment as alignment_io
from sim.world.netroute import DIRECTIONS, LaneChange, RouteSpec, find_route, lane_shape
from sim.world.polyline import Polyline, resample

FloatArray = NDArray[np.float64]
STATION_SPACING = 1.0  # [m] resampling of the lane centre line
MAX_ROUTE_LENGTH = 1_000_000.0  # [m] a route longer than 1000 km is a typo (8 bytes a metre)
_SAVGOL_WINDOW = 21  # [samples] of STATION_SPACING
# v6: the centre line's clearance; v7: 0 in tight turns; v8: lanes followed through merges;
# v9, v10: lane changes on a quintic smoothstep, their bend in the curvature
# v11: the lane's real width along a route from map.json's lane_widths; v12: lane changes
# sized by the lane's speed
_CACHE_VERSION = "road-v13"


@dataclass(frozen=True)
class CurveRange:
    """An evaluation curve as a station range of this road's ``s`` [m]."""

    number: int
    name: str
    s_start: float  # [m]
    s_end: float  # [m]


LOADED_ROADS = 8  # roads a process keeps in memory (the oldest goes first)
_LOADED: dict[tuple[Any, ...], Road] = {}


def _stamp(path: Path) -> tuple[int, ...]:
    """A file's identity and version: inode, size, modification and change times (zeros
    when it does not exist)."""
    try:
        st = path.stat()
    except OSError:
        return 0, 0, 0, 0
    return st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns


def _folder_stamp(folder: Path) -> tuple[Any, ...]:
    """The stamps of the files in a map's folder (its metadata, alignment, ...)."""
    try:
        names = sorted(e.name for e in os.scandir(folder) if e.is_file())
    except OSError:
        return ()
    return tuple((n, *_stamp(folder / n)) for n in names)


def _freeze(obj: Any) -> None:
    """Make the arrays of a road (and of its centre line) read-only: a run that wrote into
    one would change the road of every later run that shares it."""
    for value in vars(obj).values():
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
        elif hasattr(value, "__dataclass_fields__"):
            _freeze(value)


@dataclass(frozen=True)
class Road:
    """One driving direction of a two-lane road."""

    direction: str
    lane_width: float  # [m]
    centre: Polyline
    heading: FloatArray  # [rad] along the centre line, unwrapped
    curvature: FloatArray  # [1/m]
    opposite_x: FloatArray  # [m] opposite lane's centre line, ordered along this s
    opposite_y: FloatArray  # [m]
    curves: tuple[CurveRange, ...]
    curvature_source: str  # "alignment" or "vertices"
    source: str
    edges: tuple[str, ...] = ()  # SUMO edge ids of this direction, in driving order
    opposite_edges: tuple[str, ...] = ()  # ... of the other direction, in its driving order
    half_width: FloatArray | None = None  # [m] half the lane's width at each station
    lanes: tuple[int, ...] = ()  # SUMO lane index of the ego lane on each edge
    edge_lengths: tuple[float, ...] = ()  # [m]
    left_kind: str = "oncoming"  # what the left border borders: oncoming, same_direction, none
    opposite_lengths: tuple[float, ...] = ()  # [m] of the opposite edges
    #: where the ego's lane ends and the route changes lanes (stations of this road)
    lane_changes: tuple[LaneChange, ...] = ()

    def __post_init__(self) -> None:
        if self.half_width is None:
            object.__setattr__(self, "half_width", np.full(self.s.size, 0.5 * self.lane_width))

    @property
    def halves(self) -> FloatArray:
        """Half the lane width at each station [m]."""
        assert self.half_width is not None
        return self.half_width

    def lane_rows(self) -> FloatArray:
        """Per centre-line station: half the lane's width [m] and whether its right border
        is the road's edge (1: the ego lane is the edge's rightmost, SUMO index 0; 0: a lane
        of the same direction lies beyond it), rows of ``(2, n)``. Where the ego changes
        edges is placed by the edges' lengths, scaled to the route's (junction-internal
        lanes between them are short)."""
        edge = np.ones(self.s.size)
        if self.lanes and any(self.lanes) and len(self.edge_lengths) == len(self.lanes):
            ends = np.cumsum(self.edge_lengths)
            ends = ends * (self.length / ends[-1]) if ends[-1] > 0.0 else ends
            on = np.minimum(np.searchsorted(ends, self.s, side="right"), len(self.lanes) - 1)
            edge = (np.asarray(self.lanes)[on] == 0).astype(float)
        return np.stack([self.halves, edge])

    def half_width_at(self, s: ArrayLike) -> FloatArray:
        """Half the lane width at stations ``s`` [m]."""
        return np.asarray(np.interp(np.asarray(s, dtype=float), self.s, self.halves), float)

    # -- arrays ------------------------------------------------------------------------
    @property
    def s(self) -> FloatArray:
        """Stations of the centre-line samples [m]."""
        return self.centre.s

    @property
    def x(self) -> FloatArray:
        """Centre-line x [m]."""
        return self.centre.x

    @property
    def y(self) -> FloatArray:
        """Centre-line y [m]."""
        return self.centre.y

    @property
    def length(self) -> float:
        """Length of the lane centre line [m]."""
        return self.centre.length

    def left_border(self) -> tuple[FloatArray, FloatArray]:
        """The left lane border (the road's centre line), sampled at ``s``."""
        return self.centre.to_xy(self.s, self.halves)

    def right_border(self) -> tuple[FloatArray, FloatArray]:
        """The right lane border (the road edge), sampled at ``s``."""
        return self.centre.to_xy(self.s, -self.halves)

    # -- Frenet ------------------------------------------------------------------------
    def to_frenet(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Station ``s`` [m] and lateral offset ``d`` [m, left positive] of world points."""
        return self.centre.to_frenet(x, y)

    def to_frenet_track(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """:meth:`to_frenet` of the points of a track, each near the last (the same
        answer, faster: :meth:`sim.world.polyline.Polyline.to_frenet_track`)."""
        return self.centre.to_frenet_track(x, y)

    def to_xy(self, s: ArrayLike, d: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """World position of Frenet points (``s`` clipped to the road)."""
        return self.centre.to_xy(s, d)

    def heading_at(self, s: ArrayLike) -> FloatArray:
        """Lane heading at stations ``s`` [rad]."""
        return np.asarray(np.interp(np.asarray(s, dtype=float), self.s, self.heading), float)

    def curvature_at(self, s: ArrayLike) -> FloatArray:
        """Lane centre-line curvature at stations ``s`` [1/m]."""
        return np.asarray(np.interp(np.asarray(s, dtype=float), self.s, self.curvature), float)

    def curve(self, number: int) -> CurveRange:
        """The evaluation curve with this number."""
        for c in self.curves:
            if c.number == number:
                return c
        have = sorted(c.number for c in self.curves)
        raise RoadError(f"{self.source}: no evaluation curve {number}; it has {have or 'none'}")

    # -- construction ------------------------------------------------------------------
    @classmethod
    def from_net(
        cls,
        net: str | Path,
        direction: str = "forward",
        cache: bool = True,
        route: RouteSpec | None = None,
    ) -> Road:
        """Read the road of one route and lane from a SUMO net (and its metadata if any).

        Parameters
        ----------
        net : path
            Any ``.net.xml``: made by ``ldmsim map build``, ``map import`` or plain
            netconvert (see :mod:`sim.world.netroute` for how the route is found).
        direction : {"forward", "backward"}
            ``forward`` drives in the direction of increasing reference station (on the
            M62: Dunaujvaros to Szekesfehervar).
        cache : bool
            Use and fill the on-disk cache (and the roads this process has read).
        route : RouteSpec, optional
            Edges, end edges or lane named by the scenario (overrides ``direction``'s).
        """
        spec = route or RouteSpec(direction=direction)
        direction = spec.direction
        path = Path(net)
        if direction not in DIRECTIONS:
            raise RoadError(
                f"{path}: direction {direction!r} is not one of {list(DIRECTIONS)}"
            )
        if not path.is_file():
            raise RoadError(f"{path}: net file not found")
        meta_path = map_meta.meta_path(path)
        # the roads this process has read, while their files are unchanged (sweep workers
        # run many scenarios on a few roads)
        if not cache:  # no cache at all: read and build it now
            return cls._load(path, spec, meta_path, cache)
        memo: tuple[Any, ...] = (str(path.resolve()), spec.key(), *_stamp(path))
        memo += _folder_stamp(path.parent)  # the metadata and the shape it names beside it
        known = _LOADED.get(memo)
        if known is not None:
            return known
        road = cls._load(path, spec, meta_path, cache)
        _freeze(road)  # shared by every run of this process from now on
        _LOADED[memo] = road
        while len(_LOADED) > LOADED_ROADS:
            _LOADED.pop(next(iter(_LOADED)))
        return road

    @classmethod
    def _load(cls, path: Path, spec: RouteSpec, meta_path: Path, cache: bool) -> Road:
        direction = spec.direction
        meta: dict[str, Any] | None = None
        align_path: Path | None = None
        digest = hashlib.sha256(_CACHE_VERSION.encode() + spec.key().encode())
        digest.update(path.read_bytes())
        if meta_path.is_file():
            raw = meta_path.read_bytes()
            digest.update(raw)
            try:
                meta = map_meta.parse(raw, meta_path)
            except map_meta.MapMetaError as exc:
                raise RoadError(str(exc)) from None
            align_path = map_meta.alignment_of(path, meta)
            if align_path is not None:
                digest.update(align_path.read_bytes())
        key = digest.hexdigest()[:24]
        cache_file = cache_root() / f"{key}.npz"
        if cache and cache_file.is_file():
            try:
                return cls._from_npz(cache_file, direction, str(path))
            except (OSError, ValueError, KeyError):
                pass  # a stale or broken cache entry is rebuilt
        road = cls._build(path, spec, meta, align_path)
        if cache:
            road._save_npz(cache_file)
        return road

    @classmethod
    def _build(
        cls,
        path: Path,
        spec: RouteSpec,
        meta: dict[str, Any] | None,
        align_path: Path | None,
    ) -> Road:
        import sumolib  # the only module of ldmsim that reads nets

        try:
            net = sumolib.net.readNet(str(path), withInternal=True)
        except Exception as exc:  # sumolib raises anything from xml.sax to KeyError
            raise RoadError(
                f"{path}: not a readable SUMO net ({type(exc).__name__}: {exc})"
            ) from None
        ego_ids, other_ids = find_route(net, spec, meta, path)
        lane = lane_shape(net, ego_ids, other_ids, spec.lane, path)
        bad = ~(np.isfinite(lane.x) & np.isfinite(lane.y))
        if bad.any():
            raise RoadError(f"{path}: the route's lane shape has non-finite points")
        if not np.all(np.isfinite(lane.width)) or lane.width.min() <= 0.5:
            raise RoadError(
                f"{path}: the route's lane width {lane.width.min():g} m is not a lane "
                "(allowed: more than 0.5 m)"
            )
        total = float(np.sum(np.hypot(np.diff(lane.x), np.diff(lane.y))))
        if total > MAX_ROUTE_LENGTH:  # before the stations are made: 1 m each
            raise RoadError(
                f"{path}: the route's lane is {total / 1000.0:.0f} km long, more than "
                f"{MAX_ROUTE_LENGTH / 1000.0:.0f} km (a length or coordinate typo?)"
            )
        x, y, ds = resample(lane.x, lane.y, STATION_SPACING)
        if x.size < 3:
            raise RoadError(f"{path}: the route is {ds * (x.size - 1):.1f} m long: too short")
        centre = Polyline(x, y, ds)
        half = 0.5 * _along(lane.x, lane.y, lane.width, x.size)
        widths = (meta or {}).get("lane_widths")
        if isinstance(widths, dict) and spec.edges is None and spec.from_edge is None:
            half = _real_halves(widths.get(spec.direction), centre, half, path)
        heading = centre.heading()
        turn = np.abs(np.diff(heading))
        if turn.size and turn.max() > 1.0:  # [rad] per metre: the shape doubles back
            at = float(centre.s[int(np.argmax(turn))])
            raise RoadError(
                f"{path}: the route's lane shape turns back on itself at station {at:.0f} m"
            )
        source = "vertices"
        curvature = _vertex_curvature(heading, ds)
        curves: tuple[CurveRange, ...] = ()
        if align_path is not None:
            try:
                align = alignment_io.load(align_path)
            except AlignmentError as exc:
                raise RoadError(str(exc)) from None
            ref = alignment_io.reference_polyline(align)
            s_ref, d_ref = ref.to_frenet(x, y)
            k_ref = align.curvature_at(s_ref)
            same_way = np.cos(heading - np.interp(s_ref, ref.s, ref.heading())) > 0.0
            sign = np.where(same_way, 1.0, -1.0)
            curvature = sign * k_ref / (1.0 - k_ref * d_ref)
            for change in lane.changes:  # the lane change's own S: the offset's rate
                curvature = _with_offset_rate(curvature, s_ref, d_ref, sign, change, centre)
            source = "alignment"
            if meta is not None:
                curves = _curve_ranges(meta, ref, centre)
        return cls(
            spec.direction,
            float(np.median(lane.width)),
            centre,
            heading,
            np.asarray(curvature, float),
            lane.left_x,
            lane.left_y,
            curves,
            source,
            str(path),
            lane.edges,
            lane.opposite_edges,
            half,
            lane.lanes,
            lane.edge_lengths,
            lane.left_kind,
            lane.opposite_lengths,
            _on_centre(lane, centre),
        )

    @classmethod
    def from_centre(
        cls,
        x: ArrayLike,
        y: ArrayLike,
        lane_width: float,
        opposite: tuple[FloatArray, FloatArray],
        source: str,
    ) -> Road:
        """A one-lane-each-way road straight from the ego lane's centre line (no net, no
        netconvert): resampled every ``STATION_SPACING`` metres, its heading and its
        curvature from the vertices as :meth:`from_net` takes them; ``opposite`` the
        oncoming lane's centre line, ordered along this lane."""
        xs, ys, ds = resample(x, y, STATION_SPACING)
        if xs.size < 3:
            raise RoadError(f"{source}: the lane is {ds * (xs.size - 1):.1f} m long: too short")
        centre = Polyline(xs, ys, ds)
        heading = centre.heading()
        return cls(
            "forward", float(lane_width), centre, heading, _vertex_curvature(heading, ds),
            np.asarray(opposite[0], float), np.asarray(opposite[1], float), (), "vertices",
            source,
        )  # fmt: skip

    def _save_npz(self, file: Path) -> None:
        file.parent.mkdir(parents=True, exist_ok=True)
        tmp = file.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez(
            tmp,
            x=self.x,
            y=self.y,
            ds=self.centre.ds,
            heading=self.heading,
            curvature=self.curvature,
            opposite_x=self.opposite_x,
            opposite_y=self.opposite_y,
            lane_width=self.lane_width,
            curvature_source=self.curvature_source,
            curves=json.dumps([c.__dict__ for c in self.curves]),
            edges=json.dumps([list(self.edges), list(self.opposite_edges)]),
            half_width=self.halves,
            clearance=self.centre.clearance(),  # the track projection's, computed once
            lanes=json.dumps(
                [
                    list(self.lanes),
                    list(self.edge_lengths),
                    self.left_kind,
                    list(self.opposite_lengths),
                ]
            ),
            lane_changes=json.dumps([c.__dict__ for c in self.lane_changes]),
        )
        os.replace(tmp, file)

    @classmethod
    def _from_npz(cls, file: Path, direction: str, source: str) -> Road:
        with np.load(file) as z:
            curves = tuple(CurveRange(**c) for c in json.loads(str(z["curves"])))
            edges, opposite = json.loads(str(z["edges"]))
            lanes, lengths, left_kind, opposite_lengths = json.loads(str(z["lanes"]))
            return cls(
                direction,
                float(z["lane_width"]),
                Polyline(z["x"], z["y"], float(z["ds"]), z["clearance"]),
                z["heading"],
                z["curvature"],
                z["opposite_x"],
                z["opposite_y"],
                curves,
                str(z["curvature_source"]),
                source,
                tuple(edges),
                tuple(opposite),
                np.asarray(z["half_width"], dtype=float),
                tuple(lanes),
                tuple(lengths),
                str(left_kind),
                tuple(opposite_lengths),
                tuple(LaneChange(**c) for c in json.loads(str(z["lane_changes"]))),
            )


def _vertex_curvature(heading: FloatArray, ds: float) -> FloatArray:
    """The curvature [1/m] of a centre line from its stations' headings: their derivative
    through a Savitzky-Golay filter (the vertices of a net's shape are noisy)."""
    from scipy.signal import savgol_filter  # heavy: only when a road is built

    n = heading.size
    window = min(_SAVGOL_WINDOW, n - (1 - n % 2))
    if window > 2:
        return np.asarray(savgol_filter(heading, window, 2, deriv=1, delta=ds, mode="interp"))
    return np.asarray(np.gradient(heading, ds))


def _on_centre(lane: Any, centre: Polyline) -> tuple[LaneChange, ...]:
    """The lane shape's lane changes at the resampled centre line's stations (its length
    over the shape's)."""
    total = float(np.sum(np.hypot(np.diff(lane.x), np.diff(lane.y))))
    scale = float(centre.s[-1]) / total if total > 0.0 else 1.0
    return tuple(
        LaneChange(
            c.s_start * scale, c.s_end * scale, c.edge, c.from_lane, c.to_lane, c.needed
        )
        for c in lane.changes
    )


def _with_offset_rate(
    curvature: FloatArray, s_ref: FloatArray, d_ref: FloatArray, sign: FloatArray,
    change: Any, centre: Polyline,
) -> FloatArray:  # fmt: skip
    """The curvature inside a lane change with the offset's own bend: ``d''`` of the
    centre's offset from the reference line (to first order in ``d'``), smoothed as the
    vertex curvature is; unchanged outside it (the alignment's curvature stays exact)."""
    total = float(centre.s[-1])
    if total <= 0.0:
        return curvature
    # the offset's bend from a wider stretch (no filter edge inside the change), applied
    # on the change itself: the smoothstep's bend is zero at both its ends
    wide = (centre.s >= change.s_start - 40.0) & (centre.s <= change.s_end + 40.0)
    if wide.sum() < _SAVGOL_WINDOW:
        return curvature
    from scipy.signal import savgol_filter

    idx = np.flatnonzero(wide)
    ds = float(np.median(np.diff(s_ref[idx]))) or 1.0
    d2 = savgol_filter(d_ref[idx], _SAVGOL_WINDOW, 3, deriv=2, delta=ds, mode="interp")
    inside = (centre.s[idx] >= change.s_start) & (centre.s[idx] <= change.s_end)
    out = curvature.copy()
    at = idx[inside]
    out[at] = curvature[at] + sign[at] * d2[inside]
    return out


def _along(x: FloatArray, y: FloatArray, values: FloatArray, n: int) -> FloatArray:
    """``values`` at the points ``(x, y)`` at ``n`` stations equally spaced along them, as
    :func:`sim.world.polyline.resample` spaces them."""
    seg = np.hypot(np.diff(x), np.diff(y))
    keep = np.concatenate(([True], seg > 1e-9))
    xs, ys, vs = x[keep], y[keep], values[keep]
    s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(xs), np.diff(ys)))))
    return np.asarray(np.interp(np.linspace(0.0, s[-1], n), s, vs), dtype=float)


def _curve_ranges(meta: dict[str, Any], ref: Polyline, centre: Polyline) -> tuple[CurveRange, ...]:
    out = []
    curves = meta.get("curves", [])
    if not isinstance(curves, list):
        raise RoadError("the map metadata's 'curves' must be a list")
    for i, c in enumerate(curves):
        ok = (
            isinstance(c, dict)
            and isinstance(c.get("number"), int)
            and all(
                isinstance(c.get(k), (int, float)) and math.isfinite(c[k])
                for k in ("s_start", "s_end")
            )
        )
        if not ok:
            raise RoadError(
                f"the map metadata's curves[{i}] needs an integer 'number' and finite "
                "'s_start', 's_end' [m]"
            )
        x, y = ref.to_xy(np.array([c["s_start"], c["s_end"]], float), 0.0)
        s, _ = centre.to_frenet(x, y)
        a, b = sorted((float(s[0]), float(s[1])))
        out.append(CurveRange(int(c["number"]), str(c.get("name", c["number"])), a, b))
    return tuple(sorted(out, key=lambda c: c.s_start))


OffsetLookup = Callable[[FloatArray, FloatArray], FloatArray]


MAX_DRIVE_OFFSET = 20.0  # [m] a drive's positions are at most this far from its road


def check_on_road(road: Road, drive: Drive, max_offset: float = MAX_DRIVE_OFFSET) -> None:
    """A drive's positions are on the road (within ``max_offset`` of the lane centre);
    otherwise a :class:`DriveError` naming the drive file, the row and what it looks like."""
    if (
        np.abs(drive.x).max() <= 180.0
        and np.abs(drive.y).max() <= 90.0
        and float(np.hypot(road.x, road.y).min()) > 1000.0
    ):
        raise DriveError(
            f"{drive.source}: columns 'x', 'y' look like degrees (longitude, latitude), not "
            f"metres in the map's frame of {Path(road.source).name}"
        )
    s, d = road.to_frenet(drive.x, drive.y)
    back_x, back_y = road.to_xy(s, d)  # points past either end do not map back onto it
    off = np.maximum(np.abs(d), np.hypot(back_x - drive.x, back_y - drive.y))
    far = np.flatnonzero(~(off <= max_offset))
    if far.size:
        i = int(far[0])
        where = f"{off[i]:.0f} m from the lane"
        raise DriveError(
            f"{drive.source}: row {i} (x = {drive.x[i]:.1f}, y = {drive.y[i]:.1f}) is {where} of "
            f"{Path(road.source).name} ({far.size} rows off it; allowed {max_offset:g} m): "
            "wrong map, wrong direction or wrong units"
        )


def offset_lookup(road: Road, drive: Drive) -> OffsetLookup:
    """``lookup(x, y)``: the drive's lateral offset relative to world points on the road.

    For each query point, the drive's Frenet offset at the point's station minus the point's
    own offset: the signed distance, across the lane, from the point to the drive.
    """
    s_h, d_h = road.to_frenet(drive.x, drive.y)
    order = np.argsort(s_h)
    s_h, d_h = s_h[order], d_h[order]

    def lookup(x: FloatArray, y: FloatArray) -> FloatArray:
        s, d = road.to_frenet(x, y)
        return np.asarray(np.interp(s, s_h, d_h) - d, dtype=float)

    return lookup


def scenario_road(net: str | Path, route: Any) -> Road:
    """The road of a scenario's ``[route]`` (a :class:`sim.config.world.RouteConfig`)."""
    direction, edges, from_edge, to_edge, lane = route.spec()
    spec = RouteSpec(direction, edges, from_edge, to_edge, lane)
    return Road.from_net(net, direction, route=spec)


def _real_halves(points: Any, centre: Polyline, half: FloatArray, path: Path) -> FloatArray:
    """Half the lane's width at the centre line's stations from map.json's ``lane_widths``
    points ``[[x, y, width], ...]`` along the route (each projected onto the centre line;
    ``half``, the net's own, where there are none)."""
    if points is None:
        return half
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        pts = np.empty((0, 0))
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2 or not np.all(np.isfinite(pts)):
        raise RoadError(f"{path}: map.json lane_widths must be [[x, y, width], ...] of numbers")
    if pts[:, 2].min() <= 0.5:
        raise RoadError(f"{path}: map.json lane_widths holds a width of {pts[:, 2].min():g} m")
    s_p, _ = centre.to_frenet(pts[:, 0], pts[:, 1])
    order = np.argsort(s_p, kind="stable")
    return np.asarray(0.5 * np.interp(centre.s, s_p[order], pts[order, 2]), dtype=float)


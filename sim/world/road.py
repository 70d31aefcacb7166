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
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.config.drive_file import Drive
from sim.config.errors import AlignmentError, RoadError
from sim.world import alignment as alignment_io
from sim.world.polyline import Polyline, resample

FloatArray = NDArray[np.float64]
DIRECTIONS = ("forward", "backward")
STATION_SPACING = 1.0  # [m] resampling of the lane centre line
_SAVGOL_WINDOW = 21  # [samples] of STATION_SPACING
_CACHE_VERSION = "road-v3"


@dataclass(frozen=True)
class CurveRange:
    """An evaluation curve as a station range of this road's ``s`` [m]."""

    number: int
    name: str
    s_start: float  # [m]
    s_end: float  # [m]


def _net_stem(path: Path) -> str:
    name = path.name
    return name[: -len(".net.xml")] if name.endswith(".net.xml") else path.stem


def _cache_dir() -> Path:
    return Path(os.environ.get("LDMSIM_CACHE", Path.home() / ".cache" / "ldmsim"))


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
        return self.centre.to_xy(self.s, 0.5 * self.lane_width)

    def right_border(self) -> tuple[FloatArray, FloatArray]:
        """The right lane border (the road edge), sampled at ``s``."""
        return self.centre.to_xy(self.s, -0.5 * self.lane_width)

    # -- Frenet ------------------------------------------------------------------------
    def to_frenet(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Station ``s`` [m] and lateral offset ``d`` [m, left positive] of world points."""
        return self.centre.to_frenet(x, y)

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
        raise KeyError(f"{self.source} has no evaluation curve {number}")

    # -- construction ------------------------------------------------------------------
    @classmethod
    def from_net(cls, net: str | Path, direction: str = "forward", cache: bool = True) -> Road:
        """Read the road of one direction from a SUMO net (with its map metadata if any).

        Parameters
        ----------
        net : path
            A ``.net.xml`` made by ``ldmsim map build`` or any net whose edges form one
            chain per direction.
        direction : {"forward", "backward"}
            ``forward`` drives in the direction of increasing reference station (on the
            M62: Dunaujvaros to Szekesfehervar).
        cache : bool
            Use and fill the on-disk cache.
        """
        path = Path(net)
        if direction not in DIRECTIONS:
            raise RoadError(f"direction {direction!r} is not one of {list(DIRECTIONS)}")
        if not path.is_file():
            raise RoadError(f"{path}: net file not found")
        meta_path = path.with_name(f"{_net_stem(path)}.map.json")
        meta: dict[str, Any] | None = None
        align_path: Path | None = None
        digest = hashlib.sha256(_CACHE_VERSION.encode() + direction.encode())
        digest.update(path.read_bytes())
        if meta_path.is_file():
            raw = meta_path.read_bytes()
            digest.update(raw)
            try:
                meta = json.loads(raw)
            except json.JSONDecodeError as exc:
                raise RoadError(f"{meta_path}: not valid JSON ({exc})") from None
            if meta.get("alignment"):
                align_path = path.with_name(str(meta["alignment"]))
                if align_path.is_file():
                    digest.update(align_path.read_bytes())
                else:
                    align_path = None
        key = digest.hexdigest()[:24]
        cache_file = _cache_dir() / f"{key}.npz"
        if cache and cache_file.is_file():
            try:
                return cls._from_npz(cache_file, direction, str(path))
            except (OSError, ValueError, KeyError):
                pass  # a stale or broken cache entry is rebuilt
        road = cls._build(path, direction, meta, meta_path, align_path)
        if cache:
            road._save_npz(cache_file)
        return road

    @classmethod
    def _build(
        cls,
        path: Path,
        direction: str,
        meta: dict[str, Any] | None,
        meta_path: Path,
        align_path: Path | None,
    ) -> Road:
        import sumolib  # the only module of ldmsim that reads nets

        try:
            net = sumolib.net.readNet(str(path), withInternal=False)
        except Exception as exc:  # sumolib raises anything from xml.sax to KeyError
            raise RoadError(
                f"{path}: not a readable SUMO net ({type(exc).__name__}: {exc})"
            ) from None
        chains = _edge_chains(net, meta, path, meta_path)
        ego_ids = chains[direction]
        other_ids = chains["backward" if direction == "forward" else "forward"]

        def shape(ids: list[str]) -> tuple[FloatArray, FloatArray, float]:
            pts: list[tuple[float, float]] = []
            width = 0.0
            for eid in ids:
                lanes = net.getEdge(eid).getLanes()
                if len(lanes) != 1:
                    raise RoadError(
                        f"{path}: edge {eid!r} has {len(lanes)} lanes; ldmsim expects one "
                        "lane per direction"
                    )
                width = lanes[0].getWidth()
                for p in lanes[0].getShape():
                    if not pts or np.hypot(p[0] - pts[-1][0], p[1] - pts[-1][1]) > 1e-3:
                        pts.append((p[0], p[1]))
            arr = np.asarray(pts, dtype=float)
            return arr[:, 0], arr[:, 1], width

        ex, ey, width = shape(ego_ids)
        ox, oy, _ = shape(other_ids)
        x, y, ds = resample(ex, ey, STATION_SPACING)
        centre = Polyline(x, y, ds)
        heading = centre.heading()
        source = "vertices"
        from scipy.signal import savgol_filter  # heavy: only when a road is built

        curvature = savgol_filter(heading, _SAVGOL_WINDOW, 2, deriv=1, delta=ds, mode="interp")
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
            source = "alignment"
            if meta is not None:
                curves = _curve_ranges(meta, ref, centre)
        return cls(
            direction,
            float(width),
            centre,
            heading,
            np.asarray(curvature, float),
            ox[::-1].copy(),
            oy[::-1].copy(),
            curves,
            source,
            str(path),
            tuple(ego_ids),
            tuple(other_ids),
        )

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
        )
        os.replace(tmp, file)

    @classmethod
    def _from_npz(cls, file: Path, direction: str, source: str) -> Road:
        with np.load(file) as z:
            curves = tuple(CurveRange(**c) for c in json.loads(str(z["curves"])))
            edges, opposite = json.loads(str(z["edges"]))
            return cls(
                direction,
                float(z["lane_width"]),
                Polyline(z["x"], z["y"], float(z["ds"])),
                z["heading"],
                z["curvature"],
                z["opposite_x"],
                z["opposite_y"],
                curves,
                str(z["curvature_source"]),
                source,
                tuple(edges),
                tuple(opposite),
            )


def _edge_chains(
    net: Any, meta: dict[str, Any] | None, path: Path, meta_path: Path
) -> dict[str, list[str]]:
    """Edge ids of both directions: from the map metadata, else from the connections."""
    if meta is not None and "routes" in meta:
        chains = {d: list(meta["routes"].get(d, [])) for d in DIRECTIONS}
        for d, ids in chains.items():
            if not ids:
                raise RoadError(f"{meta_path}: routes.{d} is empty")
            for eid in ids:
                if not net.hasEdge(eid):
                    raise RoadError(
                        f"{path}: the net has no edge {eid!r} (expected by {meta_path.name} "
                        f"routes.{d})"
                    )
        return chains
    edges = [e for e in net.getEdges() if e.getFunction() == ""]
    heads = [e for e in edges if not e.getIncoming()]
    found: list[list[str]] = []
    for head in sorted(heads, key=lambda e: e.getID()):
        ids, e = [head.getID()], head
        while True:
            nxt = [o for o in e.getOutgoing() if o.getID() not in ids]
            if len(nxt) != 1:
                break
            e = nxt[0]
            ids.append(e.getID())
        found.append(ids)
    if len(found) != 2:
        raise RoadError(
            f"{path}: expected two chains of edges (one per direction), found {len(found)}; "
            f"add a {meta_path.name} with 'routes'"
        )
    # OpenDRIVE imports name the edges of the right-hand lanes "-<road>".
    found.sort(key=lambda ids: not ids[0].startswith("-"))
    return {"forward": found[0], "backward": found[1]}


def _curve_ranges(meta: dict[str, Any], ref: Polyline, centre: Polyline) -> tuple[CurveRange, ...]:
    out = []
    for c in meta.get("curves", []):
        x, y = ref.to_xy(np.array([c["s_start"], c["s_end"]], float), 0.0)
        s, _ = centre.to_frenet(x, y)
        a, b = sorted((float(s[0]), float(s[1])))
        out.append(CurveRange(int(c["number"]), str(c.get("name", c["number"])), a, b))
    return tuple(sorted(out, key=lambda c: c.s_start))


OffsetLookup = Callable[[FloatArray, FloatArray], FloatArray]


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

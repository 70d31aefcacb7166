"""The map build chain: design -> alignment -> OpenDRIVE -> netconvert -> SUMO net.

A map lives in a folder with a ``map.toml``::

    [map]
    name = "m62"
    lane_width = 3.70        # [m]
    edge_length = 1000.0     # [m] about this long per SUMO edge
    curve_resolution = 2.0   # [m] netconvert --opendrive.curve-resolution

    [design]                 # how `ldmsim map design` makes alignment.toml
    method = "evaluation-curves"   # or "slice" (a piece of another map)
    ...

``ldmsim map design DIR`` writes ``DIR/alignment.toml`` (the source of truth) and
``ldmsim map build DIR`` turns it into ``DIR/<name>.xodr``, ``DIR/<name>.net.xml`` and
``DIR/<name>.map.json`` (metadata: the frame, the edge chains of both directions and the
evaluation curves as station ranges of the reference line).
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from sim.config import map_meta
from sim.config.errors import AlignmentError, MapError
from sim.config.map_meta import MapMeta
from sim.config.tomlio import read_toml
from sim.mapbuild.generate import map_toml, random_alignment
from sim.mapbuild.m62 import M62Design, design_m62, read_evaluation_curves
from sim.mapbuild.recipe import Recipe
from sim.mapbuild.xodr import LANE_PATTERNS, road_id, split_stations, to_xodr
from sim.world import alignment as alignment_io
from sim.world.alignment import Alignment, reference_polyline
from sim.world.geo import LocalFrame

FORWARD = "forward"  # increasing station: Dunaujvaros -> Szekesfehervar on the M62
BACKWARD = "backward"


@dataclass(frozen=True)
class MapConfig:
    """``[map]`` of a ``map.toml``."""

    name: str
    lane_width: float = 3.70  # [m]
    edge_length: float = 1000.0  # [m]
    curve_resolution: float = 2.0  # [m]
    speed_limit: float = 90.0  # [km/h]
    lanes_per_direction: int = 1
    lane_pattern: str = "none"  # lanes that begin and end (sim.mapbuild.xodr.lane_counts)


#: netconvert's warnings about what a map designs on purpose
EXPECTED_WARNINGS = ("is not connected from any incoming edge",)

_RANGES = {
    "lane_width": (2.5, 5.0),
    "edge_length": (100.0, 10000.0),
    "curve_resolution": (0.1, 10.0),
    "speed_limit": (10.0, 200.0),
    "lanes_per_direction": (1, 4),
}


def _read_toml(path: Path) -> dict[str, Any]:
    return read_toml(path, MapError)


def _strict_fields(table: dict[str, Any], cls: type, path: Path, section: str) -> dict[str, Any]:
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(table) - names)
    if unknown:
        raise MapError(f"{path}: [{section}] unknown key(s) {unknown}; allowed: {sorted(names)}")
    return table


def read_config(folder: Path) -> tuple[MapConfig, dict[str, Any]]:
    """The ``[map]`` config and the raw ``[design]`` table of a map folder."""
    path = folder / "map.toml"
    data = _read_toml(path)
    unknown = sorted(set(data) - {"map", "design"})
    if unknown:
        raise MapError(f"{path}: unknown table(s) {unknown}; allowed: map, design")
    table = _strict_fields(dict(data.get("map", {})), MapConfig, path, "map")
    if "name" not in table:
        raise MapError(f"{path}: [map] needs a 'name'")
    for key, (lo, hi) in _RANGES.items():
        if key in table:
            v = table[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                raise MapError(f"{path}: [map] {key} = {v!r} is outside [{lo}, {hi}]")
            table[key] = int(v) if key == "lanes_per_direction" else float(v)
    pattern = table.get("lane_pattern", "none")
    if pattern not in LANE_PATTERNS:
        raise MapError(
            f"{path}: [map] lane_pattern = {pattern!r} is not one of {list(LANE_PATTERNS)}"
        )
    return MapConfig(**table), dict(data.get("design", {}))


# -- design ---------------------------------------------------------------------------


def design(folder: str | Path) -> Alignment:
    """Make ``alignment.toml`` of a map folder from its ``[design]`` table."""
    root = Path(folder)
    config, table = read_config(root)
    path = root / "map.toml"
    method = table.pop("method", None)
    if method == "evaluation-curves":
        curves_file = root / str(table.pop("curves", "evaluation_curves.csv"))
        params = dict(_strict_fields(table, M62Design, path, "design"))
        if "s_curve" in params:
            params["s_curve"] = tuple(params["s_curve"])
        result = design_m62(read_evaluation_curves(curves_file), M62Design(**params))
        result = Alignment(
            config.name, result.projection, result.elements, result.max_abs_curvature
        )
        note = (
            f"Reference line of {config.name}, designed through the evaluation curves of\n"
            f"{curves_file.name} by `ldmsim map design` (sim/mapbuild/m62.py)."
        )
    elif method == "random":
        recipe = Recipe.from_table(table, f"{path} [design]")
        result, _ = random_alignment(recipe, config.name)
        note = (
            f"Reference line of {config.name}: a random rural road, seed {recipe.seed}\n"
            "(sim/mapbuild/generate.py)."
        )
    elif method == "slice":
        allowed = {"source", "start", "stop"}
        keys = set(table) - {"s_curve_radius"}
        if keys - allowed or not allowed <= keys:
            raise MapError(
                f"{path}: [design] method 'slice' takes {sorted(allowed)} and optionally "
                "'s_curve_radius'"
            )
        source = root / str(table["source"])
        if "s_curve_radius" in table:  # the parent designed again with another S-curve
            parent = _redesigned(source, float(table["s_curve_radius"]), path)
        else:
            parent = alignment_io.load(source / "alignment.toml")
        result = parent.slice(float(table["start"]), float(table["stop"]), config.name)
        note = (
            f"Reference line of {config.name}: stations {table['start']} to {table['stop']} m\n"
            f"of {source.name}/alignment.toml, re-stationed from 0"
            + (
                f",\nwith the S-curve's radius {table['s_curve_radius']} m."
                if "s_curve_radius" in table
                else "."
            )
        )
    else:
        raise MapError(
            f"{path}: [design] method must be 'evaluation-curves', 'slice' or 'random', "
            f"got {method!r}"
        )
    (root / "alignment.toml").write_text(
        alignment_io.dumps(result, note + "\nGenerated file: edit map.toml, not this."),
        encoding="utf-8",
    )
    return result


def _redesigned(source: Path, radius: float, where: Path) -> Alignment:
    """The alignment of an evaluation-curves map designed with another S-curve radius."""
    config, table = read_config(source)
    if table.pop("method", None) != "evaluation-curves":
        raise MapError(f"{where}: s_curve_radius needs a source designed by 'evaluation-curves'")
    curves_file = source / str(table.pop("curves", "evaluation_curves.csv"))
    params = dict(_strict_fields(table, M62Design, source / "map.toml", "design"))
    if "s_curve" in params:
        params["s_curve"] = tuple(params["s_curve"])
    params["s_curve_radius"] = radius
    params["min_radius"] = min(float(params.get("min_radius", 200.0)), radius)
    params["max_abs_curvature"] = max(float(params.get("max_abs_curvature", 0.005)), 1.0 / radius)
    result = design_m62(read_evaluation_curves(curves_file), M62Design(**params))
    return Alignment(config.name, result.projection, result.elements, result.max_abs_curvature)


# -- build ----------------------------------------------------------------------------


def netconvert_binary() -> str:
    """Path of netconvert: from the eclipse-sumo package, else SUMO_HOME, else PATH."""
    try:
        import sumo

        candidate = Path(sumo.SUMO_HOME) / "bin" / "netconvert"
        if candidate.exists():
            return str(candidate)
    except ImportError:
        pass
    home = os.environ.get("SUMO_HOME")
    if home and (Path(home) / "bin" / "netconvert").exists():
        return str(Path(home) / "bin" / "netconvert")
    found = shutil.which("netconvert")
    if not found:
        raise MapError("netconvert not found: install eclipse-sumo (pip) or set SUMO_HOME")
    return found


def alignment_curves(align: Alignment) -> list[dict[str, Any]]:
    """The curves of a designed alignment as evaluation curves: each spiral-arc-spiral,
    from the station where the curvature leaves zero to where it is zero again (the two
    halves of an S-curve are two curves, parted where the curvature changes sign)."""
    out: list[dict[str, Any]] = []
    start: float | None = None
    peak = 0.0
    for e in align.elements:
        k0, k1 = e.curv_start, e.curv_end
        if start is None and k0 == 0.0 and k1 != 0.0:
            start, peak = e.s, 0.0
        if start is not None:
            for k in (k0, k1):
                if abs(k) > abs(peak):
                    peak = k
        if start is not None and k1 == 0.0 and k0 != 0.0:
            number = len(out) + 1
            hand = "left" if peak > 0 else "right"
            out.append(
                {
                    "number": number,
                    "name": f"curve {number} (R {1.0 / abs(peak):.0f} m, {hand})",
                    "s_start": round(start, 3),
                    "s_end": round(e.s + e.length, 3),
                }
            )
            start = None
    return out


def _curve_records(folder: Path, align: Alignment, frame: LocalFrame) -> list[dict[str, Any]]:
    """Evaluation curves of the map as station ranges of the reference line."""
    _, table = read_config(folder)
    if table.get("method") == "slice":
        parent_folder = folder / str(table["source"])
        parent = map_meta.load(parent_folder / f"{read_config(parent_folder)[0].name}.net.xml")
        if parent is None:
            raise MapError(f"{parent_folder}: no map metadata to slice (build that map first)")
        start, stop = float(table["start"]), float(table["stop"])
        return [
            {**c, "s_start": round(c["s_start"] - start, 3), "s_end": round(c["s_end"] - start, 3)}
            for c in parent["curves"]
            if c["s_start"] >= start and c["s_end"] <= stop
        ]
    if table.get("method") == "random":
        return alignment_curves(align)
    curves_file = folder / str(table.get("curves", "evaluation_curves.csv"))
    if not curves_file.exists():
        return []
    ref = reference_polyline(align)
    out = []
    for c in read_evaluation_curves(curves_file):
        x, y = frame.to_xy(*zip(c.start_latlon, c.end_latlon, strict=True))
        s, d = ref.to_frenet(x, y)
        out.append(
            {
                "number": c.number,
                "name": f"curve {c.number}",
                "s_start": round(float(s[0]), 3),
                "s_end": round(float(s[1]), 3),
                "start_latlon": list(c.start_latlon),
                "end_latlon": list(c.end_latlon),
                "start_offset_m": round(float(d[0]), 3),
                "end_offset_m": round(float(d[1]), 3),
            }
        )
    return out


def build(folder: str | Path) -> Path:
    """Build the SUMO net of a map folder from its ``alignment.toml``; returns the net path."""
    root = Path(folder)
    config, _ = read_config(root)
    try:
        align = alignment_io.load(root / "alignment.toml")
    except AlignmentError as exc:
        raise MapError(str(exc)) from None
    xodr = root / f"{config.name}.xodr"
    net = root / f"{config.name}.net.xml"
    xodr.write_text(
        to_xodr(
            align,
            config.lane_width,
            config.edge_length,
            config.speed_limit,
            config.lanes_per_direction,
            config.lane_pattern,
        ),
        encoding="utf-8",
    )
    cmd = [
        netconvert_binary(),
        "--opendrive-files",
        str(xodr),
        "--output-file",
        str(net),
        "--opendrive.curve-resolution",
        repr(config.curve_resolution),
        "--offset.disable-normalization",
        "true",
        "--precision",
        "6",
        "--no-turnarounds",
        "true",
        "--output.street-names",
        "true",
        "--no-warnings",
        "false",
    ]
    proc = run_netconvert(cmd, xodr)
    messages = (proc.stdout + proc.stderr).strip()
    # a lane that begins (lane_pattern) has no lane before it: that is the design
    lines = [ln for ln in messages.splitlines() if not any(ok in ln for ok in EXPECTED_WARNINGS)]
    rest = "\n".join(lines)
    if proc.returncode != 0 or "Warning" in rest or "Error" in rest:
        raise MapError(f"netconvert failed on {xodr}:\n{messages}")
    n_roads = len(split_stations(align.length, config.edge_length)) - 1
    frame = LocalFrame(align.projection)
    MapMeta(
        name=config.name,
        projection=align.projection,
        lane_width_m=config.lane_width,
        length_m=round(align.length, 3),
        alignment="alignment.toml",
        reference_line="road centre line (between the two driving directions)",
        routes={
            FORWARD: [f"-{road_id(k)}" for k in range(n_roads)],
            BACKWARD: [road_id(k) for k in reversed(range(n_roads))],
        },
        curves=_curve_records(root, align, frame),
    ).write(root)
    return net


def generate(folder: str | Path, recipe: Recipe, name: str | None = None) -> Path:
    """Write the map folder of a random road (:mod:`sim.mapbuild.generate`) and build its
    net; returns the net."""
    import shutil

    root = Path(folder)
    name = name or root.name.replace("-", "_")
    recipe.check(str(root))  # before the folder is made: a bad recipe leaves nothing
    _, width = random_alignment(recipe, name)
    note = (
        f"A random rural road made by `ldmsim map generate` (sim/mapbuild/generate.py),\n"
        f"seed {recipe.seed}: `ldmsim map design` and `map build` make it again."
    )
    new = not root.exists()
    root.mkdir(parents=True, exist_ok=True)
    try:
        (root / "map.toml").write_text(map_toml(name, recipe, width, note), encoding="utf-8")
        design(root)
        return build(root)
    except BaseException:
        if new:  # a folder this call made holds nothing of use
            shutil.rmtree(root, ignore_errors=True)
        raise


IMPORT_OPTIONS = {
    # OpenDRIVE: the driving lanes, curves sampled every metre
    ".xodr": ["--opendrive.curve-resolution", "1.0"],
    # OpenStreetMap: roads for cars only, joined junctions, no U-turns
    ".osm": [
        "--keep-edges.by-vclass",
        "passenger",
        "--junctions.join",
        "true",
        "--geometry.remove",
        "true",
        "--roundabouts.guess",
        "true",
        "--ramps.guess",
        "true",
    ],
}


def import_net(source: str | Path, folder: str | Path) -> Path:
    """Convert an OpenDRIVE (``.xodr``) or OpenStreetMap (``.osm``) file to a SUMO net in
    ``folder`` with netconvert; returns the net. No metadata is needed to drive it."""
    src = Path(source)
    if not src.is_file():
        raise MapError(f"{src}: file not found")
    kind = src.suffix.lower()
    if kind not in IMPORT_OPTIONS:
        raise MapError(f"{src}: not an .xodr or .osm file (the suffix says {kind or 'nothing'})")
    if kind == ".xodr":
        check_xodr(src)
    root = Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    net = root / f"{src.stem}.net.xml"
    flag = "--opendrive-files" if kind == ".xodr" else "--osm-files"
    cmd = [netconvert_binary(), flag, str(src), "--output-file", str(net), *IMPORT_OPTIONS[kind]]
    cmd += ["--no-turnarounds", "true", "--precision", "6"]
    proc = run_netconvert(cmd, src)
    if proc.returncode != 0 or not net.is_file():
        raise MapError(f"netconvert could not read {src}: {netconvert_error(proc)}")
    return net


MAX_ROAD_LENGTH = 1e6  # [m] one OpenDRIVE road (or geometry) longer than 1000 km is a typo
MAX_COORDINATE = 2e7  # [m] farther than half the Earth's circumference from the origin


def check_xodr(src: Path) -> None:
    """An OpenDRIVE file's geometry before netconvert reads it (it drops what it cannot
    use without a word: a NaN ``s`` lost an arc and a straight road was reported): every
    planView geometry's ``s``, ``x``, ``y``, ``hdg`` and ``length`` finite, the length
    positive and the heading within a few turns; every lane width polynomial finite and
    not negative over its road. A ``MapError`` names the road, the element and the value."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(src).getroot()
    except ET.ParseError as exc:
        raise MapError(f"{src}: not XML ({exc})") from None
    for road in root.iter("road"):
        rid = road.get("id", "?")
        try:
            length = float(road.get("length", "nan"))
        except ValueError:
            length = math.nan
        if not (math.isfinite(length) and 0.0 < length <= MAX_ROAD_LENGTH):
            raise MapError(
                f"{src}: road {rid!r} length={road.get('length')!r}: a positive number of "
                f"metres up to {MAX_ROAD_LENGTH:g}"
            )
        for g in road.iter("geometry"):
            for key in ("s", "x", "y", "hdg", "length"):
                text = g.get(key, "0")
                try:
                    value = float(text)
                except ValueError:
                    value = math.nan
                if not math.isfinite(value):
                    raise MapError(f"{src}: road {rid!r} geometry {key}={text!r}: a finite number")
                if key == "length" and not 0.0 < value <= MAX_ROAD_LENGTH:
                    raise MapError(
                        f"{src}: road {rid!r} geometry length={text!r}: above 0 and up to "
                        f"{MAX_ROAD_LENGTH:g} m"
                    )
                if key in ("x", "y") and abs(value) > MAX_COORDINATE:
                    raise MapError(
                        f"{src}: road {rid!r} geometry {key}={text!r}: beyond "
                        f"{MAX_COORDINATE:g} m from the origin (a unit or a typo?)"
                    )
                if key == "hdg" and abs(value) > 100.0:
                    raise MapError(
                        f"{src}: road {rid!r} geometry hdg={text!r} rad: more than 16 turns "
                        "(a heading in degrees, or a typo?)"
                    )
            _check_xodr_extent(src, rid, g, length)
        _check_xodr_widths(src, rid, road, length)


def _floats(src: Path, rid: str, el: Any, keys: tuple[str, ...], what: str) -> list[float]:
    try:
        values = [float(el.get(k, "0")) for k in keys]
    except ValueError:
        values = [math.nan]
    if not all(map(math.isfinite, values)):
        raise MapError(f"{src}: road {rid!r} {what} {dict(el.attrib)}: finite numbers")
    return values


def _check_xodr_widths(src: Path, rid: str, road: Any, length: float) -> None:
    """Every lane width polynomial finite and not negative where it applies: from its
    ``sOffset`` to the next width record of its lane, within its lane section (to the next
    section's ``s``, or the road's end). A lane opening from 0 m (a merge or an exit) is a
    cubic that turns down after its section ends; beyond there it does not apply."""
    sections = list(road.iter("laneSection"))
    starts = [_floats(src, rid, sec, ("s",), "laneSection")[0] for sec in sections]
    for i, sec in enumerate(sections):
        sec_len = (starts[i + 1] if i + 1 < len(sections) else length) - starts[i]
        for lane in sec.iter("lane"):
            widths = list(lane.findall("width"))
            offs = [_floats(src, rid, w, ("sOffset",), "lane width")[0] for w in widths]
            for j, w in enumerate(widths):
                a, b, c, d = _floats(src, rid, w, ("a", "b", "c", "d"), "lane width")
                end = offs[j + 1] if j + 1 < len(widths) else sec_len
                span = max(min(end, sec_len) - offs[j], 0.0)
                us = (span * k / 49 for k in range(50))
                least = min(a + u * (b + u * (c + u * d)) for u in us)
                if least < -1e-6:  # [m] rounding of a lane that opens from 0 m
                    raise MapError(
                        f"{src}: road {rid!r} lane {lane.get('id', '?')} width "
                        f"{dict(w.attrib)} goes negative ({least:.2f} m) within its section "
                        f"at s = {starts[i] + offs[j]:g}-{starts[i] + offs[j] + span:g} m"
                    )


MAX_XODR_CURVATURE = 1.0  # [1/m] a radius under 1 m is no road (a car turns on 4-6 m)
MAX_GEOMETRY_TURNS = 2.0  # one geometry element turning more is a typo (a roundabout: 1)


def _check_xodr_extent(src: Path, rid: str, g: Any, length: float) -> None:
    """One planView geometry within its road: ``s`` from 0, ``s + length`` not past the
    road's length, its curvature a road's and its turning a few turns at most (netconvert
    spun for minutes on an arc of 80,000 turns)."""
    s, glen = float(g.get("s", "0")), float(g.get("length", "0"))
    tol = 1e-3 + 1e-6 * length  # [m] rounding in the file
    if not -tol <= s <= length + tol:
        raise MapError(
            f"{src}: road {rid!r} geometry s={g.get('s')!r}: outside the road's "
            f"[0, {length:g}] m"
        )
    if s + glen > length + tol:
        raise MapError(
            f"{src}: road {rid!r} geometry at s={s:g} with length={g.get('length')!r} runs "
            f"to {s + glen:g} m, past the road's length {length:g} m"
        )
    peak = 0.0
    for shape in g:
        for key in ("curvature", "curvStart", "curvEnd"):
            if key not in shape.attrib:
                continue
            text = shape.get(key, "0")
            try:
                k = float(text)
            except ValueError:
                k = math.nan
            if not (math.isfinite(k) and abs(k) <= MAX_XODR_CURVATURE):
                raise MapError(
                    f"{src}: road {rid!r} geometry at s={s:g} {shape.tag} {key}={text!r}: "
                    f"allowed a number within ±{MAX_XODR_CURVATURE:g} 1/m (a radius of 1 m "
                    "or more)"
                )
            peak = max(peak, abs(k))
    if peak * glen > 2.0 * math.pi * MAX_GEOMETRY_TURNS:
        raise MapError(
            f"{src}: road {rid!r} geometry at s={s:g} turns {peak * glen / (2.0 * math.pi):.0f} "
            f"times (length {glen:g} m at up to {peak:g} 1/m; allowed "
            f"{MAX_GEOMETRY_TURNS:g} turns): a typo in its length or curvature?"
        )


NETCONVERT_TIMEOUT = 120.0  # [s] a rural road takes seconds; a broken file can take minutes
NETCONVERT_MEMORY = 4 << 30  # [bytes] of address space (a NaN geometry took 12.6 GB)


def _limit_memory() -> None:  # in the child, before netconvert starts
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (NETCONVERT_MEMORY, NETCONVERT_MEMORY))


def run_netconvert(cmd: list[str], source: Path) -> subprocess.CompletedProcess[str]:
    """netconvert on ``source``, bounded: ``NETCONVERT_TIMEOUT`` of wall time and
    ``NETCONVERT_MEMORY`` of address space (a ``MapError`` naming the file beyond either)."""
    import sys

    limit = _limit_memory if sys.platform.startswith("linux") else None
    try:
        proc = subprocess.run(
            cmd, capture_output=True, text=True, check=False, timeout=NETCONVERT_TIMEOUT,
            preexec_fn=limit,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        raise MapError(
            f"netconvert on {source} ran past {NETCONVERT_TIMEOUT:g} s and was stopped: "
            "check the file's geometry (a NaN or a huge value)"
        ) from None
    if proc.returncode != 0 and "bad_alloc" in (proc.stdout + proc.stderr):
        raise MapError(
            f"netconvert on {source} ran out of its {NETCONVERT_MEMORY >> 30} GiB: check the "
            "file's geometry (a NaN or a huge value)"
        )
    return proc


def netconvert_error(proc: subprocess.CompletedProcess[str]) -> str:
    """netconvert's own error line (its first ``Error:``), not its closing Quitting line."""
    lines = [ln.strip() for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("Error:")]
    if errors:
        return errors[0]
    useful = [ln for ln in lines if not ln.startswith("Quitting")]
    return useful[-1] if useful else (lines[-1] if lines else "no output")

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

import shutil
from dataclasses import fields
from pathlib import Path
from typing import Any

from pydantic import Field

from sim.config import map_meta
from sim.config.errors import AlignmentError, MapError
from sim.config.map_meta import MapMeta
from sim.config.tomlio import read_toml
from sim.config.validate import FileModel, validate
from sim.mapbuild.generate import map_toml, random_alignment
from sim.mapbuild.m62 import M62Design, design_m62, read_evaluation_curves
from sim.mapbuild.netconvert import netconvert_binary, run_netconvert
from sim.mapbuild.recipe import Recipe
from sim.mapbuild.xodr import LanePattern, road_id, split_stations, to_xodr
from sim.world import alignment as alignment_io
from sim.world.alignment import Alignment, reference_polyline
from sim.world.geo import LocalFrame

FORWARD = "forward"  # increasing station: Dunaujvaros -> Szekesfehervar on the M62
BACKWARD = "backward"


class MapConfig(FileModel):
    """``[map]`` of a ``map.toml``."""

    name: str = Field(min_length=1, description="the map's name: <name>.net.xml")
    lane_width: float = Field(3.70, ge=2.5, le=5.0)  # [m]
    edge_length: float = Field(1000.0, ge=100.0, le=10000.0)  # [m]
    curve_resolution: float = Field(2.0, ge=0.1, le=10.0)  # [m]
    speed_limit: float = Field(90.0, ge=10.0, le=200.0)  # [km/h]
    lanes_per_direction: int = Field(1, ge=1, le=4)
    lane_pattern: LanePattern = "none"  # lanes that begin and end (sim.mapbuild.xodr.lane_counts)


class MapFile(FileModel):
    """A ``map.toml``: ``[map]``, and ``[design]`` (checked by its method when designing)."""

    map: MapConfig = Field(description="a [map] table with the map's name at least")
    design: dict[str, Any] = Field(default_factory=dict)


#: netconvert's warnings about what a map designs on purpose
EXPECTED_WARNINGS = ("is not connected from any incoming edge",)


def _strict_fields(table: dict[str, Any], cls: type, path: Path, section: str) -> dict[str, Any]:
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(table) - names)
    if unknown:
        raise MapError(
            f"{path}: unknown key '{section}.{unknown[0]}'; allowed keys: {sorted(names)}"
        )
    return table


def read_config(folder: Path) -> tuple[MapConfig, dict[str, Any]]:
    """The ``[map]`` config and the raw ``[design]`` table of a map folder."""
    path = folder / "map.toml"
    done = validate(MapFile, read_toml(path, MapError), path, MapError)
    return done.map, dict(done.design)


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


#: what a generated road's map.toml says of itself (an earlier ``map generate`` may be
#: written over; a map's own recipe never is)
GENERATED = "made by `ldmsim map generate"


def refuse_others_map(root: Path, mark: str = GENERATED, command: str = "map generate") -> None:
    """Refuse a folder whose recipe or reference line ``command`` did not write (its
    map.toml says ``mark`` in its first lines): ``map generate`` and ``map from-drive``
    wrote their own over a map's hand-made map.toml and alignment.toml."""
    recipe, line = root / "map.toml", root / "alignment.toml"
    ours = recipe.is_file() and mark in recipe.read_text(errors="replace")[:400]
    if (recipe.exists() or line.exists()) and not ours:
        which = recipe.name if recipe.exists() else line.name
        raise MapError(
            f"{root}: holds a {which} that `{command}` did not write (a map's own); "
            "write the road elsewhere (-o)"
        )


def generate(folder: str | Path, recipe: Recipe, name: str | None = None) -> Path:
    """Write the map folder of a random road (:mod:`sim.mapbuild.generate`) and build its
    net; returns the net."""

    root = Path(folder)
    name = name or root.name.replace("-", "_")
    recipe.check(str(root))  # before the folder is made: a bad recipe leaves nothing
    refuse_others_map(root)
    _, width = random_alignment(recipe, name)
    note = (
        f"A random rural road {GENERATED}` (sim/mapbuild/generate.py),\n"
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

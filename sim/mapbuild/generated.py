"""Generated roads as a dimension of sweeps and searches: the ``road.*`` keys.

A sweep axis or a search parameter ``road.<option>`` (or a ``[road]`` table of fixed
options) is an option of ``ldmsim map generate`` (:class:`sim.mapbuild.recipe.Recipe`:
``seed``, ``length``, ``radius_min``, ``radius_max``, ``lane_width_min``,
``lane_width_max``, ``lanes_per_direction``, ``reverse_probability``, ``speed_limit``,
``lane_pattern``). A run with any of them drives the generated road of its recipe, the
whole of it: the base scenario's ``route.map`` and the keys that belong to that map
(``edges``, ``from_edge``, ``to_edge``, ``start``, ``stop``) are dropped, ``direction``,
``lane`` and ``duration`` kept; ``route.*`` axes apply after.

In the expanded scenario ``route.map`` is ``generated:<key>``, the SHA-256 of the recipe
and of :data:`GENERATOR`, so a run's key is the same on every machine. The worker that
runs it builds the road once per machine (:func:`cached_road`) in
``$LDMSIM_CACHE/roads/<key>/`` (default ``~/.cache/ldmsim``): built in a folder of its own
and renamed into place, so two workers that build the same road at once do not meet.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import json
import os
import shutil
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from planner import defaults
from sim.config import map_meta
from sim.mapbuild.recipe import Recipe

PREFIX = "road."
SCHEME = "generated:"
#: bumped when the generator draws different roads from the same recipe
GENERATOR = "ldmsim-road/2"  # 2: its curves are evaluation curves
#: route keys that belong to the base scenario's map, dropped on a generated road
MAP_ROUTE_KEYS = ("map", "edges", "from_edge", "to_edge", "start", "stop")


def options() -> list[str]:
    """The ``road.*`` options (the recipe's fields)."""
    return [f.name for f in fields(Recipe)]


def unknown_option(dotted: str) -> str | None:
    """Why ``road.<name>`` names no road option (None: it does)."""
    name = dotted[len(PREFIX) :]
    if name in options():
        return None
    return (
        f"'{name}' is not an option of a generated road; allowed: road.{{{', '.join(options())}}}"
    )


def recipe_of(table: dict[str, Any], where: str) -> Recipe:
    """The recipe of ``road.*`` values (a MapError naming ``where`` and the option)."""
    return Recipe.from_table(dict(table), where)


def road_key(recipe: Recipe) -> str:
    """The recipe's key (16 hex digits): the same road on every machine."""
    text = json.dumps({"generator": GENERATOR, **asdict(recipe)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def on_generated_road(scenario: dict[str, Any], recipe: Recipe) -> dict[str, Any]:
    """``scenario`` (a dict) driving the generated road of ``recipe`` (module docstring)."""
    d = copy.deepcopy(scenario)
    route = {k: v for k, v in d.get("route", {}).items() if k not in MAP_ROUTE_KEYS}
    d["route"] = {"map": SCHEME + road_key(recipe), **route}
    return d


def cache_root() -> Path:
    """Where generated roads are kept (one folder per recipe key)."""
    return defaults.cache_root() / "roads"


def cached_road(recipe: Recipe) -> Path:
    """The net of ``recipe``'s road, built the first time this machine asks for it."""
    from sim.mapbuild.build import generate

    key = road_key(recipe)
    root = cache_root()
    final = root / key
    name = f"road_{key}"
    net = final / f"{name}.net.xml"
    if net.is_file():
        return net
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f".{key}.{os.getpid()}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        generate(tmp, recipe, name)
        with contextlib.suppress(OSError):  # another worker was first: its road is the same
            os.rename(tmp, final)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if not net.is_file():
        raise OSError(f"{final}: the generated road is not there after building it")
    return net


def materialise(scenario: dict[str, Any], recipe: Recipe | None) -> dict[str, Any]:
    """``scenario`` with its ``generated:`` map replaced by this machine's net."""
    if recipe is None:
        return scenario
    d = copy.deepcopy(scenario)
    d["route"]["map"] = str(cached_road(recipe))
    return d


def map_files(net: Path) -> list[Path]:
    """The files a run reads of a map: the net, its ``<name>.map.json`` and the alignment
    that names (what a standalone scenario folder copies)."""
    out = [net]
    meta = map_meta.meta_path(net)
    if meta.is_file():
        out.append(meta)
        try:
            align = map_meta.alignment_of(net, map_meta.load(net))
        except map_meta.MapMetaError:
            align = None
        if align is not None:
            out.append(align)
    return out

"""Plugins: a planner, controller or vehicle model of your own, named in a scenario file.

::

    [planner]
    kind = "python"
    entry = "my_planners.frenet:FrenetPlanner"   # module:attribute, importable
    [planner.options]                            # handed to the plugin
    lookahead = 60.0

(the same for ``[controller]``, and ``[vehicle] model = "python"`` with ``entry`` and
``[vehicle.options]``). An installed package can register a plugin under the entry-point
groups ``ldmsim.planners``, ``ldmsim.controllers`` and ``ldmsim.vehicles``; then
``kind = "<name>"`` (``model = "<name>"``) works like a built-in.

**How a plugin is built** (one design, documented in the README's "Test your planner"):

1. If the class declares ``Options``, a pydantic model, the ``options`` table is
   validated by it (strict: its errors name the scenario file, the key and the plugin).
2. If the class has a classmethod ``from_options(options, context)``, it is called with
   the options (the validated ``Options`` instance, or the dict) and a
   :class:`PluginContext` (``dt``, the car's ``VehicleParams``, the ``SensorParams``, the
   scenario's seed and a generator seeded from it); else the class is called with the
   options as keyword arguments.

Everything here happens at the file boundary, once: :func:`resolve` imports the entry
(cached per process) and checks the protocol's methods when the scenario is loaded, so
a broken plugin is one line naming the file and the entry before anything runs.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import sys
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from sim.config.errors import PluginError, plugins_exit
from sim.config.supervise import note

#: the entry-point group of each role
GROUPS = {
    "planner": "ldmsim.planners",
    "controller": "ldmsim.controllers",
    "vehicle": "ldmsim.vehicles",
}
#: what each role's object must have (the protocols of planner/types.py,
#: controllers/base.py and sim.run.plugins.VehicleModelPlugin)
REQUIRED = {
    "planner": ("reset", "replan_now", "plan"),
    "controller": ("reset", "steer"),
    "vehicle": ("initial_state", "step"),  # and `fields`, checked once built
}
ROLE_SEED = {"planner": 1, "controller": 2, "vehicle": 3}  # each role's own generator
#: the built-in kinds of each role (anything else names a plugin)
BUILTINS = {
    "planner": ("midlane", "ldm", "eldm"),
    "controller": ("pure_pursuit", "stanley", "lqr", "fmu"),
    "vehicle": ("kinematic", "dynamic"),
}


@dataclass(frozen=True)
class PluginContext:
    """What a plugin's ``from_options`` gets besides its options."""

    dt: float  # [s] the loop's step
    vehicle: Any  # sim.config.world.VehicleParams: the car's geometry and dynamics
    sensor: Any  # sim.config.world.SensorParams: the lane camera
    seed: int  # the scenario's seed
    rng: Any  # numpy.random.Generator seeded from it (draw from this, never a global one)
    source: str = ""  # the scenario file


@dataclass(frozen=True)
class Plugin:
    """A resolved plugin: what it is, where it comes from, and its target (a class)."""

    role: str  # planner | controller | vehicle
    entry: str  # module:attribute
    name: str | None  # its entry-point name, if registered
    target: Any = field(repr=False, compare=False)
    distribution: str | None = None
    version: str | None = None
    module_file: str | None = None
    module_hash: str | None = None  # sha256 of the module's file (first 16 hex)

    @property
    def label(self) -> str:
        """How errors name it: the entry."""
        return self.entry

    def provenance(self) -> dict[str, Any]:
        """What a run's ``scenario.json`` and a sweep row record of it."""
        return {
            "entry": self.entry,
            "name": self.name,
            "distribution": self.distribution,
            "version": self.version,
            "module_hash": self.module_hash,
        }


def file_plugin(role: str, path: Path, scheme: str) -> Plugin:
    """A part that is a file (an FMU): named ``<scheme>:<file name>``, hashed whole."""
    return Plugin(
        role, f"{scheme}:{path.name}", None, None, None, None, str(path), _hash(str(path))
    )


def registered(role: str) -> dict[str, metadata.EntryPoint]:
    """The plugins installed packages register for ``role``, by name."""
    return {ep.name: ep for ep in metadata.entry_points(group=GROUPS[role])}


_CACHE: dict[tuple[str, str, str | None], Plugin] = {}


def resolve(role: str, kind: str, entry: str | None, where: str) -> Plugin:
    """The plugin a ``[planner]``/``[controller]``/``[vehicle]`` table names: ``kind =
    "python"`` with ``entry``, or a registered name. Errors name ``where`` (the file and
    the key) and the entry."""
    key = (role, kind, entry)
    known = _CACHE.get(key)
    if known is not None:
        return known
    name: str | None = None
    dist = version = None
    if kind == "python":
        if not entry:
            raise PluginError(f"{where}: kind = 'python' needs 'entry' (module:attribute)")
        target_entry = entry
    else:
        eps = registered(role)
        if kind not in eps:
            known_names = sorted(eps)
            raise PluginError(
                f"{where}: {kind!r} is not one of the built-in {role}s {list(BUILTINS[role])}, "
                f"'python' (with entry = 'module:attribute') or a registered {role} "
                f"({GROUPS[role]}: {known_names or 'none installed'})"
            )
        if entry:
            raise PluginError(f"{where}: 'entry' goes with kind = 'python', not {kind!r}")
        ep = eps[kind]
        name, target_entry = kind, ep.value
        if ep.dist is not None:
            dist, version = ep.dist.name, ep.dist.version
    target = _import(target_entry, where)
    missing = [m for m in REQUIRED[role] if not hasattr(target, m)]
    if missing:
        raise PluginError(
            f"{where}: {target_entry} lacks the {role} protocol's "
            f"{', '.join(missing)} (a {role} has {', '.join(REQUIRED[role])})"
        )
    module = sys.modules.get(target_entry.partition(":")[0])
    file = getattr(module, "__file__", None)
    if dist is None and module is not None:
        dist, version = _distribution(module.__name__)
    plugin = Plugin(role, target_entry, name, target, dist, version, file, _hash(file))
    _CACHE[key] = plugin
    return plugin


#: the plugin modules imported in this process, in order (what a lost verdict names)
_IMPORTED: list[str] = []


def _import(entry: str, where: str) -> Any:
    module_name, sep, attr = entry.partition(":")
    if not sep or not module_name or not attr:
        raise PluginError(f"{where}: entry = {entry!r} is not 'module:attribute'")
    before = f" (imported before: {', '.join(_IMPORTED)})" if _IMPORTED else ""
    note(f"while importing {where} entry {entry!r}{before}")  # said if it ends the process
    try:
        module = importlib.import_module(module_name)
    except BaseException as exc:  # its own import error, whatever it is, its sys.exit too
        if not plugins_exit(exc):
            raise
        raise PluginError(
            f"{where}: entry = {entry!r}: cannot import {module_name!r} "
            f"({type(exc).__name__}: {exc}); is it installed, or on sys.path/PYTHONPATH?"
        ) from None
    if module_name not in _IMPORTED:
        _IMPORTED.append(module_name)
    note(f"with the plugin modules {', '.join(_IMPORTED)} imported")
    target: Any = module
    for part in attr.split("."):
        if not hasattr(target, part):
            raise PluginError(f"{where}: entry = {entry!r}: {module_name!r} has no {attr!r}")
        target = getattr(target, part)
    return target


def _distribution(module: str) -> tuple[str | None, str | None]:
    """The installed distribution of a module's top package, where it is named like it
    (one metadata look-up: scanning every distribution costs a tenth of a second)."""
    top = module.split(".")[0]
    for name in {top, top.replace("_", "-")}:
        try:
            dist = metadata.distribution(name)
        except metadata.PackageNotFoundError:
            continue
        return dist.metadata["Name"], dist.version
    return None, None


_HASHES: dict[tuple[str, int, int], str] = {}


def _hash(file: str | None) -> str | None:
    """The first 16 hex digits of a file's sha256, read once while the file is unchanged
    (a run asks at load, at set-up and when it writes its files)."""
    if not file or not Path(file).is_file():
        return None
    st = Path(file).stat()
    key = (str(file), st.st_mtime_ns, st.st_size)
    if key not in _HASHES:
        _HASHES[key] = hashlib.sha256(Path(file).read_bytes()).hexdigest()[:16]
    return _HASHES[key]


def options_model(plugin: Plugin) -> Any | None:
    """The plugin's pydantic ``Options`` model, if it declares one."""
    from pydantic import BaseModel

    model = getattr(plugin.target, "Options", None)
    return model if isinstance(model, type) and issubclass(model, BaseModel) else None


def validate_options(plugin: Plugin, options: dict[str, Any], where: str, key: str) -> Any:
    """The options checked by the plugin's ``Options`` model (the dict as it is without
    one); an error names ``where``, the key ``key.<option>`` and the plugin."""
    import json

    from pydantic import ValidationError

    model = options_model(plugin)
    if model is None:
        return dict(options)
    try:
        # strict, as a file's values are read: no bool for an int (pydantic's lax mode took
        # ``period = true`` as 1), no "1.5" for a float; TOML's arrays still make tuples and
        # its strings paths (JSON's strict mode), a TOML date its text
        return model.model_validate_json(json.dumps(options, default=str), strict=True)
    except ValidationError as exc:
        lines = []
        for e in exc.errors():
            loc = ".".join(str(p) for p in e["loc"])
            what = "unknown option" if e["type"] == "extra_forbidden" else e["msg"]
            got = f" = {e['input']!r}" if e["type"] != "missing" else ""
            lines.append(f"{where}: key '{key}.{loc}'{got}: {what} (plugin {plugin.entry})")
        raise PluginError("\n".join(lines)) from None


def build(plugin: Plugin, options: dict[str, Any], context: PluginContext, key: str) -> Any:
    """The plugin's object: options validated, then ``from_options(options, context)`` or
    the class called with the options as keyword arguments. An exception in the
    plugin's own construction is a :class:`PluginError` naming it."""
    valid = validate_options(plugin, options, context.source, key)
    target = plugin.target
    try:
        factory = getattr(target, "from_options", None)
        if callable(factory):
            return factory(valid, context)
        kwargs = valid.model_dump() if not isinstance(valid, dict) else valid
        return target(**kwargs)
    except TypeError as exc:
        raise PluginError(
            f"{context.source}: key '{key}': {plugin.entry} cannot be built with options "
            f"{sorted(options)} ({exc})"
        ) from None
    except BaseException as exc:  # its sys.exit too
        if not plugins_exit(exc):
            raise
        raise PluginError(
            f"{context.source}: key '{key}': building {plugin.entry} raised "
            f"{type(exc).__name__}: {exc}"
        ) from None


def context_rng(seed: int, role: str) -> Any:
    """The generator a plugin of ``role`` gets: seeded from the scenario's seed and the
    role, so two plugins of one run draw independent, reproducible numbers."""
    import numpy as np

    return np.random.default_rng([seed, ROLE_SEED[role]])


def describe(plugin: Plugin) -> list[tuple[str, str]]:
    """The plugin's options and their defaults (``ldmsim plugins``): from its ``Options``
    model, else from the signature it is built with."""
    model = options_model(plugin)
    if model is not None:
        return [
            (name, "required" if f.is_required() else repr(f.default))
            for name, f in model.model_fields.items()
        ]
    target = plugin.target
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return []
    return [
        (n, "required" if p.default is inspect.Parameter.empty else repr(p.default))
        for n, p in sig.parameters.items()
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    ]

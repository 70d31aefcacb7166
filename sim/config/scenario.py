"""Scenario files (TOML) with a strict schema.

A scenario names everything a run depends on; unknown keys and out-of-range values are
rejected with the file, the key and the allowed range. Example
(``scenarios/m62_midlane_pure_pursuit.toml``)::

    name = "m62_midlane_pure_pursuit"
    seed = 0

    [route]
    map = "../maps/m62/m62.net.xml"   # relative to this file
    direction = "forward"
    start = 0.0                        # [m] station
    # stop = 36500.0                   # [m]; default: the sensor's view range short of the end
    # duration = 120.0                 # [s]

    [speed]
    value = 25.0                       # [m/s]; or profile = [[s, v], ...]

    [planner]
    kind = "midlane"
    period = 30                        # [cycles]

    [controller]
    kind = "pure_pursuit"

    [vehicle]
    model = "kinematic"                # or "dynamic"

    [sensor]
    view_range = 150.0
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Discriminator, Field, Tag

from controllers.params import LQRParams, PurePursuitParams, StanleyParams
from planner.params import LDMParams, MidlaneParams, Params
from sim.config.bounds import parse_bounds
from sim.config.errors import ScenarioError
from sim.config.plugins import BUILTINS
from sim.config.tomlio import read_toml
from sim.config.validate import validate
from sim.config.world import (
    RouteConfig,
    SensorParams,
    SpeedConfig,
    TrafficConfig,
    VehicleConfig,
)


class MidlaneConfig(MidlaneParams):
    """``[planner]`` of the mid-lane baseline."""

    kind: Literal["midlane"]


class _LDMFile(Params):
    """The keys of an LDM ``[planner]`` that say where the offsets come from."""

    mode: Literal["validation", "estimation"] = "validation"
    curvature_unit: Literal["1/m", "1e-3/m"] = "1/m"
    params: str | None = None  # a params.toml from `ldmsim calibrate`, relative to this file
    reference: str | None = None  # estimation: a drive (x, y) whose offsets to copy
    zero_offsets: bool = False  # every node on the mid-lane (the paper's Fig. 5 study)


class LDMConfig(LDMParams, _LDMFile):
    """``[planner]`` of the Linear Driver Model: ``delta = P kappa``."""

    kind: Literal["ldm"]
    P: list[list[float]] | None = None


class ELDMConfig(LDMParams, _LDMFile):
    """``[planner]`` of the extended model: left/right matrices, a straight-road offset."""

    kind: Literal["eldm"]
    P_left: list[list[float]] | None = None
    P_right: list[list[float]] | None = None
    straight: list[float] | None = None


class PurePursuitConfig(PurePursuitParams):
    """``[controller]``: pure pursuit."""

    kind: Literal["pure_pursuit"]


class StanleyConfig(StanleyParams):
    """``[controller]``: Stanley."""

    kind: Literal["stanley"]


class LQRConfig(LQRParams):
    """``[controller]``: LQR."""

    kind: Literal["lqr"]


class PluginConfig(Params):
    """``[planner]`` or ``[controller]`` of a plugin (:mod:`sim.config.plugins`): ``kind =
    "python"`` with ``entry = "module:attribute"``, or a registered plugin's name; the
    ``options`` table is handed to it."""

    kind: str = Field(min_length=1, max_length=200)
    entry: str | None = Field(None, min_length=3, max_length=500)
    options: dict[str, Any] = Field(default_factory=dict)


class FMUConfig(Params):
    """``[controller]`` of an FMI 2.0 co-simulation FMU (:mod:`sim.run.fmu`)."""

    kind: Literal["fmu"]
    fmu: str = Field(min_length=1, max_length=1000)  # the .fmu, relative to this file
    fmu_inputs: dict[str, str] = Field(default_factory=dict)  # FMU variable = ldmsim signal
    fmu_outputs: dict[str, str] = Field(default_factory=dict)  # FMU variable = steer | ...
    parameters: dict[str, float] = Field(default_factory=dict)  # FMU parameters


BUILTIN_PLANNERS = BUILTINS["planner"]
BUILTIN_CONTROLLERS = BUILTINS["controller"]


def _tag(builtins: tuple[str, ...]) -> Any:
    def tag(value: Any) -> str:
        kind = value.get("kind") if isinstance(value, dict) else getattr(value, "kind", None)
        return kind if kind in builtins else "plugin"

    return Discriminator(tag)


PlannerConfig = Annotated[
    Annotated[MidlaneConfig, Tag("midlane")]
    | Annotated[LDMConfig, Tag("ldm")]
    | Annotated[ELDMConfig, Tag("eldm")]
    | Annotated[PluginConfig, Tag("plugin")],
    _tag(BUILTIN_PLANNERS),
]
ControllerConfig = Annotated[
    Annotated[PurePursuitConfig, Tag("pure_pursuit")]
    | Annotated[StanleyConfig, Tag("stanley")]
    | Annotated[LQRConfig, Tag("lqr")]
    | Annotated[FMUConfig, Tag("fmu")]
    | Annotated[PluginConfig, Tag("plugin")],
    _tag(BUILTIN_CONTROLLERS),
]


class Scenario(Params):
    """A whole scenario file."""

    name: str = Field(min_length=1, max_length=200)
    description: str = ""
    seed: int = Field(0, ge=0, le=2**63 - 1)
    dt: float = Field(0.05, ge=0.001, le=0.5)  # [s] the loop's step
    route: RouteConfig
    speed: SpeedConfig = SpeedConfig()
    planner: PlannerConfig
    controller: ControllerConfig
    vehicle: VehicleConfig = VehicleConfig()
    sensor: SensorParams = SensorParams()
    traffic: TrafficConfig = TrafficConfig()
    # CI gates: metric = bound (see sim.config.bounds)
    expect: dict[str, float | str] = Field(default_factory=dict)
    # requirements as signal temporal logic: name = formula (see sim.config.stl)
    requirements: dict[str, str] = Field(default_factory=dict)
    source: str = Field("", exclude=True)  # the file it came from
    overrides: tuple[str, ...] = Field((), exclude=True)  # its --set KEY=VALUE options

    def map_path(self) -> Path:
        """The map's net, resolved relative to the scenario file."""
        return self.resolve(self.route.map)

    def net(self) -> Path:
        """The map's net, which must be there: one that is not names the scenario file and
        its ``route.map``."""
        path = self.map_path()
        if not path.is_file():
            where = self.source or "<scenario>"
            what = "is a folder, not a net" if path.is_dir() else "no such file"
            raise ScenarioError(
                f"{where}: key 'route.map' = {self.route.map!r}: {what} ({path}; a path is "
                "relative to the scenario file)"
            )
        return path

    def resolve(self, name: str) -> Path:
        """A path named in the scenario, relative to the scenario file."""
        p = Path(name)
        return p if p.is_absolute() or not self.source else Path(self.source).parent / p


BUILTIN_MODELS = BUILTINS["vehicle"]


def plugin_names(sc: Scenario) -> str:
    """The scenario's plugins as an error names them: ``planner mod:Cls, vehicle ...``."""
    return ", ".join(f"{role} {p.entry}" for role, p in plugins_of(sc).items()) or "a part"


def runs_foreign_code(table: dict[str, Any]) -> bool:
    """Whether a scenario table (as a file or a resolved sweep run has it) runs code that
    is not ldmsim's: a plugin planner, controller or vehicle model, or an FMU (the test
    :func:`plugins_of` makes, without importing anything)."""

    def kind(role: str, key: str = "kind") -> Any:
        part = table.get(role)
        return part.get(key) if isinstance(part, dict) else None

    planner = kind("planner") or "ldm"
    controller = kind("controller") or "pure_pursuit"
    model = kind("vehicle", "model") or "kinematic"
    return bool(
        planner not in BUILTIN_PLANNERS
        or controller not in BUILTIN_CONTROLLERS
        or controller == "fmu"
        or model not in BUILTIN_MODELS
    )


def plugins_of(sc: Scenario) -> dict[str, Any]:
    """The scenario's plugins by role (``planner``, ``controller``, ``vehicle``), resolved
    (imported once per process) and their options checked; errors name the file."""
    from sim.config import plugins

    path = sc.source or "<scenario>"
    out: dict[str, Any] = {}
    tables: list[tuple[str, Any]] = [("planner", sc.planner), ("controller", sc.controller)]
    for role, table in tables:
        if isinstance(table, PluginConfig):
            plugin = plugins.resolve(role, table.kind, table.entry, f"{path}: [{role}]")
            plugins.validate_options(plugin, table.options, path, f"{role}.options")
            out[role] = plugin
    if isinstance(sc.controller, FMUConfig):  # what ran: the FMU file and its hash
        out["controller"] = plugins.file_plugin("controller", sc.resolve(sc.controller.fmu), "fmu")
    v = sc.vehicle
    if v.model in BUILTIN_MODELS:
        if v.entry is not None or v.options:
            raise ScenarioError(
                f"{path}: key 'vehicle.entry'/'vehicle.options' go with a plugin model "
                f"(model = 'python' or a registered name), not model = {v.model!r}"
            )
    else:
        plugin = plugins.resolve("vehicle", v.model, v.entry, f"{path}: [vehicle] model")
        plugins.validate_options(plugin, v.options, path, "vehicle.options")
        out["vehicle"] = plugin
    return out


def load(path: str | Path, sets: Sequence[str] = ()) -> Scenario:
    """Read and validate a scenario file, with ``--set KEY=VALUE`` options applied
    (:mod:`sim.config.overrides`): a mistake of the file names the file, one of an
    option names the option."""
    p = Path(path)
    data = read_toml(p, ScenarioError, "scenario file not found")
    other_kind(data, p)
    if not sets:
        return from_dict(data, p)
    return with_sets(data, p, sets)


#: a file of another kind, by its top-level table, and the command that takes it
OTHER_KINDS = {
    "sweep": ("a sweep file ([sweep])", "ldmsim sweep FILE -o DIR"),
    "search": ("a search file ([search])", "ldmsim search FILE -o DIR"),
    "drive": ("a drive mapping ([drive])", "ldmsim drives import --mapping FILE"),
    "map": ("a map design (map.toml)", "ldmsim map design/build FOLDER"),
    "alignment": ("a road alignment (alignment.toml)", "ldmsim map build FOLDER"),
    "road": ("a road suite (suite.toml)", "ldmsim map generate --suite FILE -o DIR"),
    "driver": ("a drivers file (drivers.toml)", "ldmsim evaluate --drivers FOLDER"),
    "ldm": ("an LDM parameter file", "a scenario's planner.params = FILE"),
    "eldm": ("an ELDM parameter file", "a scenario's planner.params = FILE"),
}


def other_kind(data: dict[str, Any], p: Path) -> None:
    """A file that is no scenario but another kind of ldmsim file: which one, and which
    command takes it (``missing key 'name' (and 5 more)`` said neither)."""
    if "route" in data or "planner" in data:
        return
    for key, (what, use) in OTHER_KINDS.items():
        if key in data:
            raise ScenarioError(f"{p}: this is {what}, not a scenario; use {use}")


def with_sets(data: dict[str, Any], p: Path, sets: Sequence[str]) -> Scenario:
    """A scenario table validated with its ``--set`` options, each named where it breaks
    it (the file alone is validated first; a file that needs the options to be whole is
    validated with all of them)."""
    from sim.config.overrides import apply_set, apply_sets

    if "overrides" in data:
        raise ScenarioError(f"{p}: unknown key 'overrides'")
    try:
        from_dict(data, p)
    except ScenarioError:
        sc = from_dict(apply_sets(data, sets), p)  # the file's own error if still broken
        return sc.model_copy(update={"overrides": tuple(sets)})
    try:  # all of them together (two that only hold together: start and stop)
        sc = from_dict(apply_sets(data, sets), p)
    except ScenarioError as whole:
        applied = data
        for text in sets:  # the first that breaks it, named
            applied = apply_set(applied, text)
            try:
                from_dict(applied, p)
            except ScenarioError as exc:
                raise ScenarioError(f"--set {text}: {str(exc).removeprefix(f'{p}: ')}") from None
        said = str(whole).removeprefix(f"{p}: ")
        raise ScenarioError(f"--set {' '.join(sets)}: {said}") from None
    return sc.model_copy(update={"overrides": tuple(sets)})


def from_dict(data: dict[str, Any], path: str | Path = "<scenario>") -> Scenario:
    """Validate a scenario given as a dict (as read from TOML)."""
    p = Path(path)
    for hidden in ("source", "overrides"):
        if hidden in data:
            raise ScenarioError(f"{p}: unknown key {hidden!r}")
    sc = validate(Scenario, {**data, "source": str(p)}, p, ScenarioError)
    _check_planner(sc, p)
    plugins_of(sc)  # imported, their protocols and options checked: before anything runs
    try:
        parse_bounds(sc.expect)
    except ValueError as exc:
        raise ScenarioError(f"{p}: [expect] {exc}") from None
    for key in sc.expect:  # a gate on a metric no run has is the file's mistake (exit 2)
        why = gate_key(key)
        if why:
            raise ScenarioError(f"{p}: [expect] '{key}': {why}")
    requirements_of(sc)  # parsed and checked before anything runs
    return sc


def requirements_of(sc: Scenario) -> dict[str, Any]:
    """The scenario's requirements, parsed (:mod:`sim.config.stl`); a mistake names the
    file, the requirement and what was expected."""
    from sim.config.catalog import SIGNALS
    from sim.config.stl import FormulaError, check

    out: dict[str, Any] = {}
    for name, text in sc.requirements.items():
        try:
            out[name] = check(name, text, sc.dt, SIGNALS)
        except FormulaError as exc:
            shown = text if len(text) <= 80 else text[:77] + "..."
            raise ScenarioError(
                f"{sc.source or '<scenario>'}: [requirements] {name} = {shown!r}: {exc}"
            ) from None
    return out


def gate_key(key: str) -> str:
    """Why ``key`` cannot be an ``[expect]`` bound (empty: it can): it must name a number
    of the metric catalog, or ``curves.<number>.<metric>`` for an evaluation curve's."""
    import difflib

    from sim.config.catalog import BY_KEY, CURVE_KEYS, unknown_metric

    if unknown_metric(key) is None:
        return ""
    parts = key.split(".")
    if parts[0] == "curves" and len(parts) == 3 and parts[1].isdigit():
        pool, prefix, name = list(CURVE_KEYS), f"curves.{parts[1]}.", parts[2]
    else:
        pool, prefix, name = list(BY_KEY), "", key
    close = [prefix + c for c in difflib.get_close_matches(name, pool, n=3, cutoff=0.5)]
    hint = f"closest: {close}" if close else "see the metric catalog (sim/config/catalog.py)"
    return f"names no metric of a run ({hint}; a curve's is curves.<number>.<metric>)"


MIN_STEPS = 20  # a run has at least this many steps (1 s at 20 Hz)
MAX_GAIN = 1e5  # [m per 1/m] |P| entries: a 1e-3 1/m curvature moves a node at most 100 m


def _check_route(sc: Scenario, path: Path) -> None:
    """Checks across the route, speed and clock keys."""
    r = sc.route
    if r.stop is not None and r.stop <= r.start:
        raise ScenarioError(
            f"{path}: key 'route.stop' = {r.stop} must be beyond route.start = {r.start} m"
        )
    if r.duration is not None and r.duration / sc.dt < MIN_STEPS:
        raise ScenarioError(
            f"{path}: key 'route.duration' = {r.duration} s is fewer than {MIN_STEPS} steps of "
            f"dt = {sc.dt} s; allowed range [{MIN_STEPS * sc.dt:g}, 86400] s"
        )
    if r.stop is not None and r.stop - r.start < MIN_STEPS * sc.dt * sc.speed.value:
        raise ScenarioError(
            f"{path}: route.start = {r.start} m to route.stop = {r.stop} m is fewer than "
            f"{MIN_STEPS} steps at {sc.speed.value} m/s"
        )
    stations = [s for s, _ in sc.speed.profile]
    if any(b < a for a, b in itertools.pairwise(stations)):
        raise ScenarioError(f"{path}: key 'speed.profile' stations must not decrease: {stations}")
    if r.edges is not None and (r.from_edge is not None or r.to_edge is not None):
        raise ScenarioError(f"{path}: give route.edges or route.from_edge/to_edge, not both")


def _check_planner(sc: Scenario, path: Path) -> None:
    """Checks across keys: node distances against the sensor, matrix shapes, mode inputs."""
    _check_route(sc, path)
    pl = sc.planner
    if isinstance(pl, MidlaneConfig | PluginConfig):
        return
    d = pl.node_distances
    try:
        pl.check_view(sc.sensor.view_range)
    except ValueError as exc:
        raise ScenarioError(
            f"{path}: key 'planner.node_distances' = {list(d)}: {exc} (sensor.view_range)"
        ) from None
    fastest = max([sc.speed.value, *(v for _, v in sc.speed.profile)])
    reach = fastest * pl.period * sc.dt  # [m] driven between two replans
    if pl.params is None and d[-1] < reach:
        raise ScenarioError(
            f"{path}: key 'planner.node_distances' = {list(d)}: the last node is nearer than "
            f"the {reach:g} m the car drives between two replans (planner.period {pl.period} "
            f"x dt {sc.dt} s x {fastest:g} m/s): the path would end before the next one; "
            f"allowed a last node from {reach:g} m"
        )
    n = len(d)
    if pl.mode == "estimation":
        if pl.reference is None:
            raise ScenarioError(f"{path}: key 'planner.reference' is needed in estimation mode")
        return
    if pl.params is not None or pl.zero_offsets:
        return
    matrices = {"P": pl.P} if pl.kind == "ldm" else {"P_left": pl.P_left, "P_right": pl.P_right}
    for key, m in matrices.items():
        if m is None:
            raise ScenarioError(
                f"{path}: key 'planner.{key}' is needed in validation mode (or 'planner.params')"
            )
        if len(m) != n or any(len(row) != n for row in m):
            raise ScenarioError(
                f"{path}: key 'planner.{key}' must be {n} x {n} (one row and column per node "
                f"of node_distances), got {len(m)} x {[len(r) for r in m]}"
            )
        scale = 1e-3 if pl.curvature_unit == "1e-3/m" else 1.0
        big = max(abs(v) for row in m for v in row) / scale
        if big > MAX_GAIN:
            raise ScenarioError(
                f"{path}: key 'planner.{key}' has an entry of {big * scale:.3g} m per "
                f"{pl.curvature_unit}; allowed |P| <= {MAX_GAIN * scale:g} (a curvature of "
                "1e-3 1/m would move a node by more than 100 m)"
            )
    if pl.kind == "eldm" and pl.straight is not None:
        if len(pl.straight) != n:
            raise ScenarioError(f"{path}: key 'planner.straight' must have {n} values")
        if max(abs(v) for v in pl.straight) > 3.0:
            raise ScenarioError(
                f"{path}: key 'planner.straight' = {pl.straight}: allowed range [-3, 3] m"
            )

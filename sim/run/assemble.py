"""A scenario's parts: road, lane camera, planner, controller and vehicle model.

:func:`setup` is the only place that turns a :class:`sim.config.scenario.Scenario` into
running objects. Agents and tests that bring their own offset model or controller pass
it here (``offsets=``, ``controller=``); everything else comes from the scenario.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import ValidationError

from controllers.base import Controller
from planner.params import LDMParams
from planner.types import Planner
from sim.config import drive_file, params_file, plugins
from sim.config.errors import ParamsError, PluginError
from sim.config.plugins import PluginContext
from sim.config.scenario import FMUConfig, PluginConfig, Scenario, plugins_of
from sim.config.world import SensorParams, VehicleParams
from sim.world.road import Road, check_on_road, offset_lookup, scenario_road
from sim.world.sensor import LaneSensor, corridor_curvature
from sim.world.vehicle import MODELS, VehicleModel


@dataclass(frozen=True)
class Setup:
    """Everything a run needs, built from a scenario."""

    scenario: Scenario
    road: Road
    planner: Planner
    controller: Controller
    model: VehicleModel
    vehicle: VehicleParams
    sensor: LaneSensor


def vehicle_params(sc: Scenario) -> VehicleParams:
    """The scenario's vehicle parameters (without the model choice)."""
    return sc.vehicle.params()


def plugin_context(sc: Scenario, role: str) -> PluginContext:
    """What a plugin of ``role`` is built with besides its options."""
    rng = plugins.context_rng(sc.seed, role)
    return PluginContext(sc.dt, vehicle_params(sc), sc.sensor, sc.seed, rng, sc.source)


def _plugin(sc: Scenario, role: str, options: dict[str, Any]) -> tuple[Any, Any]:
    plugin = plugins_of(sc)[role]
    key = f"{role}.options"
    return plugins.build(plugin, options, plugin_context(sc, role), key), plugin


def make_controller(sc: Scenario, vehicle: VehicleParams) -> Controller:
    """The scenario's controller, on the scenario's car."""
    c = sc.controller
    if isinstance(c, FMUConfig):
        from sim.run.fmu import FMUController
        from sim.run.plugins import GuardedController

        path = sc.resolve(c.fmu)
        where = sc.source or "<scenario>"
        fmu = FMUController(path, sc.dt, c.fmu_inputs, c.fmu_outputs, c.parameters, where)
        return GuardedController(fmu, plugins_of(sc)["controller"])
    if isinstance(c, PluginConfig):
        from sim.run.plugins import GuardedController

        return GuardedController(*_plugin(sc, "controller", c.options))
    if c.kind == "pure_pursuit":
        from controllers.pure_pursuit import PurePursuit

        return PurePursuit(c, wheelbase=vehicle.wheelbase)
    if c.kind == "stanley":
        from controllers.stanley import Stanley

        return Stanley(c, wheelbase=vehicle.wheelbase)
    from controllers.lqr import LQR, ErrorModel

    error_model: ErrorModel = "dynamic" if sc.vehicle.model == "dynamic" else "kinematic"
    return LQR(c, vehicle, error_model, sc.speed.value, sc.dt)


def make_planner(sc: Scenario, road: Road, offsets: Any | None = None) -> Planner:
    """The scenario's planner; ``offsets`` replaces an LDM's offset model (an agent's)."""
    p = sc.planner
    if isinstance(p, PluginConfig):
        from sim.run.plugins import guard_planner

        return guard_planner(*_plugin(sc, "planner", p.options))
    if p.kind == "midlane":
        from planner.midlane import MidlanePlanner

        return MidlanePlanner(p, sc.sensor.view_range, sc.dt)
    from planner.ldm import LDMPlanner, to_internal
    from planner.offsets import ExtendedOffsets, LinearOffsets, OffsetModel, ReferenceOffsets

    nodes: list[float] = list(p.node_distances)
    unit: str = p.curvature_unit
    values: dict[str, Any] = p.model_dump()
    if p.params is not None:
        table = params_file.load(sc.resolve(p.params), p.kind)
        nodes = [float(v) for v in table["node_distances"]]
        unit = str(table.get("curvature_unit", "1/m"))
        values.update(table)
    common = {k: getattr(p, k) for k in LDMParams.model_fields if k != "node_distances"}
    try:
        params = LDMParams(**common, node_distances=tuple(nodes))
    except ValidationError as exc:
        raise ParamsError(
            f"{sc.resolve(p.params or '')}: node_distances = {nodes}: {exc.errors()[0]['msg']}"
        ) from None
    model: OffsetModel
    if offsets is not None:
        model = offsets
    elif p.zero_offsets:
        model = LinearOffsets(np.zeros((len(nodes), len(nodes))))
    elif p.mode == "estimation":
        assert p.reference is not None
        reference = drive_file.load(sc.resolve(p.reference))
        check_on_road(road, reference)
        model = ReferenceOffsets(offset_lookup(road, reference))
    elif p.kind == "ldm":
        model = LinearOffsets(to_internal(values["P"], unit))
    else:
        n = len(nodes)
        straight = values.get("straight") or [0.0] * n
        model = ExtendedOffsets(
            to_internal(values["P_left"], unit),
            to_internal(values["P_right"], unit),
            np.asarray(straight, dtype=float),
        )
    return LDMPlanner(
        params, model, sc.sensor.view_range, dt=sc.dt, body_width=sc.vehicle.width,
        body_length=sc.vehicle.length, rear_overhang=sc.vehicle.rear_overhang,
    )  # fmt: skip


def make_model(sc: Scenario) -> VehicleModel:
    """The scenario's vehicle model: a built-in one, or a plugin's."""
    name = sc.vehicle.model
    if name in MODELS:
        return MODELS[name]
    from sim.run.plugins import PluginFailure, PluginModel

    impl, plugin = _plugin(sc, "vehicle", sc.vehicle.options)
    try:
        return PluginModel.of(impl, plugin)
    except PluginFailure as exc:
        raise PluginError(f"{sc.source}: [vehicle] model {plugin.entry}: {exc.what}") from None


def curvature_map(road: Road, sensor: SensorParams, source: str) -> np.ndarray | None:
    """The curvature map a planner's ``curvature_source`` reads (None for the cubic)."""
    if source == "road":
        return road.curvature
    if source == "corridor":  # a camera pass along the whole road: made once per road
        key = (id(road), sensor.model_dump_json())
        known = _CORRIDOR.get(key)
        if known is None or known[0]() is not road:
            known = (weakref.ref(road), corridor_curvature(road, sensor))
            _CORRIDOR[key] = known
            while len(_CORRIDOR) > 8:
                _CORRIDOR.pop(next(iter(_CORRIDOR)))
        return known[1]
    return None


_CORRIDOR: dict[tuple[int, str], tuple[weakref.ref[Road], np.ndarray]] = {}


def setup(
    sc: Scenario,
    *,
    oncoming: Callable[[], bool] | None = None,
    offsets: Any | None = None,
    controller: Controller | None = None,
    road: Road | None = None,
) -> Setup:
    """Build the parts of a scenario.

    ``oncoming`` is the traffic bridge's flag for the lane camera; ``offsets`` an offset
    model for an LDM planner and ``controller`` a controller in place of the scenario's
    (agents); ``road`` an already loaded road of the scenario's map and direction.
    """
    road = road or scenario_road(sc.net(), sc.route)
    vehicle = vehicle_params(sc)
    rng = np.random.default_rng(sc.seed)
    source = getattr(sc.planner, "curvature_source", "cubic")
    sensor = LaneSensor(
        road,
        sc.sensor,
        rng,
        oncoming=oncoming,
        curvature_map=curvature_map(road, sc.sensor, source),
    )
    return Setup(
        scenario=sc,
        road=road,
        planner=make_planner(sc, road, offsets),
        controller=controller or make_controller(sc, vehicle),
        model=make_model(sc),
        vehicle=vehicle,
        sensor=sensor,
    )

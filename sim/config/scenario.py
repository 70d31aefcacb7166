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
import typing
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError
from pydantic.fields import FieldInfo

from sim.config.tomlio import read_toml


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message names the file and the key."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RouteConfig(_Strict):
    """Where to drive."""

    map: str
    direction: Literal["forward", "backward"] = "forward"
    start: float = Field(0.0, ge=0.0, le=1e6)  # [m]
    stop: float | None = Field(None, gt=0.0, le=1e6)  # [m]
    duration: float | None = Field(None, gt=0.0, le=86400.0)  # [s]


class SpeedConfig(_Strict):
    """Speed set-point or profile over the station."""

    value: float = Field(25.0, gt=0.0, le=60.0)  # [m/s]
    profile: list[tuple[float, Annotated[float, Field(gt=0.0, le=60.0)]]] = []
    gain: float = Field(0.5, gt=0.0, le=10.0)  # [1/s]
    max_accel: float = Field(2.0, gt=0.0, le=10.0)  # [m/s^2]


class MidlaneConfig(_Strict):
    """The mid-lane baseline planner."""

    kind: Literal["midlane"]
    period: int = Field(30, ge=1, le=100000)  # [cycles]
    spacing: float = Field(1.0, ge=0.1, le=10.0)  # [m]


class PurePursuitConfig(_Strict):
    """Pure pursuit."""

    kind: Literal["pure_pursuit"]
    lookahead_gain: float = Field(0.34, gt=0.0, le=5.0)  # [s]
    min_lookahead: float = Field(3.0, gt=0.0, le=100.0)  # [m]


class StanleyConfig(_Strict):
    """Stanley."""

    kind: Literal["stanley"]
    gain: float = Field(2.0, gt=0.0, le=50.0)  # [1/s]
    softening: float = Field(1.0, ge=0.0, le=50.0)  # [m/s]


class LQRConfig(_Strict):
    """LQR (weights as inverse squares of acceptable values)."""

    kind: Literal["lqr"]
    max_lateral_error: float = Field(0.2, gt=0.0, le=10.0)  # [m]
    max_heading_error: float = Field(0.05, gt=0.0, le=1.0)  # [rad]
    max_steer: float = Field(0.02, gt=0.0, le=1.0)  # [rad]


class VehicleConfig(_Strict):
    """Vehicle model and parameter overrides (defaults: the Octavia, see sim.world.vehicle)."""

    model: Literal["kinematic", "dynamic"] = "kinematic"
    wheelbase: float = Field(2.686, gt=1.0, le=6.0)  # [m]
    lf: float = Field(1.0, gt=0.1, le=5.0)  # [m]
    mass: float = Field(1519.0, gt=100.0, le=40000.0)  # [kg]
    yaw_inertia: float = Field(1818.0, gt=10.0, le=1e6)  # [kg m^2]
    cornering_stiffness_front: float = Field(1.2e5, gt=1e3, le=1e7)  # [N/rad]
    cornering_stiffness_rear: float = Field(1.2e5, gt=1e3, le=1e7)  # [N/rad]
    max_steer: float = Field(0.5, gt=0.0, le=1.2)  # [rad]
    max_steer_rate: float = Field(0.35, gt=0.0, le=10.0)  # [rad/s]
    steer_time_constant: float = Field(0.05, gt=0.0, le=2.0)  # [s]
    length: float = Field(4.659, gt=1.0, le=25.0)  # [m]
    width: float = Field(1.814, gt=0.5, le=3.0)  # [m]
    rear_overhang: float = Field(0.9865, ge=0.0, le=10.0)  # [m]


class SensorConfig(_Strict):
    """The lane camera (see sim.world.sensor); all options off by default."""

    view_range: float = Field(150.0, ge=20.0, le=300.0)  # [m]
    spacing: float = Field(2.0, ge=0.5, le=10.0)  # [m]
    fit_weight_range: float = Field(50.0, gt=0.0, le=1000.0)  # [m]
    noise_std: float = Field(0.0, ge=0.0, le=1.0)  # [m]
    noise_growth: float = Field(0.0, ge=0.0, le=0.1)  # [m/m]
    latency_steps: int = Field(0, ge=0, le=200)  # [steps]
    dropout_probability: float = Field(0.0, ge=0.0, lt=1.0)  # [-]


class _LDMCommon(_Strict):
    mode: Literal["validation", "estimation"] = "validation"
    node_distances: list[Annotated[float, Field(gt=0.0, le=300.0)]] = [10.0, 39.0, 137.0]
    curvature_unit: Literal["1/m", "1e-3/m"] = "1/m"
    params: str | None = None  # a params.toml from `ldmsim calibrate`, relative to this file
    reference: str | None = None  # estimation: a drive (x, y) whose offsets to copy
    offset_limit: float = Field(1.25, gt=0.0, le=3.0)  # [m]
    period: int = Field(30, ge=1, le=100000)  # [cycles]
    max_deviation: float | None = Field(None, gt=0.0, le=10.0)  # [m]
    curvature_change: float | None = Field(None, gt=0.0, le=0.1)  # [1/m]
    curvature_check_period: int = Field(5, ge=1, le=1000)  # [cycles]
    min_remaining: float | None = Field(None, gt=0.0, le=300.0)  # [m]
    spacing: float = Field(1.0, ge=0.1, le=10.0)  # [m]
    zero_offsets: bool = False  # every node on the mid-lane (the paper's Fig. 5 study)
    oncoming_factor: float = Field(1.0, ge=0.0, le=1.0)  # traffic-aware offsets


class LDMConfig(_LDMCommon):
    """The Linear Driver Model: ``delta = P kappa``."""

    kind: Literal["ldm"]
    P: list[list[float]] | None = None


class ELDMConfig(_LDMCommon):
    """The extended model: left/right matrices and a straight-road offset."""

    kind: Literal["eldm"]
    P_left: list[list[float]] | None = None
    P_right: list[list[float]] | None = None
    straight: list[float] | None = None


class TrafficConfig(_Strict):
    """SUMO background traffic (off: libsumo is not started)."""

    enabled: bool = False
    vehicles_per_hour: float = Field(65.0, ge=0.0, le=3000.0)  # per direction
    initial_spacing: float = Field(1300.0, ge=20.0, le=100000.0)  # [m]
    speed: float = Field(25.0, gt=0.0, le=50.0)  # [m/s]
    sensing_range: float = Field(250.0, gt=10.0, le=2000.0)  # [m]
    oncoming_time_gap: float = Field(4.0, gt=0.0, le=30.0)  # [s]
    seed: int = Field(0, ge=0, le=2**31 - 1)


PlannerConfig = Annotated[MidlaneConfig | LDMConfig | ELDMConfig, Field(discriminator="kind")]
ControllerConfig = Annotated[
    PurePursuitConfig | StanleyConfig | LQRConfig, Field(discriminator="kind")
]


class Scenario(_Strict):
    """A whole scenario file."""

    name: str = Field(min_length=1, max_length=200)
    description: str = ""
    seed: int = Field(0, ge=0, le=2**63 - 1)
    dt: float = Field(0.05, gt=0.0, le=0.5)  # [s]
    route: RouteConfig
    speed: SpeedConfig = SpeedConfig()
    planner: PlannerConfig
    controller: ControllerConfig
    vehicle: VehicleConfig = VehicleConfig()
    sensor: SensorConfig = SensorConfig()
    traffic: TrafficConfig = TrafficConfig()
    expect: dict[str, float | str] = {}  # CI gates: metric = bound (see sim.batch.check)
    source: str = Field("", exclude=True)  # the file it came from

    def map_path(self) -> Path:
        """The map's net, resolved relative to the scenario file."""
        return self.resolve(self.route.map)

    def resolve(self, name: str) -> Path:
        """A path named in the scenario, relative to the scenario file."""
        p = Path(name)
        return p if p.is_absolute() or not self.source else Path(self.source).parent / p


def _members(annotation: Any) -> dict[str, type[BaseModel]]:
    """Tag -> member model of a discriminated union annotation (or of one model)."""
    out: dict[str, type[BaseModel]] = {}
    for cls in typing.get_args(annotation) or (annotation,):
        if typing.get_origin(cls) is typing.Annotated:
            cls = typing.get_args(cls)[0]
        if isinstance(cls, type) and issubclass(cls, BaseModel) and "kind" in cls.model_fields:
            for tag in typing.get_args(cls.model_fields["kind"].annotation):
                out[str(tag)] = cls
    return out


def _walk(loc: tuple[Any, ...]) -> tuple[str, type[BaseModel] | None, FieldInfo | None]:
    """The dotted key of an error location, its parent model and its field."""
    model: type[BaseModel] | None = Scenario
    parent: type[BaseModel] | None = None
    info: FieldInfo | None = None
    names: list[str] = []
    pending_union: dict[str, type[BaseModel]] = {}
    for part in loc:
        if isinstance(part, str) and part in pending_union:
            model, pending_union = pending_union[part], {}
            continue
        names.append(str(part))
        if model is None or not isinstance(part, str) or part not in model.model_fields:
            parent, model, info = model, None, None
            continue
        parent, info = model, model.model_fields[part]
        ann = info.annotation
        pending_union = _members(ann)
        model = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
    return ".".join(names), parent, info


def _allowed(info: FieldInfo | None) -> str:
    if info is None:
        return ""
    lo = hi = None
    lo_op, hi_op = "[", "]"
    for m in info.metadata:
        for attr, op in (("ge", "["), ("gt", "(")):
            if getattr(m, attr, None) is not None:
                lo, lo_op = getattr(m, attr), op
        for attr, op in (("le", "]"), ("lt", ")")):
            if getattr(m, attr, None) is not None:
                hi, hi_op = getattr(m, attr), op
    if lo is None and hi is None:
        return ""
    return f"; allowed range {lo_op}{lo}, {hi}{hi_op}"


def _describe(err: Any, path: Path) -> str:
    key, parent, info = _walk(tuple(err["loc"]))
    kind = err["type"]
    if kind == "extra_forbidden":
        allowed = sorted(n for n in parent.model_fields if n != "source") if parent else []
        return f"{path}: unknown key '{key}'" + (f"; allowed keys: {allowed}" if allowed else "")
    if kind == "missing":
        return f"{path}: missing key '{key}'"
    return f"{path}: key '{key}' = {err.get('input')!r}: {err['msg']}{_allowed(info)}"


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    p = Path(path)
    return from_dict(read_toml(p, ScenarioError, "scenario file not found"), p)


def from_dict(data: dict[str, Any], path: str | Path = "<scenario>") -> Scenario:
    """Validate a scenario given as a dict (as read from TOML)."""
    p = Path(path)
    if "source" in data:
        raise ScenarioError(f"{p}: unknown key 'source'")
    try:
        sc = Scenario.model_validate({**data, "source": str(p)})
    except ValidationError as exc:
        lines = [_describe(e, p) for e in exc.errors()]
        raise ScenarioError("\n".join(lines)) from None
    _check_planner(sc, p)
    from sim.batch.check import parse_bounds

    try:
        parse_bounds(sc.expect)
    except ValueError as exc:
        raise ScenarioError(f"{p}: [expect] {exc}") from None
    return sc


def _check_planner(sc: Scenario, path: Path) -> None:
    """Checks across keys: node distances against the sensor, matrix shapes, mode inputs."""
    pl = sc.planner
    if pl.kind == "midlane":
        return
    d = pl.node_distances
    view = sc.sensor.view_range
    if not d:
        raise ScenarioError(f"{path}: key 'planner.node_distances' needs at least one node")
    if any(b <= a for a, b in itertools.pairwise(d)):
        raise ScenarioError(
            f"{path}: key 'planner.node_distances' = {d} must be strictly increasing"
        )
    if d[-1] > view:
        raise ScenarioError(
            f"{path}: key 'planner.node_distances' = {d}: the last node is beyond "
            f"sensor.view_range = {view} m; allowed range (0, {view}]"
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
    if pl.kind == "eldm" and pl.straight is not None and len(pl.straight) != n:
        raise ScenarioError(f"{path}: key 'planner.straight' must have {n} values")

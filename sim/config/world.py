"""Parameter sets of the world: the car, the lane camera, the traffic, the route, speed.

Each is defined once, here; the scenario schema (:mod:`sim.config.scenario`) and the
runtime (:mod:`sim.world`, :mod:`sim.run`) use the same classes. Units in the trailing
comments; ranges are checked when a file is read.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from planner.params import Params


class VehicleParams(Params):
    """Geometry, mass and actuator limits of the car (defaults: the Octavia Mk3).

    See :mod:`sim.world.vehicle` for where each value comes from.
    """

    wheelbase: float = Field(2.686, gt=1.0, le=6.0)  # [m]
    lf: float = Field(1.0, gt=0.1, le=5.0)  # [m] centre of gravity to front axle
    mass: float = Field(1519.0, gt=100.0, le=40000.0)  # [kg]
    yaw_inertia: float = Field(1818.0, gt=10.0, le=1e6)  # [kg m^2]
    cornering_stiffness_front: float = Field(1.2e5, gt=1e3, le=1e7)  # [N/rad] per axle
    cornering_stiffness_rear: float = Field(1.2e5, gt=1e3, le=1e7)  # [N/rad] per axle
    max_steer: float = Field(0.5, gt=0.0, le=1.2)  # [rad] road-wheel angle limit
    max_steer_rate: float = Field(0.35, gt=0.0, le=10.0)  # [rad/s] road-wheel angle rate
    steer_time_constant: float = Field(0.05, gt=0.0, le=2.0)  # [s]
    length: float = Field(4.659, gt=1.0, le=25.0)  # [m]
    width: float = Field(1.814, gt=0.5, le=3.0)  # [m]
    rear_overhang: float = Field(0.9865, ge=0.0, le=10.0)  # [m] rear axle to rear bumper
    friction: float = Field(1.0, gt=0.0, le=2.0)  # [-] tyre-road friction mu (1.0: dry asphalt)
    tyre: Literal["fiala", "linear"] = "fiala"  # the dynamic model's tyres (sim.world.vehicle)

    @model_validator(mode="after")
    def _a_car(self) -> VehicleParams:
        """A car that can exist: its centre of gravity between the axles, its axles and
        overhang inside its body."""
        if not self.lf < self.wheelbase:
            raise ValueError(
                f"lf = {self.lf} m must be less than wheelbase = {self.wheelbase} m "
                "(the centre of gravity lies between the axles)"
            )
        if not self.rear_overhang + self.wheelbase < self.length:
            raise ValueError(
                f"rear_overhang + wheelbase = {self.rear_overhang + self.wheelbase:g} m must be "
                f"less than length = {self.length} m"
            )
        return self

    @property
    def lr(self) -> float:
        """Centre of gravity to rear axle [m]."""
        return self.wheelbase - self.lf

    @property
    def understeer_gradient(self) -> float:
        """``m (lr / Cf - lf / Cr) / L`` [rad per m/s^2] of the linear dynamic model."""
        return (
            self.mass
            * (self.lr / self.cornering_stiffness_front - self.lf / self.cornering_stiffness_rear)
            / self.wheelbase
        )


class VehicleConfig(VehicleParams):
    """``[vehicle]``: the model and its parameters. ``model`` is a built-in one
    (``kinematic``, ``dynamic``), ``"python"`` with ``entry = "module:attribute"``, or a
    registered plugin's name (:mod:`sim.config.plugins`); ``options`` go to a plugin."""

    model: str = Field("kinematic", min_length=1, max_length=200)
    entry: str | None = Field(None, min_length=3, max_length=500)
    options: dict[str, Any] = Field(default_factory=dict)

    def params(self) -> VehicleParams:
        """The car's parameters, without the model's choice."""
        return VehicleParams(**self.model_dump(exclude={"model", "entry", "options"}))


class SensorParams(Params):
    """The lane camera (see :mod:`sim.world.sensor`); all options off by default."""

    view_range: float = Field(150.0, ge=20.0, le=300.0)  # [m] along the lane
    spacing: float = Field(2.0, ge=0.5, le=10.0)  # [m] between sampled points
    fit_weight_range: float = Field(50.0, gt=0.0, le=1000.0)  # [m] weight 1/4 at this range
    noise_std: float = Field(0.0, ge=0.0, le=1.0)  # [m] lateral noise at x = 0
    noise_growth: float = Field(0.0, ge=0.0, le=0.1)  # [m/m] added std per metre of range
    latency_steps: int = Field(0, ge=0, le=200)  # [steps]
    dropout_probability: float = Field(0.0, ge=0.0, lt=1.0)  # [-] per measurement
    # the lane model is fitted over the longest range (up to view_range) in which its
    # cubics stay within this of the lane; None: always the whole view range
    # [m] a lane camera's fit is no better than a centimetre (below, every fit is "short")
    max_fit_error: float | None = Field(0.2, ge=0.01, le=5.0)


#: [m] the camera's default view range: where a node search's nodes and a run's stop end
VIEW_RANGE: float = SensorParams().view_range


class TrafficParams(Params):
    """SUMO background demand and sensing (see :mod:`sim.world.traffic`)."""

    vehicles_per_hour: float = Field(65.0, ge=0.0, le=3000.0)  # per direction
    initial_spacing: float = Field(1300.0, ge=20.0, le=100000.0)  # [m] at the start
    speed: float = Field(25.0, gt=0.0, le=50.0)  # [m/s] their desired speed
    sensing_range: float = Field(250.0, gt=10.0, le=2000.0)  # [m] around the ego
    oncoming_time_gap: float = Field(4.0, gt=0.0, le=30.0)  # [s] an oncoming car is "near"
    seed: int = Field(0, ge=0, le=2**31 - 1)
    step_every: int = Field(4, ge=1, le=20)  # SUMO steps once per this many loop steps
    # the traffic ahead in the ego's direction drives 25 % faster than `speed` (away from
    # the ego); False: at `speed` like the rest (slow traffic to follow)
    faster_ahead: bool = True


class TrafficConfig(TrafficParams):
    """``[traffic]`` (off: libsumo is not started)."""

    enabled: bool = False


class RouteConfig(Params):
    """``[route]``: where to drive (see :mod:`sim.world.netroute` for how a route is found)."""

    map: str
    direction: Literal["forward", "backward"] = "forward"
    edges: list[str] | None = Field(None, min_length=1)  # SUMO edge ids, in driving order
    from_edge: str | None = None  # with to_edge: the net's shortest path between them
    to_edge: str | None = None
    lane: int | None = Field(None, ge=0, le=15)  # SUMO lane index (0 rightmost); None: rightmost
    start: float = Field(0.0, ge=0.0, le=1e6)  # [m] station of the rear axle at k = 0
    stop: float | None = Field(None, gt=0.0, le=1e6)  # [m]; None: view range short of the end
    duration: float | None = Field(None, gt=0.0, le=86400.0)  # [s] at most this long

    def spec(self) -> tuple[str, tuple[str, ...] | None, str | None, str | None, int | None]:
        """``(direction, edges, from_edge, to_edge, lane)`` for the road's route."""
        edges = tuple(self.edges) if self.edges is not None else None
        return self.direction, edges, self.from_edge, self.to_edge, self.lane


class SpeedConfig(Params):
    """``[speed]``: a set-point or a profile over the station, a P controller to follow it."""

    value: float = Field(25.0, gt=0.0, le=60.0)  # [m/s]
    profile: list[tuple[float, Annotated[float, Field(gt=0.0, le=60.0)]]] = Field(
        default_factory=list
    )  # [(s [m], v [m/s]), ...]
    gain: float = Field(0.5, gt=0.0, le=10.0)  # [1/s]
    max_accel: float = Field(2.0, gt=0.0, le=10.0)  # [m/s^2]
    # human-like speed: the set-point is capped at sqrt(A / |kappa|) of the road ahead,
    # braking for it at no more than max_decel (None: off, the set-point as it is)
    # [m/s^2] people take curves at 1-4; below 0.3 the car crawls and runs out of steps
    curve_lateral_accel: float | None = Field(None, ge=0.3, le=10.0)
    max_decel: float = Field(1.5, gt=0.0, le=10.0)  # [m/s^2] anticipation of a curve

    @property
    def slowest(self) -> float:
        """The slowest set-point [m/s]: the profile's least speed, else ``value`` (the
        run's step budget and SUMO's arrival horizon are sized by it)."""
        return min(v for _, v in self.profile) if self.profile else self.value

"""The metric catalog: every number a run's ``metrics.json`` carries, defined once.

Each :class:`Metric` has its key, a label in words, the unit it is stored in, how it is
printed, what it measures (its kind) and where it is found (``curve``: the whole route and
each evaluation curve, :func:`sim.run.metrics.summarize`; ``run``: the whole run only).
The definitions themselves are in :mod:`sim.run.metrics` (its docstring: the corridor,
comfort and grip), :mod:`sim.run.loop` (the counters) and :func:`sim.run.metrics.
traffic_metrics`. Search objectives, ``[expect]`` bounds, the printed summary, the sweep
and search reports and ``evaluate``'s columns select from here, so a new metric is one
entry, and a test (``tests/sim/run/test_catalog.py``) holds the runs to it.

Ratios are shares of steps in [0, 1] (unit ``-``), printed as percentages. Every number a
run reports is finite or absent, never null: one that does not apply to the run (the
curve it ended in, off every curve) is left out; one that could not be computed is left
out and named, with why, in the run's ``unmeasured`` record (``curves.N.<key>`` for a
curve's).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Kind = Literal["safety", "comfort", "tracking", "grip", "planner", "ending", "traffic", "run"]
KINDS: tuple[Kind, ...] = (
    "safety", "comfort", "tracking", "grip", "planner", "ending", "traffic", "run",
)  # fmt: skip


@dataclass(frozen=True)
class Metric:
    """One number of a run's metrics."""

    key: str
    label: str  # in words, without the unit
    unit: str  # as stored: m, m/s², m/s³, rad/s, s, - (a ratio or a factor), count
    fmt: str  # how a table prints it
    kind: Kind
    scope: Literal["curve", "run"] = "run"
    short: str = ""  # a column heading of at most 14 characters, with the unit
    optional: bool = False  # only where it applies (traffic, a planner's own counter)

    @property
    def ratio(self) -> bool:
        """A share of steps in [0, 1], shown as a percentage."""
        return self.fmt.endswith("%}")

    @property
    def heading(self) -> str:
        """The label and its display unit: ``min border distance, body [m]``."""
        unit = "%" if self.ratio else self.unit
        return f"{self.label} [{unit}]" if unit not in ("", "count") else self.label

    @property
    def stored_heading(self) -> str:
        """The label and the unit as stored (a ratio in [0, 1]: ``-``)."""
        return f"{self.label} [{self.unit}]" if self.unit != "count" else self.label

    def format(self, value: object) -> str:
        """``value`` as a table prints it (``n/a`` for None)."""
        return "n/a" if value is None else self.fmt.format(value)


def _curve(key: str, label: str, unit: str, fmt: str, kind: Kind, short: str = "") -> Metric:
    return Metric(key, label, unit, fmt, kind, "curve", short)


#: every metric, in the order a reader meets them: corridor, tracking, comfort, grip, then
#: the run's ending, counters and traffic
CATALOG: tuple[Metric, ...] = (
    _curve("steps", "steps", "count", "{}", "run"),
    _curve("border_violation_ratio", "border violation, body", "-", "{:.2%}", "safety",
           "viol. [%]"),
    _curve("centre_line_violation_ratio", "centre-line violation, body", "-", "{:.2%}",
           "safety"),
    _curve("road_edge_violation_ratio", "road-edge violation, body", "-", "{:.2%}", "safety"),
    _curve("lateral_only_violation_ratio", "border violation, lateral only", "-", "{:.2%}",
           "safety"),
    _curve("min_border_distance_m", "min border distance, body", "m", "{:.3f}", "safety",
           "border [m]"),
    _curve("min_centre_line_distance_m", "min centre-line distance, body", "m", "{:.3f}",
           "safety"),
    _curve("min_road_edge_distance_m", "min road-edge distance, body", "m", "{:.3f}",
           "safety"),
    _curve("lateral_only_min_border_distance_m", "min border distance, lateral only", "m",
           "{:.3f}", "safety"),
    _curve("rms_tracking_error_m", "rms tracking error", "m", "{:.4f}", "tracking",
           "rms track [m]"),
    _curve("max_tracking_error_m", "max tracking error", "m", "{:.4f}", "tracking"),
    _curve("max_lateral_accel_mps2", "max a_y", "m/s²", "{:.2f}", "comfort", "a_y [m/s²]"),
    _curve("max_lateral_jerk_mps3", "max lateral jerk, per step", "m/s³", "{:.2f}", "comfort"),
    _curve("max_lateral_jerk_0p5s_mps3", "max 0.5 s jerk", "m/s³", "{:.2f}", "comfort",
           "jerk .5s[m/s³]"),
    _curve("comfort_violation_ratio", "R79 violation", "-", "{:.2%}", "comfort",
           "R79 viol. [%]"),
    _curve("planned_max_lateral_accel_mps2", "max a_y of the plan", "m/s²", "{:.2f}",
           "planner", "plan a_y[m/s²]"),
    _curve("planned_border_violation_ratio", "border violation, body on the plan", "-",
           "{:.2%}", "planner", "plan viol.[%]"),
    _curve("planned_min_border_distance_m", "min border distance, body on the plan", "m",
           "{:.3f}", "planner", "plan bord.[m]"),
    _curve("max_steer_rate_radps", "max steering rate", "rad/s", "{:.3f}", "tracking"),
    _curve("max_abs_offset_m", "max offset from the lane centre", "m", "{:.3f}", "tracking"),
    _curve("max_abs_planned_offset_m", "max planned offset from the lane centre", "m",
           "{:.3f}", "planner"),
    _curve("max_friction_use", "max friction use |a| / mu g", "-", "{:.3f}", "grip"),
    _curve("beyond_grip_ratio", "beyond grip", "-", "{:.2%}", "grip"),
    Metric("seed", "seed", "count", "{}", "run"),
    Metric("end_station_m", "end station", "m", "{:.0f}", "ending"),
    Metric("end_time_s", "end time", "s", "{:.1f}", "ending"),
    Metric("end_curve", "curve it ended in", "count", "{}", "ending", optional=True),
    Metric("end_border_distance_m", "border distance at the end, body", "m", "{:.3f}",
           "ending"),
    Metric("end_friction_use", "friction use at the end (beyond grip)", "-", "{:.2f}",
           "ending", optional=True),
    Metric("left_road", "left the road", "count", "{}", "ending"),
    Metric("worst_curve", "curve of the least border distance", "count", "{}", "safety",
           optional=True),
    Metric("lane_transitions", "lane changes where the lane ended", "count", "{}", "run"),
    Metric("replans", "replans", "count", "{}", "planner"),
    Metric("planner_fallbacks", "planner fallbacks", "count", "{}", "planner"),
    Metric("planner_stale_skips", "replans skipped on a stale lane", "count", "{}", "planner",
           optional=True),
    Metric("planner_event_replans", "replans on an event", "count", "{}", "planner",
           optional=True),
    Metric("planner_accel_limited", "replans with the a_y limit acting", "count", "{}",
           "planner", optional=True),
    Metric("speed_curve_unmet", "steps over the speed envelope's a_y limit", "count", "{}",
           "comfort", optional=True),
    Metric("planner_accel_unmet", "replans whose a_y limit was not met", "count", "{}",
           "planner", optional=True),
    Metric("planner_margin_kept", "replans scaled back to the lane margin", "count", "{}",
           "planner", optional=True),
    Metric("planner_margin_unmet", "replans whose lane margin was not kept", "count", "{}",
           "planner", optional=True),
    Metric("planner_short_preview", "replans on a short preview", "count", "{}", "planner",
           optional=True),
    Metric("sensor_measurements", "camera measurements", "count", "{}", "run"),
    Metric("sensor_dropouts", "camera dropouts", "count", "{}", "run"),
    Metric("sensor_short_fits", "camera fits on a short view", "count", "{}", "run"),
    Metric("traffic_vehicles_seen", "traffic vehicles seen", "count", "{}", "traffic",
           optional=True),
    Metric("traffic_vehicles_in_simulation_mean", "traffic vehicles in the simulation, mean",
           "count", "{:.1f}", "traffic", optional=True),
    Metric("min_gap_ahead_m", "min gap to the vehicle ahead", "m", "{:.2f}", "traffic",
           optional=True),
    Metric("min_time_to_collision_s", "min time to collision ahead", "s", "{:.2f}", "traffic",
           optional=True),
    Metric("near_misses", "near misses", "count", "{}", "traffic", optional=True),
    Metric("sumo_lateral_mismatch_max_m", "max SUMO lateral mismatch", "m", "{:.3f}",
           "traffic", optional=True),
    Metric("min_lateral_gap_oncoming_m", "min gap to oncoming", "m", "{:.2f}", "traffic",
           optional=True),
    Metric("mean_lateral_gap_oncoming_m", "mean gap to oncoming", "m", "{:.2f}", "traffic",
           optional=True),
    Metric("min_longitudinal_gap_oncoming_m", "min gap ahead to oncoming, over the centre line",
           "m", "{:.2f}", "traffic", optional=True),
    Metric("centre_line_crossings_with_oncoming", "centre-line crossings, oncoming near",
           "count", "{}", "traffic", optional=True),
    Metric("oncoming_passings", "oncoming vehicles passed", "count", "{}", "traffic",
           optional=True),
    Metric("collisions_sumo", "collisions (SUMO)", "count", "{}", "traffic", optional=True),
    Metric("collisions_footprint", "collisions (bodies)", "count", "{}", "traffic",
           optional=True),
)  # fmt: skip

BY_KEY: dict[str, Metric] = {m.key: m for m in CATALOG}
#: the figures :func:`sim.run.metrics.summarize` gives for the route and each curve
CURVE_KEYS: tuple[str, ...] = tuple(m.key for m in CATALOG if m.scope == "curve")
#: the figures of the whole run only (its ending, counters, traffic)
RUN_KEYS: tuple[str, ...] = tuple(m.key for m in CATALOG if m.scope == "run")
#: the run's non-numeric fields beside the catalog's numbers
RECORDS = ("scenario", "end_reason", "curves", "lane_changes", "unmeasured")


def metric(key: str) -> Metric:
    """The catalog's entry of ``key`` (a curve's ``curves.N.<key>`` too); KeyError saying
    why when there is none."""
    why = unknown_metric(key)
    if why:
        raise KeyError(why)
    return BY_KEY[key.rsplit(".", 1)[-1]]


def select(*keys: str) -> tuple[Metric, ...]:
    """The catalog's entries of ``keys``, in that order (a surface's columns)."""
    return tuple(BY_KEY[k] for k in keys)


def unknown_metric(key: str) -> str | None:
    """Why ``key`` names no number of a run's metrics (None: it does). A curve's figure is
    ``curves.<number>.<key>``.

    >>> unknown_metric("min_border_distance_m") is None
    True
    >>> unknown_metric("curves.2.rms_tracking_error_m") is None
    True
    >>> "(did you mean 'min_border_distance_m'?)" in unknown_metric("min_border_distanse_m")
    True
    """
    if key in BY_KEY:
        return None
    parts = key.split(".")
    if len(parts) == 3 and parts[0] == "curves" and parts[1].isdigit():
        if parts[2] in CURVE_KEYS:
            return None
        return f"a curve has no metric '{parts[2]}'; allowed: {list(CURVE_KEYS)}"
    near = [k for k in BY_KEY if _close(key, k)]
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    return (
        f"'{key}' is not a numeric key of metrics.json{hint}; allowed: {list(CURVE_KEYS)}, "
        f"the run's counters and end figures ({', '.join(RUN_KEYS)}), or curves.<number>.<metric>"
    )


def _close(a: str, b: str) -> bool:
    """Whether two keys are one typo apart (a letter changed, added, dropped or swapped)."""
    import difflib

    return difflib.SequenceMatcher(None, a, b).ratio() >= 0.9


@dataclass(frozen=True)
class Signal:
    """One per-step series of a run that a requirement may name (``[requirements]``,
    :mod:`sim.config.stl`); each is a column of ``timeseries.parquet`` under its name
    when a requirement names it, so that anyone can recompute the robustness."""

    name: str
    unit: str
    what: str  # its meaning and sign


#: the signals a requirement's formula may name: the per-step series behind the metrics
#: (computed in :func:`sim.run.requirements.signal`), at every step of the run
SIGNALS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("t", "s", "the loop's time, k dt"),
        Signal("lateral_offset", "m", "the rear axle's offset from the lane centre, + left"),
        Signal("border_distance", "m", "the body's least distance to its lane's borders, "
               "negative outside (min_border_distance_m is its minimum)"),
        Signal("road_edge_distance", "m", "the body's distance to the road's edge, negative "
               "over it (min_road_edge_distance_m)"),
        Signal("centre_line_distance", "m", "the body's distance to the lane's left border "
               "(the centre line of a two-way road), negative over it"),
        Signal("lateral_accel", "m/s²", "the body's acceleration normal to its velocity, + "
               "left (max_lateral_accel_mps2 is the largest magnitude)"),
        Signal("lateral_jerk", "m/s³", "its rate of change (max_lateral_jerk_mps3)"),
        Signal("speed", "m/s", "the car's speed"),
        Signal("steer", "rad", "the road-wheel angle, + left"),
        Signal("steer_rate", "rad/s", "its rate of change"),
        Signal("yaw_rate", "rad/s", "the car's yaw rate, + counter-clockwise"),
        Signal("curvature", "1/m", "the road's curvature at the car's station, + left"),
        Signal("planned_border_distance", "m", "the body on the planned path abreast the car: "
               "its least distance to the lane's borders, negative outside"),
        Signal("grip", "-", "the friction use, what the tyres are asked over what the road "
               "gives (above 1: beyond grip)"),
        Signal("tracking_error", "m", "the car's offset from the planned path, + left"),
    )
}  # fmt: skip

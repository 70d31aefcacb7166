"""A search's value objects: its space (:class:`Param`), its objective, the spec read from
a file (:class:`SearchSpec`) and a node search's drive (:class:`NodeTask`)."""

from __future__ import annotations

import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field

from sim.config.bounds import Bound, metric_value
from sim.config.errors import SweepError
from sim.config.validate import FileModel, RunTimeout

DIRECTIONS = ("minimize", "maximize")
NODE_METRIC = "node_fit_cost_m"  # the mean fitted-path-to-human distance over the windows
#: keys a resume may change: they do not change what the trials draw
RESUMABLE = ("trials", "worst", "bound", "timeout", "name")
MAX_TRIALS = 100_000
MAX_GRID = 100_000
STUDY = "study.db"
Sampler = Literal["tpe", "cmaes", "random", "grid"]
SAMPLERS: tuple[str, ...] = typing.get_args(Sampler)
Name = Annotated[str, Field(min_length=1, max_length=200, pattern=r"\S")]
Seed = Annotated[int, Field(ge=0, le=2**32 - 1)]
Trials = Annotated[int, Field(ge=1, le=MAX_TRIALS)]


class SearchHead(FileModel):
    """``[search]`` of a scenario search (``kind = "scenario"``, the default)."""

    kind: Literal["scenario"] = "scenario"
    name: Name | None = None  # the file's stem
    base: str = Field(min_length=1, description="the scenario file to vary, a path")
    objective: dict[str, Any] = Field(
        description='e.g. { metric = "min_border_distance_m", direction = "minimize" }'
    )
    trials: Trials = 100
    seed: Seed = 0
    sampler: Sampler = "tpe"
    timeout: RunTimeout = 600.0  # [s] per trial
    worst: int = Field(5, ge=0, le=1000)  # trials kept in worst/
    stop_at_first: bool = False
    bound: str | None = None  # "metric OP number", drawn on the report's map


class NodeSearchHead(FileModel):
    """``[search]`` of a node-distance search (``kind = "nodes"``): a drive, not a scenario."""

    kind: Literal["nodes"]
    name: Name | None = None
    drive: str = Field(min_length=1, description="the recorded drive, a path")
    map: str | None = None  # its net (None: the drive's own)
    direction: Literal["forward", "backward"] | None = None
    window: int = Field(400, ge=10, le=10**6)  # [samples] per window
    step: int = Field(400, ge=1, le=10**6)  # [samples] between windows
    cost: Literal["paper", "authors"] = "paper"
    max_windows: int | None = Field(None, ge=1, le=10**6)
    initial: list[float] | None = None  # [m] the start (None: optimize-nodes' default)
    objective: dict[str, Any] = Field(default_factory=lambda: {"metric": NODE_METRIC})
    trials: Trials = 200
    seed: Seed = 0
    sampler: Sampler = "cmaes"
    bound: str | None = None


class SearchFile(FileModel):
    """A scenario search's file."""

    search: SearchHead = Field(description="a [search] table: base, objective, trials, ...")
    space: dict[str, Any] = Field(min_length=1, description="a [space] table of parameters")
    road: dict[str, Any] | None = None  # fixed options of the generated road


class NodeSearchFile(FileModel):
    """A node search's file: ``[search]`` and ``[space]`` only."""

    search: NodeSearchHead
    space: dict[str, Any] = Field(min_length=1, description="a [space] of node distances")


class SearchError(SweepError):
    """A search file or study that cannot be used; the message names the file and key."""


@dataclass(frozen=True)
class Param:
    """One dimension of the space: a range (``low``, ``high``, ``step``, ``log``) or
    ``choices``."""

    key: str
    low: float = 0.0
    high: float = 0.0
    step: float | None = None
    log: bool = False
    choices: tuple[Any, ...] = ()
    integer: bool = False  # low, high and step are integers: an integer parameter

    def distribution(self) -> Any:
        """The optuna distribution of this dimension."""
        import optuna

        if self.choices:
            return optuna.distributions.CategoricalDistribution(list(self.choices))
        if self.integer:
            return optuna.distributions.IntDistribution(
                int(self.low), int(self.high), log=self.log, step=int(self.step or 1)
            )
        return optuna.distributions.FloatDistribution(
            self.low, self.high, log=self.log, step=self.step
        )

    def grid(self) -> list[Any]:
        """Every value of the dimension (the grid sampler's)."""
        if self.choices:
            return list(self.choices)
        n = round((self.high - self.low) / (self.step or 1.0))
        vals = [round(self.low + i * (self.step or 1.0), 12) for i in range(n + 1)]
        return [round(v) for v in vals] if self.integer else [float(v) for v in vals]


@dataclass(frozen=True)
class Objective:
    """What a trial scores: a metric to minimise or maximise, or a bound's robustness."""

    metric: str
    direction: str = "minimize"
    violate: Bound | None = None
    requirement: str | None = None  # falsify this requirement: its robustness below 0

    def value(self, metrics: dict[str, Any]) -> float:
        """The trial's objective (KeyError when the metric is not a number of the run)."""
        x = metric_value(metrics, self.metric)
        return x if self.violate is None else robustness(self.violate, x)

    def text(self) -> str:
        """``minimize min_border_distance_m`` or ``violate min_border_distance_m >= 0.2``."""
        if self.requirement is not None:
            return f"falsify requirement {self.requirement}"
        if self.violate is not None:
            return f"violate {self.bound_text()}"
        return f"{self.direction} {self.metric}"

    def bound_text(self) -> str:
        """The bound to break (``min_border_distance_m >= 0.2``), or ``''``."""
        b = self.violate
        return "" if b is None else f"{b.key} {b.op} {b.value:g}"


def robustness(bound: Bound, x: float) -> float:
    """How far ``x`` keeps ``bound``: above 0 where it holds, below 0 where it is broken,
    0 at the limit (held by ``>=``, ``<=`` and ``==``; broken by ``>`` and ``<``: see
    :func:`breaks`). ``==`` holds within 1e-12, as in the checks."""
    if bound.op in (">=", ">"):
        return x - bound.value
    if bound.op in ("<=", "<"):
        return bound.value - x
    return 1e-12 - abs(x - bound.value)


def breaks(bound: Bound, r: float) -> bool:
    """Whether a trial of robustness ``r`` breaks ``bound`` (a counter-example)."""
    return r < 0.0 or (r == 0.0 and bound.op in (">", "<"))


@dataclass(frozen=True)
class SearchSpec:
    """A search file, read and checked."""

    name: str
    path: Path
    base_path: Path
    base: dict[str, Any]
    objective: Objective
    space: tuple[Param, ...]
    trials: int = 100
    seed: int = 0
    sampler: str = "tpe"
    timeout: float = 600.0
    worst: int = 5
    stop_at_first: bool = False
    bound: Bound | None = None  # drawn on the report's map
    road: dict[str, Any] | None = None
    #: what a resume compares: everything of the file but the trial budget
    fingerprint: dict[str, Any] = field(default_factory=dict)
    nodes: NodeTask | None = None  # kind = "nodes": the drive whose node fit is searched

    def distributions(self) -> dict[str, Any]:
        """The optuna distributions, by key."""
        return {p.key: p.distribution() for p in self.space}


@dataclass(frozen=True)
class NodeTask:
    """A node-distance search: the drive, its road and the windows' settings
    (:class:`sim.study.calibrate.NodeCost`)."""

    drive: str
    map: str | None = None
    direction: str | None = None
    window: int = 400
    step: int = 400
    cost: str = "paper"
    max_windows: int | None = None
    initial: tuple[float, ...] = (50.0, 100.0, 150.0)

    def distances(self, params: dict[str, Any]) -> tuple[float, ...]:
        """The node distances of a trial: the start, with the searched ones set."""
        d = list(self.initial)
        for k, v in params.items():
            d[int(k.rsplit(".", 1)[1])] = float(v)
        return tuple(d)

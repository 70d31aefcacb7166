"""A competition test: its road points, interpolated and checked (``RoadTest``), made by
``RoadTestFactory.create_road_test(points)`` as the competition's generators make them."""

from __future__ import annotations

import json
from typing import Any

from sim.ecosystem.sbft import road as sbft_road


class RoadTest:
    """A test's road: ``id`` (set when executed), ``road_points``, ``interpolated_points``,
    ``is_valid`` and ``validation_message`` (set when checked), ``get_road_length()`` and
    ``to_json()``; and, once executed, ``test_outcome``, ``description`` and
    ``execution_data``."""

    def __init__(self, road_points: Any) -> None:
        self.id: int | None = None
        self.road_points = road_points
        points = sbft_road.as_points(road_points)
        self.interpolated_points: list[tuple[float, float]] = []
        if not isinstance(points, str) and sbft_road.MIN_POINTS <= len(points) <= (
            sbft_road.MAX_POINTS
        ):
            try:
                nodes = sbft_road.interpolate(points)
                self.interpolated_points = [(float(x), float(y)) for x, y in nodes]
            except (ValueError, TypeError, ArithmeticError):
                pass
        self.is_valid: bool | None = None
        self.validation_message: str | None = None
        self.test_outcome: str | None = None
        self.description: str | None = None
        self.execution_data: list[list[Any]] = []
        self.ldmsim: dict[str, Any] = {}

    def set_validity(self, is_valid: bool, message: str) -> None:
        self.is_valid, self.validation_message = is_valid, message

    def get_road_length(self) -> float:
        """The length [m] of the interpolated road (0: it cannot be interpolated)."""
        import numpy as np

        if len(self.interpolated_points) < 2:
            return 0.0
        return sbft_road.road_length(np.asarray(self.interpolated_points))

    def to_dict(self) -> dict[str, Any]:
        """The competition's keys, and ldmsim's own metrics under ``ldmsim``."""
        points = sbft_road.as_points(self.road_points)
        return {
            "id": self.id,
            "is_valid": self.is_valid,
            "validation_message": self.validation_message,
            "road_points": points if not isinstance(points, str) else [],
            "interpolated_points": self.interpolated_points,
            "test_outcome": self.test_outcome,
            "description": self.description,
            "execution_data": self.execution_data,
            "ldmsim": self.ldmsim,
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict())


class RoadTestFactory:
    """``RoadTestFactory.create_road_test(points)``: the competition's way to make a test."""

    @staticmethod
    def create_road_test(road_points: Any) -> RoadTest:
        return RoadTest(road_points)

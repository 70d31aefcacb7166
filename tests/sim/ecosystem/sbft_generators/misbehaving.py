"""Generators in the competition's style that misbehave (tests of ldmsim sbft generate)."""

import math
import random
import time

import numpy as np
from code_pipeline.tests_generation import RoadTestFactory


class Arcs:
    """Arcs of random radius (seeded through Python's random and numpy's global one)."""

    def __init__(self, executor=None, map_size=None):
        self.executor, self.map_size = executor, map_size

    def start(self):
        while not self.executor.is_over():
            radius = random.uniform(40.0, 200.0)
            turn = float(np.random.uniform(0.3, 1.2))  # noqa: NPY002 (seeded by --seed)
            points = [
                (20.0 + radius * math.sin(a), 20.0 + radius * (1 - math.cos(a)))
                for a in np.linspace(0.0, turn, 6)
            ]
            self.executor.execute_test(RoadTestFactory.create_road_test(points))


class Old2021:
    """The 2021 edition: the time budget in the constructor, seconds from the executor."""

    def __init__(self, time_budget=None, executor=None, map_size=None):
        self.executor, self.budget = executor, time_budget

    def start(self):
        while self.executor.get_remaining_time() > 0:
            self.executor.execute_test(RoadTestFactory.create_road_test([(10, 10), (10, 150)]))


class RaisesInInit:
    def __init__(self, executor=None, map_size=None):
        raise RuntimeError("the generator's own bug")


class RaisesInStart:
    def __init__(self, executor=None, map_size=None):
        self.executor = executor

    def start(self):
        self.executor.execute_test(RoadTestFactory.create_road_test([(10, 10), (10, 150)]))
        raise ValueError("broke after one test")


class Busy:
    """Never calls execute_test and never returns."""

    def __init__(self, executor=None, map_size=None):
        pass

    def start(self):
        while True:
            time.sleep(0.01)


class SwallowsEverything:
    """Catches every Exception around execute_test and goes on."""

    def __init__(self, executor=None, map_size=None):
        self.executor = executor

    def start(self):
        while True:
            try:  # noqa: SIM105 (as a generator writes it)
                self.executor.execute_test(RoadTestFactory.create_road_test([(10, 10), (10, 150)]))
            except Exception:
                pass


class Garbage:
    """Roads that are not roads."""

    def __init__(self, executor=None, map_size=None):
        self.executor = executor

    def start(self):
        for points in (
            [(1, 2)],
            "abc",
            [(0, float("nan")), (1, 1)],
            [(1e9, 0), (0, 0)],
            [("a", "b"), (1, 2)],
            [(10, 10), (10, 150)],
        ):
            self.executor.execute_test(RoadTestFactory.create_road_test(points))


class ReadsByName:
    """Reads its records by field, as the competition's sample generators do."""

    def __init__(self, executor=None, map_size=None):
        self.executor = executor
        self.seen = []

    def start(self):
        while not self.executor.is_over():
            _, _, data = self.executor.execute_test(
                RoadTestFactory.create_road_test([(10, 10), (10, 150)])
            )
            self.seen.append(max(state.oob_percentage for state in data))


class AlwaysInvalid:
    """Roads too sharp, forever: a test budget alone never ends it."""

    def __init__(self, executor=None, map_size=None):
        self.executor = executor

    def start(self):
        while not self.executor.is_over():
            self.executor.execute_test(
                RoadTestFactory.create_road_test([(50, 50), (70, 50), (70, 70), (50, 70)])
            )


class SwallowsTheStop:
    """Catches everything, BaseException too, and goes on."""

    def __init__(self, executor=None, map_size=None):
        self.executor = executor

    def start(self):
        while True:
            try:
                self.executor.execute_test(RoadTestFactory.create_road_test([(10, 10), (10, 150)]))
                time.sleep(0.01)
            except BaseException:
                pass

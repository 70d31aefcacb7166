"""A test generator in the SBFT CPS tool competition's style (its 2022 API), as the
competition's sample generators are written: roads as random walks of 25 m steps that
turn a little at each point, inside the map. Run against ldmsim unmodified:

    ldmsim sbft generate --module-path examples --module-name sbft_random_generator \
        --class-name RandomWalkGenerator --test-budget 50 --seed 1 -o out/sbft
"""

import math
import random

from code_pipeline.tests_generation import RoadTestFactory


class RandomWalkGenerator:
    """Random-walk roads until the executor's budget is over."""

    def __init__(self, executor=None, map_size=None):
        self.executor = executor
        self.map_size = map_size
        self.outcomes = []

    def _road(self):
        margin = 20.0
        x = random.uniform(margin, self.map_size - margin)
        y = random.uniform(margin, self.map_size - margin)
        heading = random.uniform(-math.pi, math.pi)
        points = [(x, y)]
        for _ in range(random.randint(4, 12)):
            heading += random.uniform(-0.45, 0.45)
            x, y = x + 25.0 * math.cos(heading), y + 25.0 * math.sin(heading)
            if not (
                margin <= x <= self.map_size - margin and margin <= y <= self.map_size - margin
            ):
                break
            points.append((x, y))
        return points

    def start(self):
        while not self.executor.is_over():
            test = RoadTestFactory.create_road_test(self._road())
            outcome, _description, _data = self.executor.execute_test(test)
            self.outcomes.append(outcome)

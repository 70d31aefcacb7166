"""A generator that reaches further into the competition's pipeline than ldmsim provides."""

from code_pipeline.visualization import RoadTestVisualizer  # noqa: F401


class Further:
    def __init__(self, executor=None, map_size=None):
        self.executor = executor

    def start(self):
        pass

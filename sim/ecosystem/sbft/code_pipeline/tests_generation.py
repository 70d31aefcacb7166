"""``from code_pipeline.tests_generation import RoadTestFactory`` (this package's doc)."""

from sim.ecosystem.sbft.tests import RoadTest, RoadTestFactory

__all__ = ["RoadTest", "RoadTestFactory"]

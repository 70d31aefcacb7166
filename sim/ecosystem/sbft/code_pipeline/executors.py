"""``from code_pipeline.executors import AbstractTestExecutor`` (this package's doc)."""

from sim.ecosystem.sbft.generate import Executor as AbstractTestExecutor

__all__ = ["AbstractTestExecutor"]

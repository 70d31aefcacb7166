"""File schemas and loaders: scenarios, sweeps' bounds, parameter files, drives, TOML; the
world's parameter sets (car, camera, traffic, route, speed); the errors a user's input
can cause; where the shipped data lives.

May import: ``planner`` (its parameter sets), ``controllers`` (theirs), the standard
library, numpy, pydantic, pyarrow. Nothing else of ``sim``.
"""

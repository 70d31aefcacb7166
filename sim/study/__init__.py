"""The paper's study: synthetic human drivers and their drives, calibration of the offset
models on drives, node-distance optimisation, the evaluation over a population.

May import: ``sim.run``, ``sim.world``, ``sim.config``, ``planner``, ``controllers``.
"""

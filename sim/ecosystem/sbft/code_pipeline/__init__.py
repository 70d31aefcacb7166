"""ldmsim's own ``code_pipeline``: the part of the SBFT CPS tool competition's pipeline
that its test generators use, written from the competition's description (none of its
code). It is importable as ``code_pipeline`` only while ``ldmsim sbft generate`` runs a
generator (it is never installed as a top-level package: the competition's own would
clash with it).

Provided: ``code_pipeline.tests_generation.RoadTestFactory`` (``create_road_test``) and
``RoadTest``; ``code_pipeline.executors.AbstractTestExecutor`` (the executor a generator
is given: ``execute_test``, ``is_over``, ``get_remaining_time``). Anything else of the
competition's pipeline (its visualisation, BeamNG's executor, its validation module) is
not: importing it is an error naming the missing module.

May import: ``sim.ecosystem.sbft``'s modules, nothing else.
"""

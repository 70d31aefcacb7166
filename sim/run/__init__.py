"""One closed-loop run: the parts of a scenario (``assemble``), the loop (``loop``), its
record (``result``), its metrics (``metrics``, pure functions of a record and a road) and
the one run path with its outputs (``runner.run_scenario``).

May import: ``sim.world``, ``sim.config``, ``planner``, ``controllers``.
"""

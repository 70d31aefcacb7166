"""Figures and HTML pages: maps, run figures, the sweep report, the study's report.
matplotlib is imported here and nowhere else.

May import: ``sim.batch``, ``sim.study``, ``sim.run``, ``sim.world``, ``sim.config``.
"""

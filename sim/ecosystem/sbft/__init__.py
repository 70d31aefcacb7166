"""The SBFT CPS tool competition's test generators run against ldmsim.

- :mod:`sim.ecosystem.sbft.road`: a test's points interpolated, checked and made a road
  as the competition makes them;
- :mod:`sim.ecosystem.sbft.execute`: one test driven by the system under test, the
  competition's oracle and records beside ldmsim's own verdict;
- :mod:`sim.ecosystem.sbft.generate`: a generator run unmodified, its budgets and its
  outputs; :mod:`sim.ecosystem.sbft.code_pipeline`: the part of the competition's API a
  generator imports, importable only while it runs.

May import: what ``sim.ecosystem`` may, shapely and scipy; never a generator's own
modules at import time (they are loaded by name, while a generation runs).
"""

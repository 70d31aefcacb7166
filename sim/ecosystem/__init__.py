"""Glue to the field's tools: the gymnasium environment and highway-env's road, vehicles and
renderer on our maps.

May import: everything below it (``sim.report`` and down), gymnasium, highway-env.
"""

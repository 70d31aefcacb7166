"""Glue to the field's tools: the gymnasium environment, highway-env's road, vehicles and
renderer on our maps, CommonRoad in and out and OpenSCENARIO out.

May import: everything below it (``sim.report`` and down), gymnasium, highway-env,
commonroad-io, scenariogeneration.
"""

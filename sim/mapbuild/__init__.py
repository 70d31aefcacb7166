"""Offline map building: designing an alignment (PI method, the M62 reconstruction),
writing OpenDRIVE, running netconvert, writing the map metadata.

May import: ``sim.world`` (alignment, geometry, projection), ``sim.config``, ``planner``.
"""

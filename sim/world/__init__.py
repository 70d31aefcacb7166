"""The runtime world: road geometry from SUMO nets (sumolib), the polyline Frenet frame,
alignments and the map projection, the lane camera, the bicycle models, the libsumo
traffic bridge (the only libsumo user).

May import: ``sim.config``, ``planner`` (its types), numpy, scipy, sumolib, pyproj,
libsumo (``traffic`` only).
"""

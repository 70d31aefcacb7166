"""ldmsim: the world and everything that runs it; ``sim.cli`` is the ``ldmsim`` command.

Sub-packages, lowest first (a package imports only its own modules and lower layers;
``planner`` and ``controllers`` sit below them all and never import ``sim``):

1. ``config``    file schemas and loaders, parameter sets of the world, errors
2. ``world``     road geometry, lane camera, vehicle models, the libsumo bridge
3. ``mapbuild``  offline: alignment design, OpenDRIVE, netconvert
3. ``run``       one closed-loop run: assembly, loop, result, metrics, outputs
4. ``batch``     sweeps and CI gates
4. ``study``     the paper's study: synthetic humans, drivers, calibration, evaluation
5. ``report``    figures and HTML (matplotlib only here)
6. ``ecosystem`` gymnasium and highway-env
7. ``cli``       the command line

``tests/test_architecture.py`` checks these arrows, lazy imports included.
"""

"""CommonRoad in and out, through commonroad-io (TUM's reference reader and writer).

**In** (``ldmsim map import scenario.xml -o DIR``). The route is a chain of successor
lanelets: the one from the planning problem's initial lanelet to its goal (the shortest
by length; a goal given by position is the lanelet under the goal's centre), on past the
goal while each lanelet has one successor (the camera looks ahead), or the lanelets named
with ``--lanelets``. Each route lanelet becomes a SUMO edge (id
``l<lanelet id>``) whose lanes are the route lanelet and its same-direction neighbours
(rightmost first), each lane on its lanelet's own centre line (the mean of its bounds)
and as wide as its bounds are apart on average (a SUMO lane has one width). When every
route lanelet has an oncoming neighbour on its left, those neighbours make the opposite
direction. Successor links become the lanes' connections. ``DIR/<stem>.map.json`` names
the two directions' edges; ``DIR/scenario.toml`` drives the mid-lane baseline from the
initial state (station, speed) to the goal (its station, and its last time step as the
duration). The initial position is taken as the rear axle.

Before any of that the file is checked: it must be CommonRoad XML with lanelets, every
bound with at least two finite points, left and right bounds of one length that do not
cross (the left bound left of the right one at every vertex), links that name lanelets
of the file, and a route that does not break. Each refusal is one line naming the file
and the lanelet.

Lost on the way in: traffic signs and lights (speed limits: every lane gets
``DEFAULT_SPEED``), obstacles, lanelets off the route and its neighbours, width changes
within a lanelet (its mean width is kept).

**Out** (``ldmsim export commonroad SRC -o X.xml``, :func:`export_commonroad`). The part
of the route a scenario drives (``EXPORT_BEHIND`` behind its start to a view range past
its stop) as a chain of lanelets, one per SUMO edge, bounds every ``EXPORT_SPACING``
metres, each with its left neighbour (oncoming or same direction, as wide as the net's
lane) unless ``--lanes ego``; the planning problem (the start's pose and set-point, the
stop as a goal rectangle within the run's step budget); from a run folder, the driven
body as the ego's dynamic obstacle (its centre, heading, speed and steering every step).
The file is checked against the schema commonroad-io ships before it is moved into place.

Stages (each a module of this package): :mod:`~sim.ecosystem.commonroad.lanelets` reads and
checks the lanelets, :mod:`~sim.ecosystem.commonroad.route` finds the route,
:mod:`~sim.ecosystem.commonroad.to_sumo` writes the SUMO net, its map.json and the
scenario, :mod:`~sim.ecosystem.commonroad.export` writes CommonRoad out.

May import: what ``sim.ecosystem`` may, and commonroad-io.
"""

from sim.ecosystem.commonroad.export import (
    Exported,
    commonroad_scenario,
    commonroad_xsd,
    export_commonroad,
    lanelet_network,
)
from sim.ecosystem.commonroad.lanelets import DEFAULT_SPEED, RawLanelet, read_lanelets
from sim.ecosystem.commonroad.route import Problem, read_problem, route_lanelets
from sim.ecosystem.commonroad.to_sumo import Imported, import_commonroad
from sim.ecosystem.output import schema_errors  # where the export checks its file

__all__ = [
    "DEFAULT_SPEED",
    "Exported",
    "Imported",
    "Problem",
    "RawLanelet",
    "commonroad_scenario",
    "commonroad_xsd",
    "export_commonroad",
    "import_commonroad",
    "lanelet_network",
    "read_lanelets",
    "read_problem",
    "route_lanelets",
    "schema_errors",
]

"""A recorded drive placed on its road, checked before any evaluation work: the road it
names (or ``--map``), driven the way it says, within two lane widths of that lane.

Light on purpose (the road and the drive file only): ``ldmsim evaluate --drive`` calls it
before it loads the evaluation and its report, so a drive on the wrong road or the wrong
way is said in about a second.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.config.errors import DriveError
from sim.world.road import Road


@dataclass(frozen=True)
class Placement:
    """Where a drive is on its road: the net, the direction, and its stations/offsets."""

    net: str
    way: str
    road: Road
    s: Any  # [m] the drive's stations along the road
    d: Any  # [m] its offsets from the lane's centre


def place_drive(
    drive: Any, drive_path: str | Path, net: str | Path | None, direction: str | None
) -> Placement:
    """The drive (a loaded ``Drive``) on ``net`` (default: the one it names) in
    ``direction`` (default: its own, else forward); a ``DriveError`` naming the drive file
    where it runs against that direction or lies beyond two lane widths of the lane."""
    where = net or drive.map
    if where is None:
        raise DriveError(f"{drive_path}: the drive names no map; give --map NET")
    way = direction or drive.direction or "forward"
    road = Road.from_net(where, way)
    s_drive, d_drive = road.to_frenet(drive.x, drive.y)
    ahead = float(np.median(np.sign(np.diff(s_drive))))
    if ahead < 0.0:  # the drive runs against the direction it is scored in
        raise DriveError(
            f"{drive_path}: its positions run backward along the road's {way} direction "
            f"(the drive says {drive.direction or 'nothing'}): give --direction "
            f"{'backward' if way == 'forward' else 'forward'}"
        )
    near = float(np.median(np.abs(d_drive)))
    if near > 2.0 * road.lane_width:
        raise DriveError(
            f"{drive_path}: the drive is {near:.0f} m from the road's {way} lane (median): "
            f"not a drive of {where}? (--map)"
        )
    return Placement(str(where), way, road, s_drive, d_drive)

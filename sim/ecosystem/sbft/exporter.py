"""``ldmsim sbft export``: a scenario's road (or a run's) as a competition test.

The road's centre line (the ego lane's centre, half the lane's width to its left: the
competition's car drives the right lane of a two-lane road) from the scenario's start to
its stop, sampled every ``SPACING`` metres (fewer, wider steps where that would pass the
competition's 500 points), moved so that it starts ``MARGIN`` metres inside the map's
corner. The test keeps the competition's keys; ``ldmsim.map_size`` says the map it needs
(a suite road of kilometres does not fit the default 200 m: give ``--map-size``), and
``ldmsim.source`` where it came from. A road whose turns are tighter than the
competition's 47 m is written all the same: the competition would call it invalid, and
so does ``sbft run`` (its message says so).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.config.errors import UserError
from sim.ecosystem.sbft import road as sbft_road

SPACING = 10.0  # [m] between the test's road points
MARGIN = 10.0  # [m] from the map's edges


@dataclass(frozen=True)
class ExportedTest:
    """What ``sbft export`` wrote."""

    path: Path
    points: int
    length: float  # [m]
    map_size: float  # [m] the square map it fits in


def export_test(source: str | Path, out: str | Path, force: bool = False) -> ExportedTest:
    """Write ``out`` (a test .json) from a scenario file or a run folder."""
    from sim.ecosystem.output import check_target, refuse_inputs, staged_file
    from sim.ecosystem.sbft.importer import written_test
    from sim.ecosystem.source import read_source

    target = Path(out)
    if target.is_dir():
        raise UserError(f"-o {target}: is a folder; -o names the test .json to write")
    # --force replaces only a test ldmsim wrote; never the source nor a file it reads
    check_target(target, force, Path(source), mark=written_test)
    src = read_source(source)
    refuse_inputs(target, src.inputs())
    road = src.road
    s = np.arange(src.start, src.stop, SPACING)
    if s.size > sbft_road.MAX_POINTS - 1:
        s = np.linspace(src.start, src.stop, sbft_road.MAX_POINTS)
    else:  # the stop itself, the last step no shorter than half the others
        s = np.append(s[:-1] if src.stop - s[-1] < 0.5 * SPACING and s.size > 1 else s, src.stop)
    x, y = road.to_xy(s, road.half_width_at(s))  # the road's centre: the lane's left border
    xy = np.column_stack([x, y])
    xy = xy - xy.min(axis=0) + MARGIN
    size = float(math.ceil(xy.max() + MARGIN))
    points = [[round(float(a), 3), round(float(b), 3)] for a, b in xy]
    record = {
        "id": 1,
        "is_valid": None,
        "validation_message": None,
        "road_points": points,
        "interpolated_points": [],
        "test_outcome": None,
        "description": None,
        "execution_data": [],
        "ldmsim": {
            "source": str(Path(source).resolve()),
            "map_size": size,
            "lane_width_m": round(float(np.median(road.halves)) * 2.0, 3),
            "route": [round(float(src.start), 3), round(float(src.stop), 3)],
        },
    }
    with staged_file(target, force, Path(source), written_test) as file:
        file.write_text(json.dumps(record), encoding="utf-8")
    return ExportedTest(target, len(points), float(src.stop - src.start), size)

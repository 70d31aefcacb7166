"""``ldmsim sbft import``: a competition test as a map folder and a scenario that ``run``,
``check``, ``export commonroad`` and ``export openscenario`` take.

The folder holds ``test.net.xml`` (the test's road built by netconvert from its nodes,
with the run-out the camera sees past the end: one 4 m lane each way, edges ``forward``
and ``backward``), ``scenario.toml`` (the system under test on that road, from the
road's first point to its last, as ``sbft generate`` drives it) and ``test.json`` (the
test as it was read).

The scenario's ``[expect]`` is the competition's oracle in ldmsim's terms:
``min_border_distance_m >= -tolerance x car width``: the car's box more than the OOB
tolerance outside its lane fails, exactly so for a car parallel to its lane (a car at
an angle to it fails a little sooner or later than the competition's share of the box);
a run that does not reach its stop fails its gate anyway (``check``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.config.errors import MapError, UserError
from sim.ecosystem.sbft import road as sbft_road
from sim.ecosystem.sbft.execute import DURATION_FACTOR, DURATION_SLACK, sut_table


@dataclass(frozen=True)
class ImportedTest:
    """What ``sbft import`` wrote."""

    net: Path
    scenario: Path
    length: float  # [m] of the test's road


def written_test(path: Path) -> bool:
    """Whether ``path`` is a test file ldmsim wrote (``sbft export``'s, or a run's record:
    a JSON object with ldmsim's own key), the only file ``--force`` replaces."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and isinstance(data.get("ldmsim"), dict)


def read_test(src: Path) -> tuple[Any, dict[str, Any]]:
    """A test file's road points and its record (a test .json, or a list of points)."""
    try:
        data = json.loads(src.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"{src}: not JSON ({exc})") from None
    if isinstance(data, dict):
        if "road_points" not in data:
            raise UserError(f"{src}: no key 'road_points' (a test .json, or a list of points)")
        return data["road_points"], data
    return data, {"road_points": data}


def _net(nodes: Any, folder: Path, speed: float) -> Path:
    from sim.mapbuild.netconvert import netconvert_binary, netconvert_error, run_netconvert

    line = sbft_road.run_out(nodes)
    shape = " ".join(f"{x:.3f},{y:.3f}" for x, y in line)
    back = " ".join(f"{x:.3f},{y:.3f}" for x, y in line[::-1])
    (folder / "test.nod.xml").write_text(
        f'<nodes><node id="start" x="{line[0, 0]:.3f}" y="{line[0, 1]:.3f}"/>'
        f'<node id="end" x="{line[-1, 0]:.3f}" y="{line[-1, 1]:.3f}"/></nodes>\n'
    )
    width = sbft_road.LANE_WIDTH
    (folder / "test.edg.xml").write_text(
        f'<edges><edge id="forward" from="start" to="end" numLanes="1" width="{width:g}" '
        f'speed="{speed:.3f}" shape="{shape}"/>'
        f'<edge id="backward" from="end" to="start" numLanes="1" width="{width:g}" '
        f'speed="{speed:.3f}" shape="{back}"/></edges>\n'
    )
    net = folder / "test.net.xml"
    cmd = [netconvert_binary(), "-n", str(folder / "test.nod.xml"), "-e",
           str(folder / "test.edg.xml"), "-o", str(net), "--no-turnarounds", "true",
           "--precision", "6", "--offset.disable-normalization", "true"]  # fmt: skip
    proc: subprocess.CompletedProcess[str] = run_netconvert(cmd, folder / "test.edg.xml")
    if proc.returncode != 0 or not net.is_file():
        raise MapError(f"netconvert could not build the test's road: {netconvert_error(proc)}")
    for f in ("test.nod.xml", "test.edg.xml"):
        (folder / f).unlink()
    return net


def import_test(
    source: str | Path, out: str | Path, scenario: str | Path | None = None,
    speed_limit: float = 70.0, oob_tolerance: float = 0.95, map_size: float = 200.0,
) -> ImportedTest:  # fmt: skip
    """Write the map folder and scenario of a test (the module docstring)."""
    from sim.config import scenario as scenario_io
    from sim.config.tomlio import dumps_toml

    src, target = Path(source), Path(out)
    points, record = read_test(src)
    checked = sbft_road.check(points, map_size)
    if not checked.valid:
        raise UserError(f"{src}: the test is INVALID: {checked.message}")
    if target.exists() and (not target.is_dir() or any(target.iterdir())):
        raise UserError(f"-o {target}: exists and is not an empty folder")
    sut, where = sut_table(scenario, speed_limit)
    vehicle = scenario_io.from_dict({**sut, "route": {"map": "x"}}, where).vehicle
    ego, _ = sbft_road.lanes(checked.nodes)
    end = float(np.sum(np.hypot(*np.diff(ego[: len(checked.nodes)], axis=0).T)))
    speed = float(sut["speed"]["value"])
    table = {
        **sut,
        "name": f"sbft_test_{record.get('id') or src.stem}",
        "route": {"map": "test.net.xml", "edges": ["forward"],
                  "start": round(vehicle.rear_overhang, 4), "stop": round(end, 3),
                  "duration": round(DURATION_FACTOR * end / speed + DURATION_SLACK, 3)},
        "expect": {"min_border_distance_m": f">= {-oob_tolerance * vehicle.width:.4f}"},
    }  # fmt: skip
    table.pop("source", None)
    target.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        net = _net(checked.nodes, stage, speed)
        note = (
            f"The SBFT competition test {src.name} ({sbft_road.road_length(checked.nodes):.0f} m"
            f"), imported by `ldmsim sbft import`; its [expect] is the competition's oracle\n"
            f"(OOB tolerance {oob_tolerance:g}) in ldmsim's terms (sim/ecosystem/sbft/importer.py)."
        )
        (stage / "scenario.toml").write_text(dumps_toml(table, note), encoding="utf-8")
        (stage / "test.json").write_text(json.dumps(record), encoding="utf-8")
        scenario_io.load(stage / "scenario.toml")  # it loads as written
        if target.exists():
            target.rmdir()
        os.replace(stage, target)
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)
    return ImportedTest(target / net.name, target / "scenario.toml",
                        sbft_road.road_length(checked.nodes))  # fmt: skip

"""OpenSCENARIO out (sim/ecosystem/openscenario.py): the files are checked against the ASAM
schema scenariogeneration ships, parsed back by scenariogeneration, and their OpenDRIVE
read back by netconvert."""

from __future__ import annotations

import math
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sim.cli import main
from sim.config.errors import UserError
from sim.config.scenario import load
from sim.ecosystem.commonroad import schema_errors
from sim.ecosystem.openscenario import TRAJECTORY_RATE, export_openscenario, schema_path
from sim.mapbuild.netconvert import netconvert_binary
from sim.world.road import Road

ROOT = Path(__file__).resolve().parents[3]
SMOKE = ROOT / "scenarios" / "smoke"


def _world(el: ET.Element) -> tuple[float, float, float]:
    w = el.find(".//WorldPosition")
    assert w is not None
    return float(w.get("x", "nan")), float(w.get("y", "nan")), float(w.get("h", "nan"))


def test_a_scenario_becomes_an_xosc_with_the_ego_its_route_and_the_maps_own_xodr(
    tmp_path: Path,
) -> None:
    scen = SMOKE / "s_curve_ldm_traffic.toml"
    done = export_openscenario(scen, tmp_path / "x")
    assert schema_errors(done.xosc, schema_path()) == []
    assert done.xodr.read_bytes() == (ROOT / "maps" / "s_curve" / "s_curve.xodr").read_bytes()
    assert done.xodr_source == "the map's own"
    root = ET.parse(done.xosc).getroot()
    assert root.find("FileHeader").get("revMinor") == "2"  # type: ignore[union-attr]
    assert root.find("RoadNetwork/LogicFile").get("filepath") == done.xodr.name  # type: ignore[union-attr]
    sc = load(scen)
    box = root.find(".//Vehicle/BoundingBox/Dimensions")
    assert box is not None
    assert float(box.get("length", "0")) == pytest.approx(sc.vehicle.length)
    assert float(box.get("width", "0")) == pytest.approx(sc.vehicle.width)
    centre = root.find(".//Vehicle/BoundingBox/Center")
    assert float(centre.get("x", "0")) == pytest.approx(  # type: ignore[union-attr]
        0.5 * sc.vehicle.length - sc.vehicle.rear_overhang
    )
    road = Road.from_net(sc.map_path())
    x0, y0, h0 = _world(root.find(".//Init//TeleportAction"))  # type: ignore[arg-type]
    px, py = road.to_xy([sc.route.start], [0.0])
    assert (x0, y0) == pytest.approx((px[0], py[0]), abs=1e-6)
    assert h0 == pytest.approx(float(road.heading_at([sc.route.start])[0]), abs=1e-6)
    speed = root.find(".//Init//AbsoluteTargetSpeed")
    assert float(speed.get("value", "0")) == pytest.approx(sc.speed.value)  # type: ignore[union-attr]
    points = root.findall(".//AssignRouteAction//Waypoint")
    stop = road.length - sc.sensor.view_range
    assert len(points) == done.waypoints == math.ceil(stop / 1000.0) + 1
    last = _world(points[-1])
    gx, gy = road.to_xy([stop], [0.0])
    assert last[:2] == pytest.approx((gx[0], gy[0]), abs=1e-6)
    assert "SUMO drives the traffic" in done.traffic_note
    names = {p.get("name") for p in root.iter("Property")}
    assert {"ldmsim_traffic", "ldmsim_source", "ldmsim_planner"} <= names
    # the same scenario gives the same file (a fixed creation date)
    again = export_openscenario(scen, tmp_path / "y")
    assert again.xosc.read_bytes() == done.xosc.read_bytes()


def test_a_run_is_replayed_by_a_follow_trajectory_action_at_5_hz(tmp_path: Path) -> None:
    run = tmp_path / "run"
    assert (
        main(["-q", "run", str(SMOKE / "s_curve_midlane_pure_pursuit.toml"), "-o", str(run)]) == 0
    )
    out = tmp_path / "x"
    assert main(["export", "openscenario", str(run), "-o", str(out)]) == 0
    (xosc,) = out.glob("*.xosc")
    assert schema_errors(xosc, schema_path()) == []
    root = ET.parse(xosc).getroot()
    vertices = root.findall(".//FollowTrajectoryAction//Polyline/Vertex")
    f = pd.read_parquet(run / "timeseries.parquet")
    every = round(1.0 / (TRAJECTORY_RATE * 0.05))
    assert every == 4
    assert len(vertices) == math.ceil(len(f) / every) + (1 if (len(f) - 1) % every else 0)
    times = np.array([float(v.get("time", "nan")) for v in vertices])
    assert times[0] == 0.0 and np.all(np.diff(times) > 0.0)
    k = 10
    x, y, h = _world(vertices[k])
    assert times[k] == pytest.approx(f.t[k * every] - f.t[0])
    assert (x, y, h) == pytest.approx((f.x[k * every], f.y[k * every], f.yaw[k * every]))
    assert _world(vertices[-1])[:2] == pytest.approx((f.x.iloc[-1], f.y.iloc[-1]))
    timing = root.find(".//FollowTrajectoryAction//Timing")
    assert timing is not None and timing.get("domainAbsoluteRelative") == "absolute"
    assert {p.get("name"): p.get("value") for p in root.iter("Property")}[
        "ldmsim_run_ended"
    ] == "completed"


def test_a_net_without_its_own_opendrive_gets_netconverts_and_it_reads_back(
    tmp_path: Path,
) -> None:
    net = tmp_path / "bare" / "s_curve.net.xml"
    net.parent.mkdir()
    shutil.copyfile(ROOT / "maps" / "s_curve" / "s_curve.net.xml", net)
    scen = net.parent / "scenario.toml"
    text = (SMOKE / "s_curve_midlane_pure_pursuit.toml").read_text()
    scen.write_text(text.replace("../../maps/s_curve/s_curve.net.xml", "s_curve.net.xml"))
    done = export_openscenario(scen, tmp_path / "x")
    assert done.xodr_source == "netconvert"
    back = tmp_path / "back.net.xml"
    proc = subprocess.run(
        [netconvert_binary(), "--opendrive-files", str(done.xodr), "-o", str(back),
         "--offset.disable-normalization", "true"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    import sumolib

    road = Road.from_net(net, cache=False)
    pts = np.array(
        [p for e in sumolib.net.readNet(str(back)).getEdges() for ln in e.getLanes()
         for p in ln.getShape()]
    )  # fmt: skip
    s, d = road.to_frenet(pts[:, 0], pts[:, 1])
    ours = np.abs(d) < 1.0  # the lanes of the ego's direction: on its lane, same frame
    assert np.abs(d[ours]).max() < 0.05
    assert s[ours].min() < 5.0 and s[ours].max() > road.length - 5.0


def test_force_replaces_only_an_earlier_export_and_a_failed_export_leaves_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scen = SMOKE / "s_curve_midlane_pure_pursuit.toml"
    out = tmp_path / "x"
    export_openscenario(scen, out)
    with pytest.raises(UserError, match=r"x: the folder exists \(-o\); give --force"):
        export_openscenario(scen, out)
    first = sorted(p.name for p in out.iterdir())
    export_openscenario(scen, out, force=True)  # an earlier export: replaced
    assert sorted(p.name for p in out.iterdir()) == first
    (out / "keep.txt").write_text("mine")  # anything else: refused, and kept
    with pytest.raises(UserError, match=r"x: --force replaces an earlier export, but the "
                       r"folder also holds keep.txt"):  # fmt: skip
        export_openscenario(scen, out, force=True)
    assert (out / "keep.txt").read_text() == "mine"
    run = tmp_path / "run"
    assert main(["-q", "run", str(scen), "-o", str(run)]) == 0
    for target in (run, run / "x"):  # the source itself, or a folder in it
        with pytest.raises(UserError, match=r"-o is, holds or lies in the source"):
            export_openscenario(run, target, force=True)
    assert (run / "timeseries.parquet").is_file()
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "timeseries.parquet").write_text("not parquet")
    deep = tmp_path / "new" / "deeper"
    assert main(["export", "openscenario", str(broken), "-o", str(deep / "y")]) == 2
    err = capsys.readouterr().err
    assert "timeseries.parquet: not a readable Parquet file" in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken", "run", "x"]  # no "new"


def test_a_plugins_scenario_exports_without_its_plugin(tmp_path: Path) -> None:
    """An export takes the road, the route, the car and the speed, never the planner's
    code: a scenario whose plugin is not installed exports, its kind named."""
    text = (SMOKE / "s_curve_midlane_pure_pursuit.toml").read_text()
    text = text.replace("../../maps/", str(ROOT / "maps") + "/")
    text = text.replace('[planner]\nkind = "midlane"', '[planner]\nkind = "not_installed_planner"')
    assert "not_installed_planner" in text
    scen = tmp_path / "plugin.toml"
    scen.write_text(text)
    done = export_openscenario(scen, tmp_path / "x")
    root = ET.parse(done.xosc).getroot()
    props = {p.get("name"): p.get("value") for p in root.iter("Property")}
    assert props["ldmsim_planner"] == "not_installed_planner"


def test_force_replaces_only_an_earlier_export_never_an_input_or_a_foreign_file(
    tmp_path: Path,
) -> None:
    """``--force`` replaced the scenario's own net (also through a symlinked folder), a
    foreign .xml, and a foreign file with a folder. It replaces only what an earlier
    export wrote: a CommonRoad file whose source says ldmsim, a folder with the marker."""
    import shutil

    from sim.config.errors import UserError
    from sim.ecosystem.commonroad import export_commonroad
    from sim.ecosystem.output import MARKER

    maps = tmp_path / "maps"
    shutil.copytree(ROOT / "maps" / "s_curve", maps / "s_curve")
    scen = tmp_path / "s.toml"
    scen.write_text((SMOKE / "s_curve_midlane_pure_pursuit.toml").read_text().replace(
        "../../maps", str(maps)))  # fmt: skip
    net = maps / "s_curve" / "s_curve.net.xml"
    before = net.read_bytes()
    (tmp_path / "link").symlink_to(maps / "s_curve")
    inputs = (net, tmp_path / "link" / "s_curve.net.xml", maps / "s_curve" / "s_curve.map.json")
    for target in inputs:  # not an earlier export, and a file the source uses: refused
        with pytest.raises(UserError, match=r"a file the source uses|this file is not one"):
            export_commonroad(scen, target, force=True)
    assert net.read_bytes() == before
    from sim.ecosystem.output import refuse_inputs

    for target in (net, tmp_path / "link", tmp_path / "link" / "s_curve.net.xml"):
        with pytest.raises(UserError, match="a file the source uses; write elsewhere"):
            refuse_inputs(target, [net])  # resolved: the symlinked folder holds the net
    export_commonroad(scen, maps / "s_curve" / "new.xml")  # a new file beside them is fine
    foreign = tmp_path / "theirs.xml"
    foreign.write_text("<notes>mine</notes>\n")
    with pytest.raises(UserError, match=r"--force replaces an earlier export, and this file"):
        export_commonroad(scen, foreign, force=True)
    assert foreign.read_text() == "<notes>mine</notes>\n"
    mine = tmp_path / "mine.xml"
    export_commonroad(scen, mine)
    export_commonroad(scen, mine, force=True)  # its own earlier export: replaced
    # OpenSCENARIO writes a folder: never over a file, nor a folder it did not write
    with pytest.raises(UserError, match="--force replaces a folder an earlier export wrote"):
        export_openscenario(scen, foreign, force=True)
    theirs = tmp_path / "theirs_dir"
    theirs.mkdir()
    (theirs / "a.xosc").write_text("<OpenSCENARIO/>")
    with pytest.raises(UserError, match=rf"this one is not.*|holds {MARKER}"):
        export_openscenario(scen, theirs, force=True)
    done = export_openscenario(scen, tmp_path / "x")
    assert (tmp_path / "x" / MARKER).is_file()
    export_openscenario(scen, tmp_path / "x", force=True)  # its own: replaced
    assert done.xosc.is_file()


def test_an_export_refuses_a_run_it_cannot_use_naming_it(tmp_path: Path) -> None:
    """A run of one step gave exit 3 in both exports; a NaN end_reason was written into
    the .xosc as value="nan"."""
    import json
    import shutil

    import pandas as pd

    from sim.config.errors import UserError
    from sim.ecosystem.commonroad import export_commonroad
    from sim.run.runner import run_scenario

    run = tmp_path / "run"
    run_scenario(load(SMOKE / "s_curve_midlane_pure_pursuit.toml"), output=run)
    one = tmp_path / "one"
    shutil.copytree(run, one)
    pd.read_parquet(one / "timeseries.parquet").iloc[:1].to_parquet(one / "timeseries.parquet")
    for export in (export_commonroad, export_openscenario):
        with pytest.raises(UserError, match=r"the run has 1 step\(s\); an export needs at least 2"):
            export(one, tmp_path / "x.xml" if export is export_commonroad else tmp_path / "x")
    nan = tmp_path / "nan"
    shutil.copytree(run, nan)
    m = json.loads((nan / "metrics.json").read_text())
    m["end_reason"] = float("nan")
    (nan / "metrics.json").write_text(json.dumps(m))
    with pytest.raises(UserError, match=r"metrics.json: end_reason = nan is no ending of a run"):
        export_openscenario(nan, tmp_path / "y")

"""Real drives: a synthetic drive in a foreign recording's names, units, signs and rates
comes back through `drives import`, calibrates to the same P, and rebuilds its road."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from planner.calibration import fit_ldm
from sim.cli import main
from sim.config import drive_file
from sim.config import scenario as scenario_io
from sim.config.errors import DriveError
from sim.run.runner import run_scenario
from sim.study.calibrate import planning_samples
from sim.study.drive_import import import_drive
from sim.study.drivers import draw_population, drive_columns
from sim.study.mapping import read_mapping
from sim.world.road import Road
from tests.conftest import ROOT, S_CURVE_NET

HLB4AV = ROOT / "scenarios" / "mappings" / "hlb4av.toml"
NODES = (10.0, 39.0, 137.0)


@pytest.fixture(scope="module")
def original(tmp_path_factory: pytest.TempPathFactory) -> Path:
    road = Road.from_net(S_CURVE_NET)
    meta = json.loads(S_CURVE_NET.with_name("s_curve.map.json").read_text())
    cols = drive_columns(
        road, draw_population(3, 0)[2], np.random.default_rng(0), meta["projection"]
    )
    out = tmp_path_factory.mktemp("drive") / "original.parquet"
    return drive_file.write(out, cols, {"map": str(S_CURVE_NET), "direction": "forward"})


def _foreign(original: Path, out: Path, rng: np.random.Generator) -> pd.DataFrame:
    """The authors' names and units: 100 Hz, GPS_time in ms, positions in degrees at 20 Hz
    held in between with 1.5 m of noise, LaneOrientation clockwise, and 2 s of lost lane
    (the camera reports 0)."""
    c = drive_file.load_checked(original).columns
    t = c["t"]
    t100 = np.arange(t[0], t[-1], 0.01)
    f = {k: np.interp(t100, t, c[k]) for k in c if k not in ("t",)}
    fix_t = np.arange(t[0], t[-1], 0.05)
    lat = np.interp(fix_t, t, c["lat"]) + rng.normal(0.0, 1.5 / 111_320.0, fix_t.size)
    lon_scale = 111_320.0 * np.cos(np.radians(float(c["lat"][0])))
    lon = np.interp(fix_t, t, c["lon"]) + rng.normal(0.0, 1.5 / lon_scale, fix_t.size)
    held = np.minimum(np.searchsorted(fix_t, t100, side="right") - 1, fix_t.size - 1)
    frame = pd.DataFrame(
        {
            "GPS_time": (t100 + 1.7e9) * 1000.0,
            "VelocityX": f["speed"],
            "YawRate": f["yaw_rate"],
            "LaneEdgePositionLeft": f["lane_left"],
            "LaneEdgePositionRight": f["lane_right"],
            "LaneOrientation": -f["lane_heading"],
            "LaneCurvature": f["lane_curvature"],
            "LatPos_abs": lat[held],
            "LongPos_abs": lon[held],
        }
    )
    frame.loc[(t100 > 30.0) & (t100 < 32.0), "LaneEdgePositionLeft"] = 0.0
    frame.to_csv(out, index=False)
    return frame


def _mapping(tmp_path: Path, **edit: str) -> Path:
    text = HLB4AV.read_text().replace('format = "mat"', 'format = "csv"')
    for old, new in edit.items():
        text = text.replace(old, new)
    p = tmp_path / "mapping.toml"
    p.write_text(text)
    return p


def _p(road: Road, path: Path) -> np.ndarray:
    s = planning_samples(road, drive_file.load(path), NODES)
    return fit_ldm(s.U, s.D, curves_only=True).P


@pytest.mark.slow
def test_round_trip_import_calibrate_and_rebuild(original: Path, tmp_path: Path) -> None:
    csv = tmp_path / "foreign.csv"
    _foreign(original, csv, np.random.default_rng(1))
    imported = tmp_path / "imported.parquet"
    mapping = _mapping(tmp_path)
    assert main(["drives", "import", str(csv), "--mapping", str(mapping), "--map",
                 str(S_CURVE_NET), "-o", str(imported)]) == 0  # fmt: skip
    drive = drive_file.load_checked(imported)
    c = drive.columns
    assert np.median(np.diff(c["t"])) == pytest.approx(0.05, abs=1e-9)  # 100 Hz -> 20 Hz
    lost = c["lane_valid"] < 0.5
    assert 1.9 <= lost.sum() * 0.05 <= 2.2  # the 2 s without a lane, masked
    np.testing.assert_allclose(c["lane_heading"][~lost][:100], drive_file.load_checked(
        original).columns["lane_heading"][:100], atol=1e-9)  # fmt: skip
    road = Road.from_net(S_CURVE_NET)
    p_orig, p_imp = _p(road, original), _p(road, imported)
    assert np.linalg.norm(p_imp - p_orig) / np.linalg.norm(p_orig) < 0.05
    # the road of the drive, rebuilt: near the true one, and the mid-lane baseline stays in lane
    folder = tmp_path / "rebuilt"
    assert main(["map", "from-drive", str(imported), "-o", str(folder)]) == 0
    rebuilt = Road.from_net(folder / "rebuilt.net.xml")
    s = np.arange(100.0, rebuilt.length - 100.0, 5.0)
    _, d = road.to_frenet(*rebuilt.to_xy(s, 0.0))
    assert np.median(np.abs(d)) < 0.15 and np.abs(d).max() < 0.5
    assert rebuilt.lane_width == pytest.approx(road.lane_width, abs=0.02)
    sc = scenario_io.load(folder / "midlane_pure_pursuit.toml")
    m = run_scenario(sc).metrics
    assert m["border_violation_ratio"] == 0.0
    # and the drive calibrates on its own rebuilt road to the same P
    p_reb = _p(rebuilt, imported)
    assert np.linalg.norm(p_reb - p_orig) / np.linalg.norm(p_orig) < 0.05
    # the models against the human who drove it, on the road of the drive
    ev = tmp_path / "evaluation"
    assert main(["evaluate", "--drive", str(imported), "--map",
                 str(folder / "rebuilt.net.xml"), "-o", str(ev)]) == 0  # fmt: skip
    (cal,) = json.loads((ev / "calibration.json").read_text())
    assert cal["offsets"] == "camera" and cal["scored_on"].startswith("curve stations")
    summary = json.loads((ev / "summary.json").read_text())["imported"]
    assert set(summary) == {"ldm", "ldm_smooth", "eldm", "midlane"}
    # a driver who cuts curves: the fitted LDM is nearer to them than the mid-lane, in lane
    assert summary["ldm"]["avg_distance_m"] < 0.5 * summary["midlane"]["avg_distance_m"]
    assert summary["ldm"]["side_correctness"] > 0.8 > summary["midlane"]["side_correctness"]
    assert summary["midlane"]["border_violation_ratio"] == 0.0
    assert "recorded driver" in (ev / "report.html").read_text()
    # the same drive imported at 10 Hz: the same-sample comparison is made at the same
    # time since the start, whatever the drive's rate
    slow = tmp_path / "imported_10hz.parquet"
    mapping10 = _mapping(tmp_path, **{"rate = 20.0": "rate = 10.0"})
    assert main(["drives", "import", str(csv), "--mapping", str(mapping10), "--map",
                 str(S_CURVE_NET), "-o", str(slow)]) == 0  # fmt: skip
    ev10 = tmp_path / "evaluation_10hz"
    assert main(["evaluate", "--drive", str(slow), "--map",
                 str(folder / "rebuilt.net.xml"), "-o", str(ev10)]) == 0  # fmt: skip
    s10 = json.loads((ev10 / "summary.json").read_text())["imported_10hz"]
    for model in ("ldm", "midlane"):
        a, b = summary[model]["avg_distance_index_m"], s10[model]["avg_distance_index_m"]
        assert abs(a - b) < 0.02, (model, a, b)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ({'"VelocityX"': '"Speed"'}, r"foreign.csv: no column 'Speed'"),
        (
            {'unit = "ms"': 'unit = "fortnight"'},
            r"mapping.toml: key 'drive.time.unit' = 'fortnight': Input should be 's', 'ms' or",
        ),
        (
            {'format = "csv"': 'format = "xlsx"'},
            r"key 'drive.format' = 'xlsx': Input should be 'csv', 'parquet' or 'mat'",
        ),
        ({", sign = -1 }": ", sign = 2 }"}, r"key 'drive.lane_heading.sign' = 2: Input should be"),
        ({"rate = 20.0": "rate = 0.5"}, r"'drive.rate' = 0.5: .*allowed range \[1.0, 1000.0\]"),
        ({'format = "csv"': 'format = "mat"'}, r"foreign.csv: not a readable mat file"),
        ({'unit = "1/m"': 'unit = "1/m", sign = -1'}, r"'LaneCurvature' has the wrong sign"),
        ({", sign = -1 }": " }"}, r"'LaneOrientation' has the wrong sign"),
        ({'unit = "m/s"': 'unit = "km/h"'}, None),
        ({'"YawRate", unit = "rad/s"': '"YawRate", unit = "deg/s"'}, None),
        ({'"LatPos_abs"': '"Nope"'}, r"no column 'Nope'"),
        ({"[drive]": "[drive]\nbogus = 1"}, r"unknown key 'drive.bogus'; allowed keys: \['format"),
        ({"[drive]": "[drives]"}, r"mapping.toml: unknown key 'drives'; allowed keys: \['drive'\]"),
    ],
)
def test_bad_mappings_and_recordings(
    original: Path, tmp_path: Path, edit: dict[str, str], message: str | None
) -> None:
    csv = tmp_path / "foreign.csv"
    _foreign(original, csv, np.random.default_rng(1))
    mapping = _mapping(tmp_path, **edit)
    if message is None:  # a plausible unit that is wrong: the data shows it
        with pytest.raises(DriveError) as err:
            import_drive(csv, read_mapping(mapping), tmp_path / "d.parquet", S_CURVE_NET)
        assert "foreign.csv" in str(err.value) and "column" in str(err.value)
        return
    with pytest.raises(DriveError, match=message):
        import_drive(csv, read_mapping(mapping), tmp_path / "d.parquet", S_CURVE_NET)


def test_units_off_by_1000_are_named(original: Path, tmp_path: Path) -> None:
    csv = tmp_path / "foreign.csv"
    frame = _foreign(original, csv, np.random.default_rng(1))
    frame["LaneEdgePositionLeft"] *= 1000.0  # mm written as m
    frame.to_csv(csv, index=False)
    with pytest.raises(DriveError, match=r"'LaneEdgePositionLeft' \(lane_left\) = .* at row 0"):
        import_drive(csv, read_mapping(_mapping(tmp_path)), tmp_path / "d.parquet", S_CURVE_NET)


def test_our_own_columns_come_back_through_the_shipped_mapping(
    original: Path, tmp_path: Path
) -> None:
    for shipped in sorted((ROOT / "scenarios" / "mappings").glob("*.toml")):
        assert read_mapping(shipped).signals  # every shipped mapping parses
    frame = pd.read_parquet(original)
    csv = tmp_path / "ours.csv"
    frame.to_csv(csv, index=False)
    mapping = read_mapping(ROOT / "scenarios" / "mappings" / "ldmsim.toml")
    out = import_drive(csv, mapping, tmp_path / "back.parquet", S_CURVE_NET)
    back, before = drive_file.load_checked(out).columns, drive_file.load_checked(original).columns
    n = min(back["t"].size, before["t"].size)
    for k in ("x", "y", "speed", "lane_left", "lane_curvature"):
        np.testing.assert_allclose(back[k][:n], before[k][:n], atol=1e-9, err_msg=k)


@pytest.mark.parametrize("version", ["v5", "v7.3"])
def test_matlab_files(original: Path, tmp_path: Path, version: str) -> None:
    import h5py
    from scipy.io import savemat

    frame = _foreign(original, tmp_path / "foreign.csv", np.random.default_rng(1))
    mat = tmp_path / "drive.mat"
    if version == "v5":
        savemat(mat, {k: frame[k].to_numpy() for k in frame.columns})
    else:  # MATLAB's -v7.3 is HDF5, one 1 x N dataset per variable
        with h5py.File(mat, "w") as f:
            for k in frame.columns:
                f[k] = frame[k].to_numpy()[None, :]
    out = import_drive(mat, read_mapping(HLB4AV), tmp_path / "d.parquet", S_CURVE_NET)
    from_csv = import_drive(
        tmp_path / "foreign.csv", read_mapping(_mapping(tmp_path)), tmp_path / "c.parquet",
        S_CURVE_NET,
    )  # fmt: skip
    a, b = drive_file.load_checked(out).columns, drive_file.load_checked(from_csv).columns
    for k in ("x", "y", "speed", "lane_left", "lane_heading"):
        np.testing.assert_allclose(a[k], b[k], atol=1e-6, err_msg=k)


def test_the_clock_is_checked_before_any_work(original: Path, tmp_path: Path) -> None:
    """Too few rows, a span of years (a 1e12 typo, ms as s), a step that is no sampling
    interval, a minute's gap: each one line naming the recording and the time column,
    before resampling (1e12 ms as s would allocate terabytes)."""
    import time as clock

    frame = _foreign(original, tmp_path / "rec.csv", np.random.default_rng(1))
    mapping = read_mapping(_mapping(tmp_path))
    t = frame["GPS_time"]
    last = frame.index == len(frame) - 1
    cases = {
        "header": (frame.iloc[:0], r"0 row\(s\); a drive needs at least 10 samples"),
        "two": (frame.iloc[:2], r"2 row\(s\)"),
        "typo": (frame.assign(GPS_time=t.where(~last, 1e300)), "more than a day: check"),
        "ms_as_s": (frame.assign(GPS_time=t * 1000.0), "more than a day"),
        "gap": (
            frame.assign(GPS_time=t.where(frame.index < 2000, t + 60_000.0)),
            r"jumps 60\.0 s at row 2000",
        ),
    }
    for name, (edited, why) in cases.items():
        f = tmp_path / f"{name}.csv"
        edited.to_csv(f, index=False)
        t0 = clock.monotonic()
        with pytest.raises(DriveError, match=why) as info:
            import_drive(f, mapping, tmp_path / f"{name}.parquet")
        assert clock.monotonic() - t0 < 2.0, name
        assert str(f) in str(info.value) and ("GPS_time" in str(info.value) or "row" in why)
    slow = read_mapping(_mapping(tmp_path, **{'unit = "ms"': 'unit = "us"'}))
    with pytest.raises(DriveError, match=r"steps by .* s between samples \(allowed 1 ms to 10 s\)"):
        import_drive(tmp_path / "rec.csv", slow, tmp_path / "us.parquet")


def test_a_map_that_cannot_place_the_drive_is_named(original: Path, tmp_path: Path) -> None:
    """``drives import --map``: a net that is not there, a CSV given as the net, a
    ``.map.json`` beside it that is not JSON, is a list, lacks or botches its projection
    or has a string offset; each one line naming the file. The map is stored absolute."""
    import shutil

    _foreign(original, tmp_path / "rec.csv", np.random.default_rng(2))
    mapping = read_mapping(_mapping(tmp_path))
    rec = tmp_path / "rec.csv"
    with pytest.raises(DriveError, match="net file not found"):
        import_drive(rec, mapping, tmp_path / "a.parquet", net=tmp_path / "nope.net.xml")
    with pytest.raises(DriveError, match="not a readable SUMO net"):
        import_drive(rec, mapping, tmp_path / "b.parquet", net=rec)
    with pytest.raises(DriveError, match=r"--map: is a folder; name its \.net\.xml"):
        import_drive(rec, mapping, tmp_path / "b.parquet", net=tmp_path)
    folder = tmp_path / "map"
    folder.mkdir()
    net = folder / "s_curve.net.xml"
    shutil.copy(S_CURVE_NET, net)
    meta = json.loads(S_CURVE_NET.with_name("s_curve.map.json").read_text())
    for text, why in (
        ("{nope", "not JSON"),
        ("[1, 2]", "must be a JSON object"),
        (json.dumps({k: v for k, v in meta.items() if k != "projection"}), "needs 'projection'"),
        (json.dumps({**meta, "projection": "+proj=nonsense"}), "not a usable projection"),
        (json.dumps({**meta, "net_offset": "0,0"}), "'net_offset' must be two numbers"),
    ):
        (folder / "s_curve.map.json").write_text(text)
        with pytest.raises(DriveError, match=why) as info:
            import_drive(rec, mapping, tmp_path / "c.parquet", net=net)
        assert "s_curve.map.json" in str(info.value)
    # a projection or an offset that puts the drive off its map blames the map, not the drive
    for edit, why in (
        ({"projection": "+proj=longlat +datum=WGS84"}, "is not a planar frame in metres"),
        ({"net_offset": [1e300, 1e300]}, "place the drive .* km from the net's area"),
        ({"net_offset": [5e5, 0.0]}, r"place the drive 499 km from the net's area"),
    ):
        (folder / "s_curve.map.json").write_text(json.dumps({**meta, **edit}))
        with pytest.raises(DriveError, match=why) as info:
            import_drive(rec, mapping, tmp_path / "c.parquet", net=net)
        assert str(info.value).startswith(f"{folder / 's_curve.map.json'}: ")
    (folder / "s_curve.map.json").write_text(json.dumps(meta))
    out = import_drive(rec, mapping, tmp_path / "d.parquet", net=Path(os.path.relpath(net)))
    stored = drive_file.load(out).map
    assert stored is not None and Path(stored).is_absolute()


def test_a_backward_speed_and_a_folder_as_the_output_leave_nothing_behind(
    original: Path, tmp_path: Path
) -> None:
    frame = _foreign(original, tmp_path / "rec.csv", np.random.default_rng(3))
    mapping = read_mapping(_mapping(tmp_path))
    neg = tmp_path / "neg.csv"
    frame.assign(VelocityX=-frame["VelocityX"]).to_csv(neg, index=False)
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(DriveError, match=r"neg\.csv: column 'VelocityX' \(speed\) is -"):
        import_drive(neg, mapping, out / "neg.parquet")
    with pytest.raises(DriveError, match=r"out: is a folder; name the drive file"):
        import_drive(tmp_path / "rec.csv", mapping, out)
    assert list(out.iterdir()) == []  # no output, no temp file


def test_a_drive_whose_signals_contradict_each_other_is_refused(
    original: Path, tmp_path: Path
) -> None:
    """In range one by one, wrong together: a speed of 0.05 m/s while the positions move
    at 25 m/s; lane edges of 0 m marked as seen (it scored side correctness 100 %)."""
    d = drive_file.load_checked(original)
    meta = {"map": str(S_CURVE_NET), "direction": "forward"}
    slow = drive_file.write(
        tmp_path / "slow.parquet", {**d.columns, "speed": d.columns["speed"] / 500.0}, meta
    )
    with pytest.raises(
        DriveError, match=r"slow\.parquet: the positions cover .* the distance column 'speed'"
    ):
        drive_file.load_checked(slow)
    cols = dict(d.columns)
    cols["lane_left"] = np.where(np.arange(cols["t"].size) == 100, 0.0, cols["lane_left"])
    cols["lane_right"] = np.where(np.arange(cols["t"].size) == 100, 0.0, cols["lane_right"])
    cols["lane_valid"] = np.ones(cols["t"].size)
    flat = drive_file.write(tmp_path / "flat.parquet", cols, meta)
    with pytest.raises(
        DriveError, match=r"flat\.parquet: row 100 has lane_valid but a lane 0\.00 m wide"
    ):
        drive_file.load_checked(flat)


@pytest.mark.parametrize(
    ("change", "why"),
    [
        # the lane curvature in 1/m declared 1/km: 1000 x too small, in range
        ({'"LaneCurvature", unit = "1/m"': '"LaneCurvature", unit = "1/km"'},
         r"lane curvature\) is .* times column 'YawRate'|'YawRate' \(yaw rate\) is"),
        # the lane heading in rad declared deg: 57 x too small, in range
        ({'"LaneOrientation", unit = "rad"': '"LaneOrientation", unit = "deg"'},
         r"lateral motion in the lane is .* times speed x 'LaneOrientation'"),
        # latitude and longitude swapped: a mirrored track
        ({'"LatPos_abs"': '"TMP"', '"LongPos_abs"': '"LatPos_abs"', '"TMP"': '"LongPos_abs"'},
         r"mirrored track|jumps|beyond"),
    ],
)  # fmt: skip
def test_units_and_swaps_that_stay_in_range_are_caught_by_consistency(
    original: Path, tmp_path: Path, change: dict[str, str], why: str
) -> None:
    csv = tmp_path / "foreign.csv"
    _foreign(original, csv, np.random.default_rng(4))
    text = _mapping(tmp_path).read_text()
    for old, new in change.items():
        assert old in text, old
        text = text.replace(old, new)
    (tmp_path / "mapping.toml").write_text(text)
    with pytest.raises(DriveError, match=why) as info:
        import_drive(csv, read_mapping(tmp_path / "mapping.toml"), tmp_path / "d.parquet")
    assert "foreign.csv" in str(info.value)


def test_a_gps_glitch_is_named_by_its_fix(original: Path, tmp_path: Path) -> None:
    """A 1 km step for one fix, and a one-row spike 9,500 km away."""
    frame = _foreign(original, tmp_path / "rec.csv", np.random.default_rng(5))
    mapping = read_mapping(_mapping(tmp_path))
    for name, delta in (("step", 0.009), ("spike", 85.0)):  # [deg] of latitude
        edited = frame.copy()
        rows = slice(3000, None) if name == "step" else slice(3000, 3001)
        edited.loc[edited.index[rows], "LatPos_abs"] += delta
        edited["LatPos_abs"] = edited["LatPos_abs"].clip(-90.0, 90.0)
        f = tmp_path / f"{name}.csv"
        edited.to_csv(f, index=False)
        with pytest.raises(DriveError, match=r"the position \(latitude/longitude\) jumps \d+ m"):
            import_drive(f, mapping, tmp_path / f"{name}.parquet")


# every unit the mapping accepts, as its definition (not the importer's table)
KNOWN_UNITS = {
    "time": ("GPS_time", "ms", {"s": 1.0, "ms": 1e-3, "us": 1e-6}),
    "speed": ("VelocityX", "m/s", {"m/s": 1.0, "km/h": 1000.0 / 3600.0, "mph": 1609.344 / 3600.0}),
    "yaw_rate": ("YawRate", "rad/s", {"rad/s": 1.0, "deg/s": np.pi / 180.0}),
    "lane_left": ("LaneEdgePositionLeft", "m", {"m": 1.0, "cm": 0.01, "mm": 0.001}),
    "lane_right": ("LaneEdgePositionRight", "m", {"m": 1.0, "cm": 0.01, "mm": 0.001}),
    "lane_heading": ("LaneOrientation", "rad", {"rad": 1.0, "deg": np.pi / 180.0, "mrad": 1e-3}),
    "lane_curvature": ("LaneCurvature", "1/m", {"1/m": 1.0, "1/km": 1e-3}),
}


def test_every_unit_conversion_has_its_known_answer(original: Path, tmp_path: Path) -> None:
    """Each column written in each unit the mapping accepts (its value divided by the
    unit's definition) imports to the same drive as in the SI unit, to 1e-9. A factor
    changed in the importer's table (km/h as 1/3.5) fails here."""
    from sim.study.mapping import UNITS

    # Parquet, not CSV: the factors are under test here, and pandas writes 13 CSVs slowly
    frame = _foreign(original, tmp_path / "si.csv", np.random.default_rng(6))
    frame.to_parquet(tmp_path / "si.parquet")
    parquet = {'format = "csv"': 'format = "parquet"'}
    out = tmp_path / "imported"
    out.mkdir()
    mapping = read_mapping(_mapping(tmp_path, **parquet))
    base = drive_file.load_checked(
        import_drive(tmp_path / "si.parquet", mapping, out / "si.parquet")
    ).columns
    for signal, (column, declared, units) in KNOWN_UNITS.items():
        assert set(units) == set(UNITS[signal]), signal  # every unit the importer knows
        si = frame[column] * units[declared]  # the authors' column in SI
        for unit, factor in units.items():
            if unit == declared:
                continue
            f = tmp_path / f"{signal}_{unit.replace('/', '_')}.parquet"
            frame.assign(**{column: si / factor}).to_parquet(f)
            edit = {f'"{column}", unit = "{declared}"': f'"{column}", unit = "{unit}"'}
            mapping = read_mapping(_mapping(tmp_path, **parquet, **edit))
            got = drive_file.load_checked(import_drive(f, mapping, out / f.name))
            for k in ("t", "speed", "yaw_rate", "lane_left", "lane_right", "lane_heading",
                      "lane_curvature"):  # fmt: skip
                # an epoch of 1.7e15 us holds a quarter of a microsecond: the resampled
                # values then differ at 1e-8, not at the factor's 3 % (1/3.6 vs 1/3.5)
                tol = (1e-5, 1e-8) if signal == "time" else (1e-9, 1e-12)
                np.testing.assert_allclose(
                    got.columns[k], base[k], rtol=tol[0], atol=tol[1], err_msg=f"{signal} {unit}"
                )


def test_evaluate_refuses_a_drive_against_its_direction_or_off_its_map(
    original: Path, tmp_path: Path
) -> None:
    from sim.study.evaluate import evaluate_drive

    with pytest.raises(DriveError, match=r"run backward along the road's backward direction"):
        evaluate_drive(original, S_CURVE_NET, "backward")
    d = drive_file.load_checked(original)
    moved = drive_file.write(
        tmp_path / "elsewhere.parquet", {**d.columns, "x": d.columns["x"] + 800.0}, {}
    )
    with pytest.raises(DriveError, match=r"elsewhere\.parquet: the drive is \d+ m from the road"):
        evaluate_drive(moved, S_CURVE_NET, "forward")


def test_lane_edges_in_cm_declared_m_and_a_bool_speed_are_caught(
    original: Path, tmp_path: Path
) -> None:
    frame = _foreign(original, tmp_path / "rec.csv", np.random.default_rng(7))
    mapping = read_mapping(_mapping(tmp_path))
    cm = tmp_path / "cm.csv"
    frame.assign(
        LaneEdgePositionLeft=frame["LaneEdgePositionLeft"] * 100.0,
        LaneEdgePositionRight=frame["LaneEdgePositionRight"] * 100.0,
    ).to_csv(cm, index=False)
    with pytest.raises(DriveError, match=r"cm\.csv: column 'LaneEdgePosition(Left|Right)'"):
        import_drive(cm, mapping, tmp_path / "cm.parquet")
    flag = tmp_path / "flag.csv"
    frame.assign(VelocityX=frame["VelocityX"] > 0.0).to_csv(flag, index=False)
    with pytest.raises(DriveError, match=r"flag\.csv: column 'VelocityX'"):
        import_drive(flag, mapping, tmp_path / "flag.parquet")


def test_what_the_import_accepts_but_changes_it_says(original: Path, tmp_path: Path) -> None:
    """Standstill noise (-0.02 m/s) is read as 0 and a 4 s gap is bridged, each with a note
    naming the file and the column; the clean recording gets no note."""
    frame = _foreign(original, tmp_path / "rec.csv", np.random.default_rng(8))
    mapping = read_mapping(_mapping(tmp_path))
    notes: list[str] = []
    import_drive(tmp_path / "rec.csv", mapping, tmp_path / "clean.parquet", say=notes.append)
    assert notes == []
    noisy = tmp_path / "noisy.csv"
    speed = frame["VelocityX"].to_numpy().copy()
    speed[4000:4004] = -0.02
    frame.assign(VelocityX=speed).to_csv(noisy, index=False)
    out = import_drive(noisy, mapping, tmp_path / "noisy.parquet", say=notes.append)
    assert notes == [
        f"{noisy}: column 'VelocityX' (speed) is slightly negative in 4 row(s) (down to "
        "-0.02 m/s, first at row 4000): read as 0 (standstill noise)"
    ]
    assert drive_file.load_checked(out).columns["speed"].min() >= 0.0
    gap = tmp_path / "gap.csv"
    frame.drop(index=range(2000, 2399)).to_csv(gap, index=False)
    notes.clear()
    import_drive(gap, mapping, tmp_path / "gap.parquet", say=notes.append)
    assert len(notes) == 1 and notes[0].startswith(f"{gap}: column 'GPS_time' (time) has 1 gap")
    assert "of up to 4.0 s (first at row 2000), bridged" in notes[0]


def test_a_flipped_yaw_rate_or_lane_edges_in_cm_are_named_as_such(
    original: Path, tmp_path: Path
) -> None:
    """A flipped yaw rate contradicts both the lane curvature and the track: the yaw rate
    is named (not the curvature); a flipped curvature is the curvature. Lane edges in m
    declared cm make a 4 cm lane: both columns and the declared unit are named."""
    _foreign(original, tmp_path / "rec.csv", np.random.default_rng(9))
    rec = tmp_path / "rec.csv"
    yaw = {'"YawRate", unit = "rad/s" }': '"YawRate", unit = "rad/s", sign = -1 }'}
    with pytest.raises(DriveError, match=r"rec\.csv: column 'YawRate' \(yaw rate\) has the "
                       r"wrong sign: it contradicts both .*; drop its sign = -1"):  # fmt: skip
        import_drive(rec, read_mapping(_mapping(tmp_path, **yaw)), tmp_path / "a.parquet")
    curv = {'"LaneCurvature", unit = "1/m" }': '"LaneCurvature", unit = "1/m", sign = -1 }'}
    with pytest.raises(DriveError, match=r"column 'LaneCurvature' has the wrong sign"):
        import_drive(rec, read_mapping(_mapping(tmp_path, **curv)), tmp_path / "b.parquet")
    cm = {
        '"LaneEdgePositionLeft", unit = "m"': '"LaneEdgePositionLeft", unit = "cm"',
        '"LaneEdgePositionRight", unit = "m"': '"LaneEdgePositionRight", unit = "cm"',
    }
    with pytest.raises(DriveError, match=r"between columns 'LaneEdgePositionLeft' and "
                       r"'LaneEdgePositionRight' is 0\.037 m wide .*declared 'cm'"):  # fmt: skip
        import_drive(rec, read_mapping(_mapping(tmp_path, **cm)), tmp_path / "c.parquet")


def test_a_drive_file_names_itself_for_its_direction_its_lane_and_its_curves(
    original: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A direction that is neither way; a camera that never saw the lane (``auto`` takes
    the positions, ``camera`` says why it cannot); a drive without curves to calibrate on:
    each error names the drive file."""
    from sim.study.calibrate import offsets_source

    d = drive_file.load_checked(original)
    meta = {"map": str(S_CURVE_NET)}
    side = drive_file.write(tmp_path / "side.parquet", d.columns, {**meta, "direction": "up"})
    with pytest.raises(DriveError, match=r"side\.parquet: metadata ldmsim\.direction = 'up'"):
        drive_file.load_checked(side)
    blind = drive_file.write(
        tmp_path / "blind.parquet", {**d.columns, "lane_valid": 0.0 * d.columns["t"]}, meta
    )
    assert offsets_source(drive_file.load_checked(blind), "auto") == "position"
    with pytest.raises(DriveError, match=r"blind\.parquet: column 'lane_valid' is 0 at every"):
        offsets_source(drive_file.load_checked(blind), "camera")
    first = d.columns["t"] <= 15.0  # the first 375 m: the s-curve's straight
    straight = drive_file.write(
        tmp_path / "straight.parquet", {k: v[first] for k, v in d.columns.items()}, meta
    )
    assert main(["calibrate", str(straight), "-o", str(tmp_path / "p.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"ldmsim: error: {straight}: LDM: 0 samples cannot determine"), err


def test_a_lane_mostly_too_wide_and_a_yaw_rate_never_recorded_are_said(
    original: Path, tmp_path: Path
) -> None:
    """Lane edges in the wrong unit for most samples imported as "lane seen in 11 %" with
    no word, and a yaw rate of 0 throughout without a word while the lane curved: each is
    a note now (the drive still imports: the rest of it is usable)."""
    csv = tmp_path / "foreign.csv"
    frame = _foreign(original, csv, np.random.default_rng(2))
    wide = (np.arange(len(frame)) // 500) % 5 != 0  # 80 % of the rows (in 5 s blocks): 8 m
    frame.loc[wide, "LaneEdgePositionLeft"] = 4.0
    frame.loc[wide, "LaneEdgePositionRight"] = -4.0
    frame["YawRate"] = 0.0
    frame.to_csv(csv, index=False)
    notes: list[str] = []
    import_drive(csv, read_mapping(_mapping(tmp_path)), tmp_path / "d.parquet", S_CURVE_NET,
                 say=notes.append)  # fmt: skip
    said = " | ".join(notes)
    assert "is 8 m wide (median of the samples with both edges; allowed 2-6 m)" in said
    assert "check their unit (declared 'm')" in said
    assert "column 'YawRate' (yaw rate) is 0 throughout while the lane curves" in said


def test_a_drive_with_a_lane_no_map_takes_is_named_by_from_drive(
    original: Path, tmp_path: Path
) -> None:
    """map from-drive of a drive with 6 m lanes failed on map.toml, a file the user never
    wrote; it names the drive and the width now, and writes nothing."""
    from sim.config.errors import MapError
    from sim.mapbuild.from_drive import rebuild

    d = drive_file.load_checked(original)
    cols = dict(d.columns)
    cols["lane_left"] = cols["lane_left"] + 1.2
    cols["lane_right"] = cols["lane_right"] - 1.2  # 3.7 + 2.4 m
    meta = {"map": str(d.map), "direction": str(d.direction)}
    wide = drive_file.write(tmp_path / "wide.parquet", cols, meta)
    with pytest.raises(MapError, match=r"wide.parquet: its lane is 6.\d\d m wide .*; a map's lane"):
        rebuild(wide, tmp_path / "map")
    assert not (tmp_path / "map").exists()


def test_an_import_never_writes_over_its_recording_or_someones_file(
    original: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`drives import rec.csv -o rec.csv` wrote the drive over the recording, and any -o
    was replaced: the recording, its mapping and someone's file are refused in one line
    and kept; an earlier import is replaced."""
    csv = tmp_path / "foreign.csv"
    _foreign(original, csv, np.random.default_rng(1))
    mapping = _mapping(tmp_path)
    notes = tmp_path / "notes.parquet"
    notes.write_text("someone's notes")
    for out in (csv, mapping, notes):
        before = out.read_bytes()
        assert main(["drives", "import", str(csv), "--mapping", str(mapping), "--map",
                     str(S_CURVE_NET), "-o", str(out)]) == 2  # fmt: skip
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"-o {out}" in err[0], err
        assert out.read_bytes() == before
    mine = tmp_path / "d.parquet"
    for _ in range(2):  # new, then an earlier import of its own
        assert main(["-q", "drives", "import", str(csv), "--mapping", str(mapping), "--map",
                     str(S_CURVE_NET), "-o", str(mine)]) == 0  # fmt: skip

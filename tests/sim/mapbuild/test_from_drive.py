"""The car's path behind ``map from-drive`` (sim/mapbuild/from_drive.py): dead reckoning of
speed and yaw rate, placed on the GPS track."""

from __future__ import annotations

import numpy as np
import pytest

from sim.config.errors import MapError
from sim.mapbuild.from_drive import car_path


def _arc(n: int = 2000, v: float = 20.0, radius: float = 400.0) -> tuple[np.ndarray, ...]:
    t = np.arange(n) * 0.05
    psi = v / radius * t
    x, y = radius * np.sin(psi), radius * (1.0 - np.cos(psi))
    return t, x, y, np.full(n, v), np.full(n, v / radius)


def test_a_circle_driven_and_seen_by_gps_is_rebuilt_on_it() -> None:
    t, x, y, v, r = _arc()
    rng = np.random.default_rng(0)
    gx, gy = x + rng.normal(0.0, 1.5, x.size), y + rng.normal(0.0, 1.5, y.size)  # GPS noise
    heading = 30.0 * np.pi / 180.0  # the recording's frame turned against the map's
    c, s = np.cos(heading), np.sin(heading)
    px, py, psi = car_path(t, c * gx - s * gy + 100.0, s * gx + c * gy - 50.0, v, r)
    truth_x, truth_y = c * x - s * y + 100.0, s * x + c * y - 50.0
    err = np.hypot(px - truth_x, py - truth_y)
    assert np.median(err) < 0.5  # far inside the 1.5 m GPS noise
    np.testing.assert_allclose(psi, heading + r * t, atol=0.01)


def test_a_yaw_rate_of_the_wrong_sign_is_refused() -> None:
    t, x, y, v, r = _arc()
    with pytest.raises(MapError, match="mirror image"):
        car_path(t, x, y, v, -r)


def _drive_file(path, t, x, y, v, r):  # type: ignore[no-untyped-def]
    from sim.config import drive_file

    n = t.size
    cols = {
        "t": t, "x": x, "y": y, "speed": v, "yaw_rate": r,
        "lane_left": np.full(n, 1.75), "lane_right": np.full(n, -1.75),
        "lane_heading": np.zeros(n), "lane_curvature": r / v, "lane_valid": np.ones(n),
    }  # fmt: skip
    return drive_file.write(path, cols, {})


def test_a_drive_that_comes_back_over_itself_is_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """1.1 laps of a 200 m circle: the road would overlap itself (a rebuilt road the run
    ended on after 1 m; the evaluation wrote nan)."""
    from sim.mapbuild.from_drive import rebuild

    laps = 1.1 * 2 * np.pi * 200.0 / 20.0
    t, x, y, v, r = _arc(round(laps / 0.05), 20.0, 200.0)
    drive = _drive_file(tmp_path / "loop.parquet", t, x, y, v, r)
    with pytest.raises(MapError, match=r"loop\.parquet: the drive's path comes back over itself"):
        rebuild(drive, tmp_path / "loop")
    assert not (tmp_path / "loop" / "map.toml").exists()  # refused before anything was built


def test_the_rebuilt_road_is_measured_against_the_gps_track(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A clean 2 km arc: within a few decimetres of the GPS (the figures written beside the
    map); the same drive with a yaw rate 4 times the track's turning (lane curvature
    along with it, so the drive file is coherent): 16 m off, refused. Its GPS stepped 1 km
    sideways half way is a glitch of the drive file, refused before anything is built."""
    import json

    from sim.config.errors import DriveError
    from sim.mapbuild.from_drive import TRACK_REFUSE, TRACK_WARN, rebuild

    t, x, y, v, r = _arc(2000, 20.0, 2000.0)
    good = _drive_file(tmp_path / "good.parquet", t, x, y, v, r)
    rebuild(good, tmp_path / "good")
    fit = json.loads((tmp_path / "good" / "from_drive.json").read_text())
    assert fit["p95_m"] < 0.5 < TRACK_WARN
    spun = _drive_file(tmp_path / "spun.parquet", t, x, y, v, 4.0 * r)
    with pytest.raises(MapError, match=r"spun\.parquet: the rebuilt road is 16\.\d m from the"):
        rebuild(spun, tmp_path / "spun")
    assert TRACK_REFUSE == 10.0
    jumped = y + np.where(t > t[-1] / 2, 1000.0, 0.0)
    bad = _drive_file(tmp_path / "step.parquet", t, x, jumped, v, r)
    with pytest.raises(DriveError, match=r"step\.parquet: the position jumps 1000 m between"):
        rebuild(bad, tmp_path / "step")
    assert not (tmp_path / "step").exists()


def test_a_mirrored_drive_is_named(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from sim.mapbuild.from_drive import rebuild

    t, x, y, v, r = _arc(2000, 20.0, 400.0)
    drive = _drive_file(tmp_path / "mirror.parquet", t, x, y, v, -r)
    with pytest.raises(MapError, match=r"mirror\.parquet: the dead-reckoned path is a mirror"):
        rebuild(drive, tmp_path / "m")


def test_a_rebuild_never_writes_over_a_maps_own_recipe(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """`map from-drive -o` a map's folder wrote its recipe and reference line over the
    map's own: refused, the map kept; an earlier rebuild's folder is rebuilt."""
    import shutil

    from sim.cli import main
    from tests.conftest import ROOT

    t, x, y, v, r = _arc()
    drive = _drive_file(tmp_path / "arc.parquet", t, x, y, v, r)
    theirs = tmp_path / "s_curve"
    shutil.copytree(ROOT / "maps" / "s_curve", theirs)
    before = {p.name: p.read_bytes() for p in theirs.iterdir()}
    assert main(["-q", "map", "from-drive", str(drive), "-o", str(theirs)]) == 2
    assert {p.name: p.read_bytes() for p in theirs.iterdir()} == before
    mine = tmp_path / "mine"
    for _ in range(2):
        assert main(["-q", "map", "from-drive", str(drive), "-o", str(mine)]) == 0

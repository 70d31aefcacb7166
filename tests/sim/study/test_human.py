"""The synthetic human driver, the drive format and the paper's evaluation."""

from __future__ import annotations

import dataclasses
import html
import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from sim.cli import main
from sim.config import drive_file as drive_io
from sim.study.drivers import draw_population, drive_columns
from sim.study.human import DriverTraits, human_path, plan_offsets
from sim.world.road import Road
from tests.conftest import M62_NET

BASE = DriverTraits(
    "t",
    cut_left=120.0,
    cut_right=120.0,
    smoothing_length=25.0,
    anticipation=15.0,
    side_bias=0.0,
    wander_sigma=0.04,
    wander_tau=4.0,
)


@pytest.fixture(scope="module")
def road() -> Road:
    return Road.from_net(M62_NET)


def _straights(road: Road, s: np.ndarray) -> np.ndarray:
    return np.abs(road.curvature_at(s)) < 1e-6


def test_reproducible_by_seed(road: Road) -> None:
    a = human_path(road, BASE, np.random.default_rng(3))
    b = human_path(road, BASE, np.random.default_rng(3))
    c = human_path(road, BASE, np.random.default_rng(4))
    np.testing.assert_array_equal(a.d, b.d)
    assert not np.array_equal(a.d, c.d)


def test_the_body_stays_in_the_lane(road: Road) -> None:
    sporty = dataclasses.replace(BASE, cut_left=400.0, cut_right=400.0, wander_sigma=0.3)
    hp = human_path(road, sporty, np.random.default_rng(0))
    half_body = 1.814 / 2.0
    assert np.abs(hp.d).max() + half_body <= road.lane_width / 2.0
    # the plan itself keeps its 0.1 m margin
    assert np.abs(hp.d_plan).max() <= road.lane_width / 2 - half_body - 0.1 + 1e-3


def test_a_stronger_cutter_cuts_more_and_to_the_inside(road: Road) -> None:
    c2 = road.curve(2)
    apex = 0.5 * (c2.s_start + c2.s_end) + 100.0
    s, calm = plan_offsets(road, dataclasses.replace(BASE, cut_left=50.0, cut_right=50.0))
    _, sporty = plan_offsets(road, dataclasses.replace(BASE, cut_left=200.0, cut_right=200.0))
    i = int(np.argmin(np.abs(s - apex)))
    assert road.curvature_at(apex) > 0.0  # a left curve
    assert 0.0 < calm[i] < sporty[i]  # to the inside (left), more for the stronger cutter
    assert sporty[i] > 2.5 * calm[i]  # 4x the strength: about 3x the offset (smoothing)


def test_side_preference_on_straights(road: Road) -> None:
    s, left = plan_offsets(road, dataclasses.replace(BASE, side_bias=0.2))
    _, right = plan_offsets(road, dataclasses.replace(BASE, side_bias=-0.2))
    straight = _straights(road, s)
    assert np.median(left[straight]) == pytest.approx(0.2, abs=0.01)
    assert np.median(right[straight]) == pytest.approx(-0.2, abs=0.01)


def test_left_right_asymmetry_and_anticipation(road: Road) -> None:
    s, only_left = plan_offsets(road, dataclasses.replace(BASE, cut_right=0.0))
    k = road.curvature_at(s)
    left_cut = np.abs(only_left[k > 1e-3]).mean()
    right_cut = np.abs(only_left[k < -1e-3]).mean()
    assert only_left[k > 1e-3].min() > 0.05  # cuts left curves
    assert right_cut < 0.1 * left_cut  # barely moves in right curves
    c2 = road.curve(2)
    entry = float(s[np.argmax((s > c2.s_start) & (road.curvature_at(s) > 1e-5))])
    _, late = plan_offsets(road, dataclasses.replace(BASE, anticipation=0.0))
    _, early = plan_offsets(road, dataclasses.replace(BASE, anticipation=40.0))
    i = int(np.argmin(np.abs(s - entry)))
    assert early[i] > late[i] + 0.02  # already moving in at the curve's start


def test_population_runs_from_calm_to_sporty() -> None:
    pop = draw_population(15, 0)
    cut = [0.5 * (p.cut_left + p.cut_right) for p in pop]
    assert [p.name for p in pop][:2] == ["driver01", "driver02"]
    assert cut[-1] > 3.0 * cut[0]
    assert pop == draw_population(15, 0)


def _good_drive(road: Road, tmp_path: Path) -> Path:
    cols = drive_columns(road, BASE, np.random.default_rng(0), None, stop_margin=39000.0)
    return drive_io.write(
        tmp_path / "good.parquet", cols, {"map": str(M62_NET), "direction": "forward"}
    )


def test_drive_format_round_trip(road: Road, tmp_path: Path) -> None:
    d = drive_io.load_checked(_good_drive(road, tmp_path))
    assert d.map == str(M62_NET) and d.direction == "forward"
    assert np.all(d.columns["lane_left"] > 0) and np.all(d.columns["lane_right"] < 0)
    np.testing.assert_allclose(d.columns["lane_left"] - d.columns["lane_right"], 3.7)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.drop(["yaw_rate"]), r"missing column\(s\) \['yaw_rate'\]"),
        (
            lambda t: t.set_column(
                t.schema.get_field_index("speed"), "speed", pa.array(np.full(t.num_rows, 90.0))
            ),
            r"column 'speed' = 90 at row 0 is outside \[0, 70\] \(check the unit\)",
        ),
        (
            lambda t: t.set_column(
                0,
                "t",
                pa.array(np.r_[t.column("t").to_numpy()[:5], 0.0, t.column("t").to_numpy()[6:]]),
            ),
            r"column 't' does not increase at row 5",
        ),
        (
            lambda t: t.set_column(
                0,
                "t",
                pa.array(np.r_[t.column("t").to_numpy()[:10], t.column("t").to_numpy()[10:] + 5.0]),
            ),
            r"column 't' has a gap of 5.05 s at row 10",
        ),
        (
            lambda t: t.set_column(
                t.schema.get_field_index("x"),
                "x",
                pa.array(np.r_[t.column("x").to_numpy()[:7], np.nan, t.column("x").to_numpy()[8:]]),
            ),
            r"column 'x' has a missing or non-finite value at row 7",
        ),
        (lambda t: t.replace_schema_metadata({}), r"metadata ldmsim.schema is None"),
    ],
)
def test_the_importer_rejects_bad_drives(road: Road, tmp_path: Path, edit, message) -> None:  # type: ignore[no-untyped-def]
    good = pq.read_table(_good_drive(road, tmp_path))
    bad = tmp_path / "bad.parquet"
    table = edit(good)
    meta = table.schema.metadata or {}
    if b"ldmsim.schema" not in meta and "schema" not in message:
        table = table.replace_schema_metadata(good.schema.metadata)
    pq.write_table(table, bad)
    with pytest.raises(drive_io.DriveError, match=rf"bad.parquet: {message}"):
        drive_io.load_checked(bad)


@pytest.mark.slow
def test_generate_and_evaluate_end_to_end(tmp_path: Path) -> None:
    drivers = tmp_path / "drivers"
    assert (
        main(
            [
                "drivers",
                "generate",
                "--count",
                "2",
                "--seed",
                "1",
                "--map",
                str(M62_NET),
                "-o",
                str(drivers),
            ]
        )
        == 0
    )
    assert sorted(p.name for p in drivers.glob("*.parquet")) == [
        "driver01_backward.parquet",
        "driver01_forward.parquet",
        "driver02_backward.parquet",
        "driver02_forward.parquet",
    ]
    out = tmp_path / "paper"
    assert main(["evaluate", "--drivers", str(drivers), "-o", str(out), "--workers", "1"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for model in ("ldm", "ldm_heldout", "ldm_smooth", "eldm", "midlane"):
        assert set(summary["driver01"][model]) == {
            "avg_distance_m",
            "avg_distance_index_m",
            "avg_drift_m",
            "max_distance_m",
            "side_correctness",
            "border_violation_ratio",
            "min_border_distance_m",
            "planned_border_violation_ratio",
            "planned_min_border_distance_m",
            "max_lateral_accel_mps2",
            "max_lateral_jerk_0p5s_mps3",
            "comfort_violation_ratio",
        }
    # the calibrated models are closer to these (optimal-control) humans than the mid-lane
    for d in summary.values():
        assert d["ldm"]["avg_distance_m"] < d["midlane"]["avg_distance_m"]
        assert d["eldm"]["avg_distance_m"] < d["ldm"]["avg_distance_m"]
        # the authors' index alignment adds the drives' longitudinal drift
        assert d["ldm"]["avg_distance_index_m"] > d["ldm"]["avg_distance_m"]
    header = (out / "table1.csv").read_text().splitlines()[0]
    assert "ldm_border_violation_pct" in header and "paper_min_border_distance_m" in header
    report = html.unescape((out / "report.html").read_text())  # as a browser shows it
    from sim.report.study import CAPTIONS

    assert "synthetic" in report and "the paper's LDM on its 15 real drivers" in report
    assert "optimal_control (2 drivers)" in report  # the per-family table
    assert "Calibration: P and its uncertainty" in report and " ± " in report
    for caption in CAPTIONS.values():  # every figure with its caption, not its file name
        assert caption in report
    calibration = json.loads((out / "calibration.json").read_text())
    assert np.array(calibration[0]["P_std_error"]).shape == (3, 3)
    assert calibration[0]["family"] == "optimal_control"

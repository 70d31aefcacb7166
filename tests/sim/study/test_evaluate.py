"""The evaluation runs its models through the one run path."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sim.config import scenario as scenario_io
from sim.run.result import SERIES
from sim.run.runner import run_scenario
from sim.study.evaluate import model_scenario
from tests.conftest import ROOT, S_CURVE_NET


def test_the_evaluations_midlane_baseline_is_ldmsim_runs() -> None:
    ours = run_scenario(model_scenario(str(S_CURVE_NET), "midlane", None, None)).result
    shipped = scenario_io.load(ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml")
    theirs = run_scenario(shipped).result
    for name in SERIES:
        np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name))
    # a replan every 30 cycles, as the LDM it is compared with
    assert int(ours.replanned.sum()) == (ours.t.size + 29) // 30


def test_side_correctness_against_a_hand_count() -> None:
    from sim.study.evaluate import DEAD_ZONE, side_correctness

    assert DEAD_ZONE == 0.05
    a = np.array([0.30, -0.20, 0.01, 0.20, -0.04, 0.06])
    b = np.array([0.10, 0.30, -0.02, -0.20, 0.00, 0.049])
    # sides: a = L R 0 L 0 L, b = L L 0 R 0 0: agree on samples 1, 3 and 5
    assert side_correctness(a, b) == pytest.approx(0.5, abs=1e-15)
    assert side_correctness(a, -a) == pytest.approx(2 / 6, abs=1e-15)  # only the dead zone
    assert side_correctness(a, b, dead_zone=0.0) == pytest.approx(2 / 6, abs=1e-15)


@given(
    arrays(np.float64, st.integers(1, 50), elements=st.floats(-1.0, 1.0)),
    arrays(np.float64, 50, elements=st.floats(-1.0, 1.0)),
)
def test_side_correctness_properties(a: np.ndarray, other: np.ndarray) -> None:
    from sim.study.evaluate import side_correctness

    b = other[: a.size]
    assert side_correctness(a, a) == 1.0
    assert side_correctness(a, b) == side_correctness(b, a)
    assert 0.0 <= side_correctness(a, b) <= 1.0
    # outside the dead zone every sample agrees with b or with -b
    a_out, b_out = np.sign(a) * (0.05 + np.abs(a)), np.where(b < 0, -1.0, 1.0) * (0.05 + np.abs(b))
    both = side_correctness(a_out, b_out) + side_correctness(a_out, -b_out)
    assert both == pytest.approx(1.0, abs=1e-12) or np.any(a == 0.0)


def test_offset_lookup_reads_a_drive_across_the_lane() -> None:
    """A drive weaving d(s) = 0.4 sin(s / 60) m over the S-curve map: from points on the
    lane centre the lookup returns d(s) (to the interpolation error of 1.25 m samples,
    h^2/8 |d''| = 2e-5 m), and from points 0.5 m to the right d(s) + 0.5."""
    from sim.config.drive_file import Drive
    from sim.world.road import Road, offset_lookup

    road = Road.from_net(S_CURVE_NET)
    s = np.arange(0.0, road.length, 1.25)
    x, y = road.to_xy(s, 0.4 * np.sin(s / 60.0))
    lookup = offset_lookup(road, Drive(x, y, "weave"))
    q = np.linspace(10.0, road.length - 10.0, 977)
    want = 0.4 * np.sin(q / 60.0)
    np.testing.assert_allclose(lookup(*road.to_xy(q, 0.0)), want, atol=3e-5)
    np.testing.assert_allclose(lookup(*road.to_xy(q, -0.5)), want + 0.5, atol=3e-5)
    # a drive recorded backwards (rows in reverse order) reads the same
    back = offset_lookup(road, Drive(x[::-1], y[::-1], "backwards"))
    np.testing.assert_allclose(back(*road.to_xy(q, 0.0)), want, atol=3e-5)


@pytest.mark.slow
def test_a_plugin_planner_is_scored_beside_the_papers_models(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """``evaluate --planner``: a plugin, calibrated by its hook on the drive it is scored
    against, in every table and the printed one, the paper's models as they were."""
    from sim.cli import main
    from sim.study.drivers import generate
    from tests.sim.run import plugin_cases

    drivers = tmp_path / "drivers"
    generate(S_CURVE_NET, 1, 0, drivers)
    mine = tmp_path / "mine.toml"
    mine.write_text('[planner]\nkind = "python"\nentry = "tests.sim.run.plugin_cases:Calibrated"\n')
    out = tmp_path / "out"
    argv = ["-q", "evaluate", "--drivers", str(drivers), "-o", str(out), "--workers", "1"]
    assert main([*argv, "--planner", str(mine)]) == 0
    import json

    summary = json.loads((out / "summary.json").read_text())
    scores = next(iter(summary.values()))
    assert set(scores) >= {"ldm", "eldm", "midlane", "plugin"}
    assert "plugin_avg_distance_m" in (out / "table2.csv").read_text().splitlines()[0]
    assert plugin_cases.Calibrated.seen and plugin_cases.Calibrated.seen[-1] > 10
    again = tmp_path / "again"
    assert main(["-q", "evaluate", "--drivers", str(drivers), "-o", str(again),
                 "--workers", "1"]) == 0  # fmt: skip
    before = json.loads((again / "summary.json").read_text())
    assert next(iter(before.values()))["ldm"] == scores["ldm"]  # the paper's models unmoved
    bad = tmp_path / "bad.toml"
    bad.write_text('[planner]\nkind = "ldm"\n')
    assert main([*argv, "--planner", str(bad)]) == 2


def test_the_same_sample_is_counted_from_each_curves_entry() -> None:
    """The human 5 m behind the car on the same line: by the route's sample index they are
    5 m apart; counted from each curve's entry (interpolated between the human's samples),
    0 m apart and no drift. A human 1 m/s slower than the car drifts back 1 m a second
    from each entry, and the same-sample distance is that drift."""
    from types import SimpleNamespace

    from sim.study.evaluate import _same_sample
    from sim.world.road import Road
    from tests.conftest import S_CURVE_NET

    road = Road.from_net(S_CURVE_NET)
    dt = 0.05
    t = np.arange(1400) * dt
    s_car = 300.0 + 25.0 * t
    x, y = road.to_xy(s_car, np.zeros_like(t))
    result = SimpleNamespace(t=t, s=s_car, path_x=x, path_y=y, path_d=np.zeros_like(t), dt=dt)
    sel = np.zeros(t.size, dtype=bool)
    sel[200:400] = sel[800:1000] = True  # two "curves"
    for speed, start in ((25.0, 295.0), (24.0, 300.0)):
        s_h = start + speed * t
        hx, hy = road.to_xy(s_h, np.zeros_like(t))
        ref = SimpleNamespace(x=hx, y=hy)
        whole = np.hypot(x - hx, y - hy)[sel]
        dist, drift = _same_sample(result, ref, road, sel, None, None)
        tau = np.concatenate([t[200:400] - t[200], t[800:1000] - t[800]])
        expected = (25.0 - speed) * tau
        np.testing.assert_allclose(drift, expected, atol=2e-3)
        np.testing.assert_allclose(dist, expected, atol=2e-3)  # the same line: all drift
        if speed == 25.0:
            assert whole.min() > 4.9  # the route's index: 5 m apart throughout


def test_a_fit_no_scenario_takes_is_named_with_the_drive_and_its_columns() -> None:
    """evaluate --drive with a mislabelled camera edge failed on an internal scenario
    (`<scenario>: key 'planner.P' has an entry of 1.51e+05`); the fitted matrix is now
    checked where it is fitted, naming the drive and the columns its offsets came from."""
    from types import SimpleNamespace

    from planner.errors import CalibrationError
    from sim.study.calibrate import check_gains

    ref = SimpleNamespace(source="drive.parquet")
    fine = np.array([[2751.0, -2949.0, 327.0], [-40.0, 460.0, -297.0], [0.0, 1.0, 2.0]])
    fit = SimpleNamespace  # a fit: its matrix P
    check_gains({"ldm": fit(P=fine)}, None, ref, "camera")
    big = fine.copy()
    big[1, 2] = -1.51e5
    with pytest.raises(CalibrationError, match=r"^drive\.parquet: the ldm_x matrix fitted on "
                       r"this drive has an entry of 1\.51e\+05 m per 1/m .* from the lane "
                       r"camera's columns 'lane_left' and 'lane_right'"):  # fmt: skip
        check_gains({"ldm": fit(P=fine), "ldm_x": fit(P=big)}, None, ref, "camera")
    with pytest.raises(CalibrationError, match=r"from the columns 'x' and 'y'"):
        check_gains({"ldm": fit(P=fine)}, fit(P_left=fine, P_right=[[np.nan]]), ref, "position")


def test_evaluate_counts_only_the_tasks_it_runs(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Without --planner the plugin's task was counted and named for every driver and did
    nothing (90 tasks for 15 drivers, 15 of them empty); now a driver has the paper's
    five."""
    from sim.study.drivers import generate
    from sim.study.evaluate import evaluate_population

    drivers = tmp_path / "drivers"
    generate(S_CURVE_NET, 2, 0, drivers)
    seen: list[tuple[int, int, str]] = []
    evaluate_population(
        drivers, tmp_path / "out", workers=1, progress=lambda d, t, w: seen.append((d, t, w))
    )
    assert {t for _, t, _ in seen} == {2 * 5}
    assert not any(w.endswith("plugin") for _, _, w in seen)

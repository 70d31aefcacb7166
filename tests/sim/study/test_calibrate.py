"""Calibration and node optimisation on drives, through the command line and scenarios."""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from planner.ldm import DRIVER8_P, to_internal
from sim.cli import main
from sim.config import scenario as scenario_io
from sim.config.drive_file import Drive, DriveError, load
from sim.run.runner import run_scenario
from sim.study.calibrate import optimize_nodes, planning_samples
from sim.world.road import Road
from tests.conftest import ROOT, S_CURVE_NET

SMOKE = ROOT / "scenarios" / "smoke"


@pytest.fixture(scope="module")
def ldm_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run folder of the LDM (driver 8) on the smoke map: the 'human' drive."""
    out = tmp_path_factory.mktemp("ldm_run")
    sc = scenario_io.load(SMOKE / "s_curve_ldm_pure_pursuit.toml")
    run_scenario(sc, output=out)
    return out


def test_offsets_of_a_drive_at_a_constant_offset() -> None:
    road = Road.from_net(S_CURVE_NET)
    s = np.arange(0.0, road.length, 1.25)
    x, y = road.to_xy(s, 0.3)
    samples = planning_samples(road, Drive(x, y, "const"), (10.0, 39.0, 137.0))
    # the human is 0.3 m left of the lane centre everywhere; the perceived mid-lane is
    # within the camera's fit error (a few cm in the S-curve) of the centre
    assert np.abs(samples.D - 0.3).max() < 0.06
    assert np.median(np.abs(samples.D - 0.3)) < 0.01
    assert samples.U.shape == samples.D.shape == (3, samples.index.size)


def test_calibrate_cli_writes_parameters_a_scenario_can_load(
    ldm_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    params = tmp_path / "params.toml"
    assert main(["calibrate", str(ldm_run), "-o", str(params)]) == 0  # curve samples
    assert "condition number" in capsys.readouterr().out
    table = tomllib.loads(params.read_text())
    P = np.array(table["ldm"]["P"])
    assert P.shape == (3, 3)
    # fitted on the path the car drove under driver 8's matrix: the rows of the near and
    # mid nodes come back within 16 % and 14 % (7 % and 10 % on the M62), and the offsets
    # they predict within 4 cm and 1 mm. The far row does not (860 %; 710 % on the M62):
    # the car replans long before it reaches the far node, so where it drives 137 m on is
    # decided by later plans' near nodes. A drive identifies what was driven, not what was
    # planned (the paper's calibration has the same limit).
    P8 = to_internal(DRIVER8_P, "1e-3/m")
    rows = np.linalg.norm(P - P8, axis=1) / np.linalg.norm(P8, axis=1)
    assert rows[0] < 0.2 and rows[1] < 0.2
    assert rows[2] > 1.0
    samples = planning_samples(Road.from_net(S_CURVE_NET), load(ldm_run), (10.0, 39.0, 137.0))
    err = (P - P8) @ samples.U
    assert np.sqrt(np.mean(err[0] ** 2)) < 0.05 and np.sqrt(np.mean(err[1] ** 2)) < 0.005
    scen = tmp_path / "ldm_params.toml"
    base = (SMOKE / "s_curve_ldm_pure_pursuit.toml").read_text()
    base = base.replace('map = "../../maps', f'map = "{ROOT}/maps')
    head, _, _ = base.partition("[planner]")
    scen.write_text(
        head + f'[planner]\nkind = "ldm"\nparams = "{params}"\n'
        '[controller]\nkind = "pure_pursuit"\n'
    )
    m = run_scenario(scenario_io.load(scen)).metrics
    assert m["border_violation_ratio"] == 0.0
    assert m["planner_fallbacks"] == 0


def test_estimation_mode_copies_the_reference_offsets(ldm_run: Path, tmp_path: Path) -> None:
    road = Road.from_net(S_CURVE_NET)
    s = np.arange(0.0, road.length, 1.25)
    x, y = road.to_xy(s, -0.4)
    ref = tmp_path / "ref.csv"
    pd.DataFrame({"x": x, "y": y}).to_csv(ref, index=False)
    base = (SMOKE / "s_curve_ldm_pure_pursuit.toml").read_text()
    base = base.replace('map = "../../maps', f'map = "{ROOT}/maps')
    head, _, _ = base.partition("[planner]")
    scen = tmp_path / "estimation.toml"
    scen.write_text(
        head + f'[planner]\nkind = "ldm"\nmode = "estimation"\nreference = "{ref}"\n'
        '[controller]\nkind = "pure_pursuit"\n'
    )
    result = run_scenario(scenario_io.load(scen)).result
    # the planned path settles 0.4 m right of the lane centre, like the reference
    late = result.s > 100.0
    assert np.abs(result.path_d[late] + 0.4).max() < 0.08
    assert np.median(np.abs(result.path_d[late] + 0.4)) < 0.01


def test_optimize_nodes_improves_on_its_start(ldm_run: Path) -> None:
    road = Road.from_net(S_CURVE_NET)
    drive = load(ldm_run)
    res = optimize_nodes(road, drive, initial=(40.0, 80.0, 120.0), window=400, step=200)
    d = np.array(res.node_distances)
    assert np.all(np.diff(d) > 0.0) and d[0] > 0.0 and d[-1] <= 150.0
    assert res.cost_optimal <= res.cost_initial
    assert res.windows >= 3


def test_bad_drives(tmp_path: Path) -> None:
    bad = tmp_path / "d.csv"
    pd.DataFrame({"x": [0.0, 1.0], "z": [0.0, 1.0]}).to_csv(bad, index=False)
    with pytest.raises(DriveError, match=r"d.csv: no column 'y'"):
        load(bad)
    pd.DataFrame({"x": [0.0, np.nan, 2.0], "y": [0.0, 1.0, 2.0]}).to_csv(bad, index=False)
    with pytest.raises(DriveError, match=r"column 'x' has a non-finite value at row 1"):
        load(bad)
    with pytest.raises(DriveError, match="not found"):
        load(tmp_path / "none.parquet")
    folder = tmp_path / "run"
    folder.mkdir()
    shutil.copy(bad, folder / "x.csv")
    assert main(["calibrate", str(tmp_path / "none.csv"), "-o", str(tmp_path / "p.toml")]) == 2

"""Parameter files (sim/config/params_file.py): what calibrate writes, a scenario reads back
bit for bit, and a broken one is an error naming the file and the key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.calibration import ELDMFit, FitQuality, LDMFit
from sim.config import params_file
from sim.config.errors import ParamsError

Q = FitQuality(
    r2=np.array([0.9, np.nan, 0.5]),
    residual_std=np.array([0.01, 0.02, 0.03]),
    samples=123,
    condition=630.25,
    std_error=np.full((3, 3), 1.5),
)
P = np.array([[2751.0, -2949.0, 327.0], [-40.0, 460.0, -297.0], [0.1 + 0.2, 1340.0, -23.0]])


def test_written_parameters_read_back_bit_for_bit(tmp_path: Path) -> None:
    eldm = ELDMFit(P, 2.0 * P, np.array([0.1, 0.0, -0.1]), Q)
    f = tmp_path / "params.toml"
    f.write_text(params_file.dumps((10.0, 39.0, 137.0), LDMFit(P, Q), eldm, 'on "x"\\y'))
    ldm = params_file.load(f, "ldm")
    assert ldm["node_distances"] == [10.0, 39.0, 137.0]
    np.testing.assert_array_equal(np.array(ldm["P"]), P)  # full precision (0.1 + 0.2 too)
    assert ldm["curvature_unit"] == "1/m" and ldm["samples"] == 123
    assert ldm["r2"] == [0.9, 0.0, 0.5]  # not measured: 0, not NaN
    back = params_file.load(f, "eldm")
    np.testing.assert_array_equal(np.array(back["P_right"]), 2.0 * P)
    assert back["straight"] == [0.1, 0.0, -0.1]


def test_a_broken_file_names_itself_and_the_key(tmp_path: Path) -> None:
    f = tmp_path / "p.toml"
    f.write_text("[ldm]\nnode_distances = [10.0, 10.5]\nP = [[1.0, 0.0], [0.0, 1.0]]\n")
    with pytest.raises(ParamsError, match=r"p.toml: \[ldm\] node_distances = .*1 m apart"):
        params_file.load(f, "ldm")
    with pytest.raises(ParamsError, match=r"p.toml: has no \[eldm\] table"):
        params_file.load(f, "eldm")
    f.write_text("[ldm]\nnode_distances = [10.0]\n")
    with pytest.raises(ParamsError, match="needs the key 'P'"):
        params_file.load(f, "ldm")

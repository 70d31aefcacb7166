"""Scenario files: strict schema, clear errors, the shipped files, `ldmsim run`."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from sim.cli import main
from sim.config import scenario as scenario_io
from sim.config.scenario import ScenarioError
from tests.conftest import ROOT

SHIPPED = sorted(
    p
    for p in ROOT.glob("scenarios/**/*.toml")
    if p.parent.name not in ("sweeps", "mappings", "searches")
    and "[search]" not in p.read_text()  # the benchmarks' search files
)
GOOD = """
name = "t"
[route]
map = "{map}"
[planner]
kind = "midlane"
[controller]
kind = "stanley"
"""


def _write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "scen.toml"
    f.write_text(text.format(map=ROOT / "maps/s_curve/s_curve.net.xml"))
    return f


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenarios_load_and_their_maps_exist(path: Path) -> None:
    sc = scenario_io.load(path)
    assert sc.map_path().is_file()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            ("[planner]", "[planner]\nperod = 3"),
            r"scen.toml: unknown key 'planner.perod'; allowed keys: \['kind', 'path', 'period'",
        ),
        (
            ("[planner]", "[planner]\nperiod = 0"),
            r"scen.toml: key 'planner.period' = 0: .*allowed range \[1, 100000\]",
        ),
        (
            ('kind = "stanley"', 'kind = "mpc"'),
            r"scen.toml: \[controller\]: 'mpc' is not one of the built-in controllers "
            r"\['pure_pursuit', 'stanley', 'lqr', 'fmu'\], 'python'",
        ),
        (
            ("[route]", "[sensor]\nnoise_std = 2.0\n[route]"),
            r"key 'sensor.noise_std' = 2.0: .*allowed range \[0.0, 1.0\]",
        ),
        (('name = "t"', 'name = "t"\nsped = 3'), r"unknown key 'sped'"),
        (("[controller]", "[controller]\ngain = -1"), r"key 'controller.gain' = -1"),
    ],
)
def test_bad_values_name_the_file_the_key_and_the_range(
    tmp_path: Path, edit: tuple[str, str], message: str
) -> None:
    f = _write(tmp_path, GOOD.replace(*edit))
    with pytest.raises(ScenarioError, match=message):
        scenario_io.load(f)


def test_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="scenario file not found"):
        scenario_io.load(tmp_path / "none.toml")
    with pytest.raises(ScenarioError, match=r"scen\.toml: not a valid TOML"):
        scenario_io.load(_write(tmp_path, "name = \n"))


def test_ldmsim_run_writes_metrics_and_time_series(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    scen = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"
    assert main(["run", str(scen), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "curve 2" in printed and "viol. [%]" in printed and "a_y [m/s²]" in printed
    m = json.loads((out / "metrics.json").read_text())
    for key in (
        "border_violation_ratio",
        "centre_line_violation_ratio",
        "road_edge_violation_ratio",
        "lateral_only_violation_ratio",
        "min_border_distance_m",
        "rms_tracking_error_m",
        "max_tracking_error_m",
        "max_lateral_accel_mps2",
        "curves",
        "replans",
        "planner_fallbacks",
    ):
        assert key in m
    assert set(m["curves"][0]) >= {"number", "border_violation_ratio", "min_border_distance_m"}
    frame = pd.read_parquet(out / "timeseries.parquet")
    assert len(frame) == m["steps"]
    assert main(["plot", str(out), "--curve", "2"]) == 0
    assert (out / "run.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "curve2.png").is_file()


def test_ldmsim_run_bad_scenario_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = _write(tmp_path, GOOD.replace("[planner]", "[planner]\nperiod = -4"))
    assert main(["run", str(f), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ldmsim: error: ") and "planner.period" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("nodes", "speed", "period", "ok"),
    [
        ([1.0, 2.0, 3.0], 25.0, 30, False),  # a 3 m path at 25 m/s, replanned every 37.5 m
        ([10.0, 20.0, 37.5], 25.0, 30, True),  # ends just where the next replan starts
        ([10.0, 20.0, 37.0], 25.0, 30, False),
        ([10.0, 39.0, 137.0], 30.0, 60, True),  # 90 m between replans
        ([10.0, 39.0, 80.0], 30.0, 60, False),
    ],
)
def test_the_last_node_reaches_the_next_replan(
    tmp_path: Path, nodes: list[float], speed: float, period: int, ok: bool
) -> None:
    text = GOOD.replace('kind = "midlane"', "\n".join([
        'kind = "ldm"', "zero_offsets = true", f"node_distances = {nodes}", f"period = {period}",
    ])).replace("[planner]", f"[speed]\nvalue = {speed}\n[planner]")  # fmt: skip
    f = _write(tmp_path, text)
    if ok:
        scenario_io.load(f)
        return
    reach = speed * period * 0.05
    with pytest.raises(ScenarioError, match=rf"the last node is nearer than the {reach:g} m"):
        scenario_io.load(f)

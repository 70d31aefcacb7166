"""CI gates (sim/batch/check.py): bounds that hold, break, or cannot be read, and the
JUnit file a CI server reads."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.batch.check import check_paths, scenario_files, write_junit
from sim.config.errors import ScenarioError
from tests.conftest import S_CURVE_NET

SCENARIO = f"""name = "gate"
[route]
map = "{S_CURVE_NET}"
start = 300.0
stop = 900.0
[planner]
kind = "midlane"
[controller]
kind = "pure_pursuit"
[expect]
border_violation_ratio = 0
rms_tracking_error_m = "<= 1e-9"
no_such_metric = "< 1"
"""


def test_a_gate_reports_each_bound_and_junit_says_so(tmp_path: Path) -> None:
    f = tmp_path / "gate.toml"
    f.write_text(SCENARIO)
    broken = tmp_path / "broken.toml"
    broken.write_text("name = 3\n")
    lines: list[str] = []
    report = check_paths([f, broken], out=lines.append)
    gate, bad = report.scenarios
    ok = {b.key: b.ok for b in gate.bounds}
    assert ok == {"border_violation_ratio": True, "rms_tracking_error_m": False,
                  "no_such_metric": False}  # fmt: skip
    assert bad.error and "ScenarioError" in bad.error
    assert len(report.failures()) == 3 and report.count() == 3
    xml = write_junit(report, tmp_path / "check.xml").read_text()
    assert xml.count("<failure") == 2 and xml.count("<error") == 1
    assert "breaks &lt;= 1e-09" in xml or "breaks <= 1e-09" in xml


def test_folders_give_their_scenarios_sorted_and_an_empty_one_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "b.toml").write_text("")
    (tmp_path / "a.toml").write_text("")
    assert [p.name for p in scenario_files([tmp_path])] == ["a.toml", "b.toml"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(ScenarioError, match="empty: no scenario files"):
        scenario_files([tmp_path / "empty"])
    with pytest.raises(ScenarioError, match="x: no such scenario file or folder"):
        scenario_files([tmp_path / "x"])

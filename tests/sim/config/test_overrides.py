"""--set KEY=VALUE (sim/config/overrides.py): scenario keys from the command line,
validated as if written in the file, on every command that reads a scenario."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sim.cli import main
from sim.config.overrides import OverrideError, apply_set, parse_set
from tests.conftest import ROOT

SMOKE = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"


def _scenario(tmp_path: Path) -> Path:
    f = tmp_path / "s.toml"
    f.write_text(SMOKE.read_text().replace("../../maps", str(ROOT / "maps")))
    return f


@pytest.mark.parametrize(
    ("text", "parts", "value"),
    [
        ("speed.value=22.5", ["speed", "value"], 22.5),
        ('planner.path="g2"', ["planner", "path"], "g2"),
        ("planner.node_distances=[10, 39, 137]", ["planner", "node_distances"], [10, 39, 137]),
        ("traffic.enabled = true", ["traffic", "enabled"], True),
        ("seed=3", ["seed"], 3),
    ],
)
def test_a_set_is_a_dotted_key_and_a_toml_value(text: str, parts: list, value: object) -> None:
    assert parse_set(text) == (parts, value)


@pytest.mark.parametrize(
    ("text", "said"),
    [
        ("speed.value", "give KEY=VALUE"),
        ("speed.value=abc", "'abc' is not a TOML value"),
        ("speed..value=1", "is no dotted key"),
        ("=1", "is no dotted key"),
        ("planner.P.3.0=1", "'planner.P.3': the list has 3 element(s), indices 0..2"),
        ("planner.P.x=1", "'planner.P.x': the list has 3 element(s)"),
        ("speed.value.x=1", "'speed.value' is a value, not a table"),
    ],
)
def test_a_broken_set_is_one_line_naming_it(text: str, said: str) -> None:
    data = {"speed": {"value": 25.0}, "planner": {"P": [[1, 2, 3], [4, 5, 6], [7, 8, 9]]}}
    with pytest.raises(OverrideError, match=None) as err:
        apply_set(data, text)
    assert said in str(err.value) and "\n" not in str(err.value)


def test_a_list_element_is_set_in_place_and_the_file_is_untouched() -> None:
    data = {"planner": {"P": [[1, 2], [3, 4]]}}
    assert apply_set(data, "planner.P.1.0=9.5") == {"planner": {"P": [[1, 2], [9.5, 4]]}}
    assert data == {"planner": {"P": [[1, 2], [3, 4]]}}


def test_run_show_and_check_take_sets_validated_as_the_file_is(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = _scenario(tmp_path)
    assert main(["run", str(f), "--set", "speed.value=20", "--set", "route.stop=900",
                 "-o", str(tmp_path / "r")]) == 0  # fmt: skip
    scenario = json.loads((tmp_path / "r" / "scenario.json").read_text())
    assert scenario["speed"]["value"] == 20.0 and scenario["route"]["stop"] == 900.0
    assert scenario["overrides"] == ["speed.value=20", "route.stop=900"]
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["end_reason"] == "completed"
    capsys.readouterr()
    assert main(["show", str(f), "--set", 'planner.path="g2"']) == 0
    shown = capsys.readouterr().out
    assert 'path = "g2"' in shown and "max_steer = 0.5" in shown  # defaults filled in
    assert main(["show", str(f), "--set", "speed.valu=3"]) == 2
    assert "--set speed.valu=3: unknown key 'speed.valu'; allowed keys:" in capsys.readouterr().err
    assert main(["show", str(f), "--set", "speed.value=-3"]) == 2
    assert capsys.readouterr().err.startswith("ldmsim: error: --set speed.value=-3: ")
    # check: the bound that held at 25 m/s is broken at 35 m/s
    assert main(["check", str(f)]) == 0
    assert main(["check", str(f), "--set", "speed.value=35",
                 "--set", "expect.max_tracking_error_m='<= 0.0001'"]) == 1  # fmt: skip


def test_sweep_search_and_export_take_sets_for_their_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from sim.batch.sweep import load_rows

    f = _scenario(tmp_path)
    sweep = tmp_path / "sw.toml"
    sweep.write_text(f'[sweep]\nname = "w"\nbase = "{f}"\n[axes]\n"planner.period" = [20, 30]\n')
    assert main(["-q", "sweep", str(sweep), "--set", "route.stop=700", "-o",
                 str(tmp_path / "w")]) == 0  # fmt: skip
    rows = load_rows(tmp_path / "w")
    assert all(json.loads(s)["route"]["stop"] == 700.0 for s in rows["scenario"])
    assert main(["-q", "sweep", str(sweep), "--set", "route.stopp=700", "-o",
                 str(tmp_path / "w2")]) == 2  # fmt: skip
    assert "--set route.stopp=700: unknown key 'route.stopp'" in capsys.readouterr().err
    assert main(["export", "openscenario", str(f), "--set", "speed.value=20", "-o",
                 str(tmp_path / "x")]) == 0  # fmt: skip
    assert main(["-q", "run", str(f), "--set", "route.stop=700", "-o", str(tmp_path / "r")]) == 0
    capsys.readouterr()
    assert main(["export", "commonroad", str(tmp_path / "r"), "--set", "speed.value=2",
                 "-o", str(tmp_path / "c.xml")]) == 2  # fmt: skip
    assert "--set changes a scenario file; a run folder is what it ran" in capsys.readouterr().err


def test_sets_that_only_hold_together_are_taken_in_any_order(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = _scenario(tmp_path)
    f.write_text(
        f.read_text().replace('direction = "forward"', 'direction = "forward"\nstop = 140.0')
    )
    for sets in (["route.start=145", "route.stop=300"], ["route.stop=300", "route.start=145"]):
        argv = ["show", str(f)]
        for s in sets:
            argv += ["--set", s]
        assert main(argv) == 0, capsys.readouterr().err
    assert main(["show", str(f), "--set", "route.start=145"]) == 2
    assert "--set route.start=145: key 'route.stop' = 140.0 must be beyond" in (
        capsys.readouterr().err
    )
    assert main(["show", str(f), "--set", 'seed=1\nname="zzz"']) == 2  # one value only


def test_a_quoted_key_part_may_hold_dots() -> None:
    """A curve's gate, expect."curves.2.<metric>", could not be set."""
    parts, value = parse_set('expect."curves.2.rms_tracking_error_m"="<= 0.01"')
    assert parts == ["expect", "curves.2.rms_tracking_error_m"] and value == "<= 0.01"
    with pytest.raises(OverrideError, match="is no dotted key"):
        parse_set('expect."unclosed=1')

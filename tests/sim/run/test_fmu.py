"""FMI 2.0 co-simulation FMUs as controllers (sim/run/fmu.py): real FMUs built with
pythonfmu, stepped by fmpy in closed loop on the S-curve."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim.config import scenario as scenario_io
from sim.config.errors import PluginError, PluginRunError
from sim.run.runner import run_scenario
from tests.conftest import ROOT, S_CURVE_NET

HERE = Path(__file__).resolve().parent / "fmus"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from pythonfmu.builder import FmuBuilder

    out = tmp_path_factory.mktemp("fmus")
    for script in ("plateral.py", "nanafter.py", "failsstep.py"):
        FmuBuilder.build_FMU(HERE / script, dest=out)
    return out


def _scenario(folder: Path, controller: dict[str, Any], stop: float = 1500.0) -> Any:
    table = {
        "name": "fmu",
        "route": {"map": str(S_CURVE_NET), "start": 300.0, "stop": stop},
        "planner": {"kind": "midlane"},
        "controller": controller,
    }
    return scenario_io.from_dict(table, folder / "s.toml")


def test_a_known_p_controller_steers_as_predicted(fmus: Path, tmp_path: Path) -> None:
    """The FMU and the same law in Python (the example's LateralP) drive the same run,
    bit for bit: its inputs, mapping and parameters reach it, its output is the command."""
    fmu = {
        "kind": "fmu", "fmu": str(fmus / "PLateral.fmu"),
        "fmu_inputs": {"e": "heading_error"},
        "parameters": {"k_lateral": 0.05, "k_heading": 0.8, "wheelbase": 2.686},
    }  # fmt: skip
    sys.path.insert(0, str(ROOT / "examples" / "plugin_planner"))
    same = {"kind": "python", "entry": "ldmsim_example_plugins.controllers:LateralP",
            "options": {"k_lateral": 0.05, "k_heading": 0.8}}  # fmt: skip
    a = run_scenario(_scenario(tmp_path, fmu), output=tmp_path / "run")
    b = run_scenario(_scenario(tmp_path, same))
    np.testing.assert_array_equal(a.result.steer, b.result.steer)
    assert a.metrics["border_violation_ratio"] == 0.0 and a.result.end == "stop"
    rec = json.loads((tmp_path / "run" / "scenario.json").read_text())["plugins"]["controller"]
    assert rec["entry"] == "fmu:PLateral.fmu" and len(rec["module_hash"]) == 16


def test_an_fmu_that_writes_nan_or_fails_its_step_is_named_with_the_step(
    fmus: Path, tmp_path: Path
) -> None:
    nan = _scenario(tmp_path, {"kind": "fmu", "fmu": str(fmus / "NaNAfter.fmu")})
    with pytest.raises(PluginRunError, match=r"controller fmu:NaNAfter.fmu at step 21 "
                       r"\(t = 1.05 s\): returned a steering angle of nan"):  # fmt: skip
        run_scenario(nan)
    fails = _scenario(tmp_path, {"kind": "fmu", "fmu": str(fmus / "FailsStep.fmu")})
    with pytest.raises(PluginRunError, match=r"controller fmu:FailsStep.fmu at step 10 "):
        run_scenario(fails)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        ({"fmu": "nope.fmu"}, r"key 'controller.fmu' = '.*nope.fmu': no such file"),
        ({"fmu": str(S_CURVE_NET)}, r"not an FMU that fmpy can read"),
        ({"fmu_inputs": {"e": "curvature"}}, r"'controller.fmu_inputs.e' = 'curvature': not an"),
        ({"fmu_outputs": {"steer": "torque"}}, r"'controller.fmu_outputs.steer' = 'torque'"),
        ({"parameters": {"gain": 1.0}}, r"PLateral.fmu has no variable\(s\) \['gain'\]"),
    ],
)
def test_a_broken_fmu_table_names_the_key(
    fmus: Path, tmp_path: Path, edit: dict[str, Any], match: str
) -> None:
    table = {"kind": "fmu", "fmu": str(fmus / "PLateral.fmu"), **edit}
    with pytest.raises(PluginError, match=match):
        run_scenario(_scenario(tmp_path, table))


def test_an_fmu_is_freed_when_its_run_ends_and_a_broken_one_leaves_no_files(
    fmus: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The instance, its library and fmpy's extracted copy go when the run ends (they
    went at the interpreter's exit, in no order: glibc aborted 1 run in 6 there); an FMU
    whose instance cannot be made leaves no extracted copy in TMPDIR."""
    import tempfile
    import zipfile

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    fmu = {
        "kind": "fmu", "fmu": str(fmus / "PLateral.fmu"), "fmu_inputs": {"e": "heading_error"},
        "parameters": {"k_lateral": 0.05, "k_heading": 0.8, "wheelbase": 2.686},
    }  # fmt: skip
    run_scenario(_scenario(tmp_path, fmu, stop=600.0))
    assert list(scratch.iterdir()) == []  # freed and removed with the run, not at exit
    broken = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(fmus / "PLateral.fmu") as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            if "binaries" not in item.filename:  # no shared library to instantiate
                dst.writestr(item, src.read(item.filename))
    with pytest.raises(Exception):  # noqa: B017  (how it is refused is the FMU tests' own)
        run_scenario(_scenario(tmp_path, {**fmu, "fmu": str(broken)}))
    assert list(scratch.iterdir()) == []

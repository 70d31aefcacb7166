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


def _copy_fmu(src: Path, dst: Path, keep: Any = None, edit: Any = None) -> Path:
    """A copy of an FMU with entries left out (``keep(name)`` false) or changed
    (``edit(name, bytes)``)."""
    import zipfile

    with zipfile.ZipFile(src) as zin:
        items = [(item, zin.read(item.filename)) for item in zin.infolist()]
    with zipfile.ZipFile(dst, "w") as zout:
        for item, data in items:
            if keep is None or keep(item.filename):
                zout.writestr(item, edit(item.filename, data) if edit else data)
    return dst


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ("no_resources", r"'NoResources.fmu': a PythonFMU .* FMU without its resources/"),
        (
            "identifier",
            r"needs binaries/linux64/Nope.so \(modelIdentifier 'Nope'\); the FMU has "
            r"\['binaries/linux64/PLateral.so'",
        ),
        ("not_a_library", r"binaries/linux64/PLateral.so is not a shared library"),
    ],
)
def test_a_broken_fmu_is_refused_naming_what_it_lacks_before_fmpy_loads_it(
    fmus: Path, tmp_path: Path, change: str, match: str
) -> None:
    """Without its resources/ a PythonFMU FMU ended the process on a segfault (139); a
    modelIdentifier with no library and a library that is not one were internal errors
    (exit 3) from inside fmpy. Each is now the user's FMU, named before it is loaded."""
    import re

    src = fmus / "PLateral.fmu"
    name = {"no_resources": "NoResources", "identifier": "Ident", "not_a_library": "NotSo"}
    dst = tmp_path / f"{name[change]}.fmu"
    if change == "no_resources":
        _copy_fmu(src, dst, keep=lambda n: not n.startswith("resources/"))
    elif change == "identifier":
        _copy_fmu(src, dst, edit=lambda n, d: re.sub(
            rb'modelIdentifier="[^"]*"', b'modelIdentifier="Nope"', d
        ) if n == "modelDescription.xml" else d)  # fmt: skip
    else:
        _copy_fmu(src, dst, edit=lambda n, d: b"not an ELF" if n.endswith(".so") else d)
    fmu = {"kind": "fmu", "fmu": str(dst), "fmu_inputs": {"e": "heading_error"}}
    with pytest.raises(PluginError, match=match):
        run_scenario(_scenario(tmp_path, fmu, stop=600.0))


def test_a_guid_the_library_was_not_built_with_is_refused(tmp_path: Path) -> None:
    """A C FMU compiles its GUID into its library; a modelDescription.xml whose guid is
    none of the library's was changed after the build (a PythonFMU library holds none, so
    its GUID cannot be checked and is not)."""
    from types import SimpleNamespace

    from fmpy import platform, sharedLibraryExtension

    from sim.run.fmu import _check_unpacked

    built = "{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
    lib = tmp_path / "binaries" / platform / f"C{sharedLibraryExtension}"
    lib.parent.mkdir(parents=True)
    lib.write_bytes(b"\x7fELF\x02\x01\x01" + b"\0" * 64 + built.encode() + b"\0trailer")

    def md(guid: str, tool: str = "a C tool") -> Any:
        return SimpleNamespace(
            guid=guid, generationTool=tool, coSimulation=SimpleNamespace(modelIdentifier="C")
        )

    _check_unpacked(tmp_path, md(built), "c.fmu")  # its own GUID, braces or not
    _check_unpacked(tmp_path, md(built.strip("{}").upper()), "c.fmu")
    said = (
        r"c.fmu: modelDescription.xml's guid '\{00000000-0000-0000-0000-000000000000\}' is "
        r"not the one its library was built with \(8c4e810f-3df3-4a00-8276-176fa3c9f000\)"
    )
    with pytest.raises(PluginError, match=said):
        _check_unpacked(tmp_path, md("{00000000-0000-0000-0000-000000000000}"), "c.fmu")
    lib.write_bytes(b"\x7fELF\x02\x01\x01" + b"\0" * 64)  # a generic library: no GUID held
    (tmp_path / "resources").mkdir()
    (tmp_path / "resources" / "slavemodule.txt").write_text("c")
    _check_unpacked(tmp_path, md("{00000000-0000-0000-0000-000000000000}", "PythonFMU"), "c")


@pytest.mark.slow
def test_fifty_fmu_runs_in_their_own_processes_end_without_an_abort(
    fmus: Path, tmp_path: Path
) -> None:
    """The glibc abort at exit (1 run in 6) came as the interpreter unloaded fmpy's and
    the FMU's libraries in no order. 50 ``ldmsim run`` processes in a row (two at a time):
    every one exits 0 having written its run."""
    import subprocess
    from concurrent.futures import ThreadPoolExecutor

    scenario = tmp_path / "s.toml"
    scenario.write_text(
        f'name = "fmu"\n[route]\nmap = "{S_CURVE_NET}"\nstart = 300.0\nstop = 500.0\n'
        '[planner]\nkind = "midlane"\n[controller]\nkind = "fmu"\n'
        f'fmu = "{fmus / "PLateral.fmu"}"\n[controller.fmu_inputs]\ne = "heading_error"\n'
    )
    ldmsim = Path(sys.executable).parent / "ldmsim"

    def one(k: int) -> tuple[int, str]:
        out = subprocess.run(
            [str(ldmsim), "run", str(scenario), "-o", str(tmp_path / f"r{k}")],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        return out.returncode, out.stderr[-300:]

    with ThreadPoolExecutor(2) as pool:
        codes = list(pool.map(one, range(50)))
    bad = [(k, c) for k, c in enumerate(codes) if c[0] != 0]
    assert not bad, bad
    assert all((tmp_path / f"r{k}" / "metrics.json").is_file() for k in range(50))

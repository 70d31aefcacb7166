"""Bad input never becomes a traceback, a hang or garbage: a seeded property-based fuzz.

Mutated scenario, sweep, params, drive and net files go through the public commands
(``sim.cli.main`` in this process, as a user's shell would run them). Each either runs to
finite, strict-JSON metrics (exit 0) or stops with exit 2 and one line that names the file.
Hypothesis is derandomised (the same cases every run) and bounded so the suite runs in CI
in a few minutes (``make test-fast`` runs a twentieth of the cases: ``LDMSIM_FUZZ=fast``); the
outcome counts are written to ``$LDMSIM_FUZZ_REPORT`` if set.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner import jit
from sim.cli import main
from sim.run.runner import RUN_FILES
from tests.conftest import S_CURVE_NET
from tests.sim.world.test_netroute import OSM

OUTCOMES: Counter[str] = Counter()
#: ``LDMSIM_FUZZ=fast`` (``make test-fast``): a twentieth of each surface's cases, at least two
FAST = os.environ.get("LDMSIM_FUZZ") == "fast"


def examples(n: int) -> int:
    """The number of cases of a surface: ``n``, or a twentieth of it in a fast run."""
    return max(2, n // 20) if FAST else n


SETTINGS = {
    "deadline": None,
    "derandomize": True,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
}

# -- values a careless or hostile file holds ------------------------------------------------

NUMBERS = st.one_of(
    st.sampled_from([0, -1, 1, 1e-9, 1e-5, 1e12, 1e300, -1e300, 0.05, 25.0, 3.7, 1000.0]),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.integers(-(2**40), 2**40),
)
SCALARS = st.one_of(NUMBERS, st.booleans(), st.text(max_size=12), st.just("../nope.net.xml"))
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml(d: dict[str, Any]) -> str:
    """A minimal TOML writer: top-level keys, then one table per dict value."""
    lines = [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"[{json.dumps(k)}]")
            lines += [f"{json.dumps(kk)} = {_toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def _leaves(d: dict[str, Any], prefix: tuple[str, ...] = ()) -> Iterator[tuple[str, ...]]:
    for k, v in d.items():
        if isinstance(v, dict) and v:
            yield from _leaves(v, (*prefix, k))
        else:
            yield (*prefix, k)


@st.composite
def mutated(draw: Any, base: dict[str, Any], extra_keys: list[tuple[str, ...]]) -> dict[str, Any]:
    """``base`` with one to three keys set to odd values, deleted or added."""
    d = json.loads(json.dumps(base))
    keys = list(_leaves(d)) + extra_keys
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(keys))
        node = d
        for part in path[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                break
        else:
            if draw(st.integers(0, 5)) == 0:
                node.pop(path[-1], None)
            else:
                node[path[-1]] = draw(VALUES)
    return d


# -- judging an outcome -------------------------------------------------------------------


def _strict(text: str) -> Any:
    def refuse(name: str) -> None:
        raise AssertionError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def _finite(value: Any) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    return True


def judge(
    kind: str, argv: list[str], names: str | tuple[str, ...], capsys: pytest.CaptureFixture[str]
) -> int:
    """Run ``ldmsim argv``; assert a clean outcome and count it: a rejection is one line
    that names the broken input (one of ``names``)."""
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        last = err[-1] if err else ""
        assert last.startswith("ldmsim: error: "), err
        wanted = (names,) if isinstance(names, str) else names
        assert any(n in last for n in wanted), (wanted, last)
        OUTCOMES[f"{kind}: clean rejection"] += 1
    else:
        assert code == 0, (code, err[-3:])
        OUTCOMES[f"{kind}: ran"] += 1
    return code


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    target = os.environ.get("LDMSIM_FUZZ_REPORT")
    if target:
        Path(target).write_text(json.dumps(dict(sorted(OUTCOMES.items())), indent=2) + "\n")


# -- scenario files ------------------------------------------------------------------------

SCENARIO = {
    "name": "fuzz",
    "seed": 0,
    "dt": 0.05,
    "route": {"map": str(S_CURVE_NET), "start": 800.0, "duration": 4.0},
    "speed": {"value": 25.0},
    "planner": {
        "kind": "ldm",
        "node_distances": [10.0, 39.0, 137.0],
        "curvature_unit": "1e-3/m",
        "P": [[2.751, -2.949, 0.327], [-0.040, 0.460, -0.297], [-1.177, 1.340, -0.023]],
        "period": 30,
    },
    "controller": {"kind": "pure_pursuit"},
    "vehicle": {"model": "kinematic"},
    "sensor": {"view_range": 150.0},
}
SCENARIO_EXTRA = [
    ("route", "stop"),
    ("route", "lane"),
    ("route", "edges"),
    ("speed", "profile"),
    ("speed", "curve_lateral_accel"),
    ("planner", "path"),
    ("planner", "max_lateral_accel"),
    ("planner", "offset_bound"),
    ("planner", "params"),
    ("planner", "reference"),
    ("planner", "mode"),
    ("vehicle", "lf"),
    ("vehicle", "rear_overhang"),
    ("vehicle", "width"),
    ("vehicle", "friction"),
    ("vehicle", "tyre"),
    ("sensor", "noise_std"),
    ("sensor", "max_fit_error"),
    ("controller", "lookahead_gain"),
    ("traffic", "enabled"),
    ("expect", "border_violation_ratio"),
    ("nonsense",),
]


@settings(max_examples=examples(380), **SETTINGS)
@given(mutated(SCENARIO, SCENARIO_EXTRA))
def test_mutated_scenarios(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data: dict[str, Any]
) -> None:
    folder = Path(os.urandom(4).hex())
    f = tmp_path / folder / "s.toml"
    f.parent.mkdir()
    f.write_text(toml(data))
    out = f.parent / "run"
    if judge("scenario", ["run", str(f), "-o", str(out), "--timeout", "30"], str(f), capsys) == 0:
        metrics = _strict((out / "metrics.json").read_text())
        assert _finite({k: v for k, v in metrics.items() if v is not None})
    shutil.rmtree(f.parent, ignore_errors=True)


# -- plugins in scenario files -----------------------------------------------------------

CASES = "tests.sim.run.plugin_cases"
PLUGIN_SCENARIO = {
    **SCENARIO,
    "route": {"map": str(S_CURVE_NET), "start": 800.0, "duration": 3.0},
    "planner": {"kind": "python", "entry": f"{CASES}:Midlane", "options": {"period": 30}},
    "controller": {"kind": "pure_pursuit"},
    "vehicle": {"model": "python", "entry": f"{CASES}:PointMass", "options": {}},
}
ENTRIES = st.one_of(
    st.sampled_from(
        [
            f"{CASES}:Midlane", f"{CASES}:RaisesAt", f"{CASES}:Bad", f"{CASES}:Mutates",
            f"{CASES}:NoPlan", f"{CASES}:PointMass", f"{CASES}:BadFields", f"{CASES}:Nope",
            f"{CASES}:SteersNaN", f"{CASES}:Eager", f"{CASES}:Exits", f"{CASES}:ReadsBad",
            f"{CASES}",
            "os.path:join",
            "zz_no_such_module:X", ":X", "a:", f"{CASES}:Midlane.Options", "",
        ]
    ),
    st.text(max_size=10).map(lambda t: f"zz_fuzz_{t}:Planner"),  # never a real module
)
KINDS = st.sampled_from(["python", "midlane", "ldm", "pure_pursuit", "kinematic", "dynamic",
                         "preview_quintic", "PYTHON", "", "mpc"])  # fmt: skip
RUNTIME = {  # plugins that load, and some of which break while they run
    "planner": st.sampled_from([f"{CASES}:{n}" for n in ("Midlane", "Eager", "RaisesAt", "Bad",
                                                        "Mutates", "Exits")]),
    "controller": st.sampled_from([f"{CASES}:SteersNaN"]),
}  # fmt: skip
OPTION_NAMES = st.sampled_from(["period", "perod", "at", "how", "nan_at", "wheelbase", ""])


@st.composite
def plugin_scenarios(draw: Any) -> dict[str, Any]:
    """The plugin scenario (a plugin planner and vehicle model on pure pursuit) with its
    kinds, entries and options broken in any combination."""
    d = json.loads(json.dumps(PLUGIN_SCENARIO))
    for table, kind in (("planner", "kind"), ("controller", "kind"), ("vehicle", "model")):
        what = draw(st.integers(0, 12))  # 7-12 and 0: as it is
        if what == 1:
            d[table][kind] = draw(KINDS)
        elif what == 2:
            d[table]["entry"] = draw(ENTRIES)
        elif what == 3:
            d[table]["options"] = draw(st.dictionaries(OPTION_NAMES, VALUES, max_size=3))
        elif what == 4:
            d[table].pop("entry", None)
        elif what == 5:
            d[table]["options"] = draw(VALUES)
        elif what in (6, 7) and table != "vehicle":  # a plugin that may break while it runs
            d[table] = {"kind": "python", "entry": draw(RUNTIME[table]), "options": {}}
    return d


@settings(max_examples=examples(160), **SETTINGS)
@given(plugin_scenarios())
def test_mutated_plugin_scenarios(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data: dict[str, Any]
) -> None:
    """A plugin's keys broken: a one-line error naming the file (exit 2), or a plugin that
    breaks while it runs named with its step (exit 4), never a traceback of ours."""
    f = tmp_path / os.urandom(4).hex() / "s.toml"
    f.parent.mkdir()
    f.write_text(toml(data))
    out = f.parent / "run"
    cwd = os.getcwd()
    code = main(["run", str(f), "-o", str(out), "--timeout", "30"])
    assert os.getcwd() == cwd  # no plugin moves ldmsim's working folder
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        assert err and err[-1].startswith("ldmsim: error: ") and str(f) in err[-1], err
        OUTCOMES["plugin scenario: clean rejection"] += 1
    elif code == 4:
        assert err[0].startswith("ldmsim: error in "), err
        assert " at step " in err[0] and "Traceback" not in "\n".join(err)
        assert not out.exists()  # nothing half-written
        OUTCOMES["plugin scenario: the plugin's error"] += 1
    else:
        assert code == 0, (code, err[-3:])
        assert _finite(_strict((out / "metrics.json").read_text())["steps"])
        OUTCOMES["plugin scenario: ran"] += 1
    shutil.rmtree(f.parent, ignore_errors=True)


@pytest.fixture(scope="module")
def fmu_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from pythonfmu.builder import FmuBuilder

    out = tmp_path_factory.mktemp("fmu")
    here = Path(__file__).resolve().parent / "sim" / "run" / "fmus"
    return Path(FmuBuilder.build_FMU(here / "plateral.py", dest=out))


FMU_NAMES = st.sampled_from(["e", "lateral_error", "path_curvature", "steer", "k_lateral",
                             "gain", "", "time"])  # fmt: skip
FMU_SIGNALS = st.one_of(
    st.sampled_from(["heading_error", "preview_offset_20", "preview_curvature_7.5", "speed",
                     "steer", "steer_rate", "curvature", "preview_offset_", ""]),
    SCALARS,
)  # fmt: skip


@settings(max_examples=examples(120), **SETTINGS)
@given(st.data())
def test_mutated_fmu_tables(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], fmu_file: Path, data: Any
) -> None:
    """An FMU controller's table broken: file, input and output maps, parameters."""
    table: dict[str, Any] = {"kind": "fmu", "fmu": str(fmu_file),
                             "fmu_inputs": {"e": "heading_error"}}  # fmt: skip
    for key, values in (
        ("fmu", st.one_of(st.just(str(fmu_file)), st.just(str(S_CURVE_NET)), SCALARS)),
        ("fmu_inputs", st.dictionaries(FMU_NAMES, FMU_SIGNALS, max_size=3)),
        ("fmu_outputs", st.dictionaries(FMU_NAMES, FMU_SIGNALS, max_size=2)),
        ("parameters", st.dictionaries(FMU_NAMES, NUMBERS, max_size=3)),
    ):
        if data.draw(st.integers(0, 2)) == 0:
            table[key] = data.draw(values)
    scenario = {**PLUGIN_SCENARIO, "vehicle": {"model": "kinematic"}, "controller": table,
                "planner": {"kind": "midlane"}}  # fmt: skip
    f = tmp_path / os.urandom(4).hex() / "s.toml"
    f.parent.mkdir()
    f.write_text(toml(scenario))
    code = main(["run", str(f), "-o", str(f.parent / "run"), "--timeout", "30"])
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        assert err[-1].startswith("ldmsim: error: ") and str(f) in err[-1], err
        OUTCOMES["fmu table: clean rejection"] += 1
    elif code == 4:
        assert err[0].startswith("ldmsim: error in controller fmu:"), err
        OUTCOMES["fmu table: the FMU's error"] += 1
    else:
        assert code == 0, (code, err[-3:])
        OUTCOMES["fmu table: ran"] += 1
    shutil.rmtree(f.parent, ignore_errors=True)


FMU_EDITS = st.sampled_from(["drop", "empty", "garbage", "truncate", "keep"])
FMU_XML_EDITS = st.sampled_from([
    (rb'guid="[^"]*"', b'guid="{00000000-0000-0000-0000-000000000000}"'),
    (rb'modelIdentifier="[^"]*"', b'modelIdentifier="Other"'),
    (rb'modelIdentifier="[^"]*"', b'modelIdentifier=""'),
    (rb'fmiVersion="2.0"', b'fmiVersion="3.0"'),
    (rb"<CoSimulation", b"<ModelExchange"),
    (rb'causality="output"', b'causality="local"'),
])  # fmt: skip


@settings(max_examples=examples(60), **SETTINGS)
@given(st.data())
def test_mutated_fmu_archives(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], fmu_file: Path, data: Any
) -> None:
    """An FMU archive broken: entries dropped, emptied, garbled or cut short (the library,
    the resources, the model description), or the model description's guid, identifier,
    version, kind or outputs changed. A clean rejection naming the file, the FMU's own
    error, or a run; never a crash of ldmsim's process."""
    import re
    import zipfile

    with zipfile.ZipFile(fmu_file) as zin:
        items = [(item, zin.read(item.filename)) for item in zin.infolist()]
    groups = ["binaries/linux64/", "resources/", "modelDescription.xml"]
    edits = {g: data.draw(FMU_EDITS, label=g) for g in groups}
    xml_edit = data.draw(st.none() | FMU_XML_EDITS, label="xml")
    dst = tmp_path / os.urandom(4).hex() / "Broken.fmu"
    dst.parent.mkdir()
    with zipfile.ZipFile(dst, "w") as zout:
        for item, body in items:
            how = next((edits[g] for g in groups if item.filename.startswith(g)), "keep")
            if how == "drop":
                continue
            if item.filename == "modelDescription.xml" and xml_edit is not None:
                body = re.sub(xml_edit[0], xml_edit[1], body)
            body = {"empty": b"", "garbage": os.urandom(64), "truncate": body[: len(body) // 3],
                    "keep": body}[how]  # fmt: skip
            zout.writestr(item, body)
    scenario = {**PLUGIN_SCENARIO, "vehicle": {"model": "kinematic"},
                "controller": {"kind": "fmu", "fmu": str(dst),
                               "fmu_inputs": {"e": "heading_error"}},
                "planner": {"kind": "midlane"}}  # fmt: skip
    f = dst.parent / "s.toml"
    f.write_text(toml(scenario))
    code = main(["run", str(f), "-o", str(f.parent / "run"), "--timeout", "30"])
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        assert err[-1].startswith("ldmsim: error: ") and str(f) in err[-1], err
        assert "Broken.fmu" in err[-1], err
        OUTCOMES["fmu archive: clean rejection"] += 1
    elif code == 4:
        assert err[0].startswith("ldmsim: error in controller fmu:"), err
        OUTCOMES["fmu archive: the FMU's error"] += 1
    else:
        assert code == 0, (code, err[-3:])
        OUTCOMES["fmu archive: ran"] += 1
    shutil.rmtree(f.parent, ignore_errors=True)


# -- sweep files ---------------------------------------------------------------------------


def _with_base(where: Path, fresh: bool = True) -> Path:
    """A folder (a new one in ``where``, or ``where``) holding ``base.toml``: the fuzz
    scenario, 2 s long, for sweep and search files to vary."""
    folder = where / os.urandom(4).hex() if fresh else where
    folder.mkdir(exist_ok=True)
    base = dict(SCENARIO, route={**SCENARIO["route"], "duration": 2.0})  # type: ignore[dict-item]
    (folder / "base.toml").write_text(toml(base))
    return folder


SWEEP = {
    "sweep": {"name": "fuzz", "base": "base.toml", "mode": "product", "timeout": 30},
    "axes": {"planner.period": [10, 30], "seed": {"range": [0, 1, 1]}},
}
SWEEP_EXTRA = [("sweep", "other"), ("axes", "planer.period"), ("axes", "sensor.noise_std")]


@settings(max_examples=examples(160), **SETTINGS)
@given(mutated(SWEEP, SWEEP_EXTRA))
def test_mutated_sweeps(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data: dict[str, Any]
) -> None:
    folder = _with_base(tmp_path)
    f = folder / "sweep.toml"
    f.write_text(toml(data))
    judge("sweep", ["sweep", str(f), "-o", str(folder / "out"), "--no-progress"], str(f), capsys)
    shutil.rmtree(folder, ignore_errors=True)


# -- search files (ldmsim search) ----------------------------------------------------------

SEARCH = {
    "search": {
        "name": "fuzz",
        "base": "base.toml",
        "objective": {"metric": "min_border_distance_m", "direction": "minimize"},
        "trials": 2,
        "seed": 0,
        "sampler": "random",
        "timeout": 30,
    },
    "space": {
        "speed.value": {"low": 15.0, "high": 30.0},
        "planner.period": {"low": 10, "high": 30, "step": 10},
    },
}
SEARCH_EXTRA = [
    ("search", "stop_at_first"),
    ("search", "bound"),
    ("search", "worst"),
    ("search", "kind"),
    ("search", "objective", "violate"),
    ("space", "planer.period"),
    ("space", "planner.node_distances.1"),
    ("space", "road.seed"),
    ("space", "controller.kind"),
    ("road", "seed"),
]


def _judge_search(kind: str, argv: list[str], f: Path, capsys: pytest.CaptureFixture[str]) -> int:
    """A search runs (exit 0), says every trial failed (exit 1, one line) or is refused in
    one line naming the file (exit 2)."""
    code = main(argv)
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    if code == 2:
        assert err and err[-1].startswith("ldmsim: error: ") and str(f) in err[-1], err[-3:]
        OUTCOMES[f"{kind}: clean rejection"] += 1
    elif code == 1:
        assert err and err[-1].startswith("every trial failed"), err[-3:]
        OUTCOMES[f"{kind}: every trial failed, said"] += 1
    else:
        assert code == 0, (code, err[-3:])
        assert re.search(r"^(lowest|highest) .*: trial \d+, ", captured.out, re.M), captured.out
        OUTCOMES[f"{kind}: ran"] += 1
    return code


@settings(max_examples=examples(120), **SETTINGS)
@given(mutated(SEARCH, SEARCH_EXTRA))
def test_mutated_searches(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data: dict[str, Any]
) -> None:
    folder = _with_base(tmp_path)
    road = data.get("road")
    if isinstance(road, dict):  # a short road: a generated one is built for real
        road.setdefault("length", 600.0)
    f = folder / "search.toml"
    f.write_text(toml(data))
    argv = ["search", str(f), "-o", str(folder / "out"), "--no-progress"]
    if _judge_search("search", argv, f, capsys) == 0:
        rows = list((folder / "out" / "runs").glob("*"))
        assert rows and (folder / "out" / "study.db").is_file()
    shutil.rmtree(folder, ignore_errors=True)


NODE_SEARCH = {
    "search": {
        "name": "fuzz",
        "kind": "nodes",
        "drive": "drive.parquet",
        "initial": [10.0, 39.0, 137.0],
        "window": 200,
        "step": 400,
        "max_windows": 2,
        "trials": 3,
        "sampler": "cmaes",
    },
    "space": {"planner.node_distances.1": {"low": 20.0, "high": 60.0}},
}
NODE_EXTRA = [
    ("search", "map"),
    ("search", "cost"),
    ("search", "direction"),
    ("search", "objective"),
    ("search", "base"),
    ("space", "planner.node_distances.0"),
    ("space", "planner.node_distances.2"),
    ("space", "speed.value"),
]


@settings(max_examples=examples(60), **SETTINGS)
@given(mutated(NODE_SEARCH, NODE_EXTRA))
def test_mutated_node_searches(
    drive_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], data: dict[str, Any]
) -> None:
    folder = tmp_path / os.urandom(4).hex()
    folder.mkdir()
    shutil.copy(drive_file, folder / "drive.parquet")
    f = folder / "nodes.toml"
    f.write_text(toml(data))
    code = main(["search", str(f), "-o", str(folder / "out"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:  # the search file, or the drive it names, in one line
        assert err and err[-1].startswith("ldmsim: error: "), err[-3:]
        assert str(folder) in err[-1] or "drive" in err[-1], err[-1]
        OUTCOMES["node search: clean rejection"] += 1
    else:
        assert code in (0, 1), (code, err[-3:])
        OUTCOMES[f"node search: {'ran' if code == 0 else 'every trial failed, said'}"] += 1
    shutil.rmtree(folder, ignore_errors=True)


@settings(max_examples=examples(40), **SETTINGS)
@given(
    st.sampled_from(["--trials", "--workers", "--worst"]),
    st.one_of(
        st.sampled_from(["0", "-1", "1", "2", "1e3", "x", "", "99999999"]), st.text(max_size=4)
    ),
)
def test_fuzzed_search_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, value: str
) -> None:
    folder = _with_base(tmp_path)
    f = folder / "search.toml"
    f.write_text(toml(SEARCH))
    if value.startswith("-"):
        value = " " + value  # as a shell user quotes it
    if option == "--trials" and value.strip().isdigit() and int(value) > 3:
        value = "3"  # a valid budget, kept small
    try:
        code = main(["search", str(f), "-o", str(folder / "out"), option, value, "--no-progress"])
    except SystemExit as stop:  # argparse's own exit: its line names the option
        assert stop.code == 2
        assert option in capsys.readouterr().err
        OUTCOMES["search options: clean rejection"] += 1
        shutil.rmtree(folder, ignore_errors=True)
        return
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        assert err[-1].startswith("ldmsim: error: ") and option in err[-1], err[-1]
        OUTCOMES["search options: clean rejection"] += 1
    else:
        assert code == 0, (code, err[-3:])
        OUTCOMES["search options: ran"] += 1
    shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(scope="module")
def search_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = _with_base(tmp_path_factory.mktemp("fuzz_search"), fresh=False)
    (folder / "search.toml").write_text(
        toml({**SEARCH, "search": {**SEARCH["search"], "trials": 3}})
    )
    assert main(["-q", "search", str(folder / "search.toml"), "-o", str(folder / "s")]) == 0
    return folder / "s"


SEARCH_EDITS = st.sampled_from(
    [
        "search.json:garbage", "search.json:list", "search.json:no_metric", "search.json:gone",
        "study.db:garbage", "study.db:empty", "study.db:gone", "runs:gone", "rows:garbage",
        "worst:gone", "bound:bad", "bound:other_metric", "none",
    ]
)  # fmt: skip


@settings(max_examples=examples(26), **SETTINGS)
@given(SEARCH_EDITS)
def test_mutated_search_folders(
    search_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], edit: str
) -> None:
    folder = tmp_path / os.urandom(3).hex()
    shutil.copytree(search_folder, folder)
    what, how = edit.split(":") if ":" in edit else (edit, "")
    argv = ["report", str(folder)]
    if what == "search.json":
        f = folder / "search.json"
        if how == "gone":
            f.unlink()
        else:
            f.write_text(
                {"garbage": "{not json", "list": "[1, 2]", "no_metric": '{"name": 1}'}[how]
            )
    elif what == "study.db":
        f = folder / "study.db"
        if how == "gone":
            f.unlink()
        else:
            f.write_bytes(b"" if how == "empty" else b"SQLite format 2\0" + os.urandom(200))
    elif what == "runs":
        shutil.rmtree(folder / "runs")
    elif what == "rows":
        for part in (folder / "runs").glob("*.parquet"):
            part.write_bytes(b"PAR1 cut")
    elif what == "worst":
        shutil.rmtree(folder / "worst", ignore_errors=True)
    elif what == "bound":
        argv += [
            "--bound",
            "min_border_distance_m >> 1" if how == "bad" else "max_lateral_accel_mps2 <= 3",
        ]
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        assert err[-1].startswith("ldmsim: error: ") and (
            str(folder) in err[-1] or "--bound" in err[-1]
        ), err[-1]
        OUTCOMES["search folder: clean rejection"] += 1
    else:
        assert code == 0, (code, err[-3:])
        assert (folder / "report" / "report.html").is_file()
        OUTCOMES["search folder: reported"] += 1
    shutil.rmtree(folder, ignore_errors=True)


# -- params files --------------------------------------------------------------------------

PARAMS = {
    "ldm": {
        "node_distances": [10.0, 39.0, 137.0],
        "curvature_unit": "1/m",
        "P": [[2751.0, -2949.0, 327.0], [-40.0, 460.0, -297.0], [-1177.0, 1340.0, -23.0]],
    }
}


@settings(max_examples=examples(160), **SETTINGS)
@given(mutated(PARAMS, [("ldm", "straight"), ("eldm",)]))
def test_mutated_params_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data: dict[str, Any]
) -> None:
    folder = tmp_path / os.urandom(4).hex()
    folder.mkdir()
    (folder / "params.toml").write_text(toml(data))
    sc = dict(SCENARIO, planner={"kind": "ldm", "params": "params.toml"})  # type: ignore[dict-item]
    f = folder / "s.toml"
    f.write_text(toml(sc))
    judge("params", ["run", str(f), "-o", str(folder / "run")], "params.toml", capsys)
    shutil.rmtree(folder, ignore_errors=True)


# -- drive files ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def drive_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("drives")
    assert main(["drivers", "generate", "--count", "1", "--map", str(S_CURVE_NET), "-o",
                 str(folder)]) == 0  # fmt: skip
    return next(folder.glob("*_forward.parquet"))


DRIVE_EDITS = st.sampled_from(
    ["nan", "scale1000", "degrees", "drop", "reverse_time", "hold", "shift_km", "string", "none"]
)


@settings(max_examples=examples(200), **SETTINGS)
@given(DRIVE_EDITS, st.sampled_from(["t", "x", "y", "speed", "yaw_rate", "lane_left",
       "lane_right", "lane_heading", "lane_curvature"]), st.integers(0, 2**31 - 1))  # fmt: skip
def test_mutated_drives(
    drive_file: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    edit: str,
    column: str,
    seed: int,
) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    rng = np.random.default_rng(seed)
    table = pq.read_table(drive_file)
    cols = {n: table.column(n).to_numpy(zero_copy_only=False).copy() for n in table.column_names}
    v = cols[column].astype(float)
    i = int(rng.integers(0, v.size))
    if edit == "nan":
        v[i] = np.nan
    elif edit == "scale1000":
        v *= 1000.0
    elif edit == "degrees" and column in ("x", "y"):
        cols["x"], cols["y"] = cols["x"] * 1e-5, cols["y"] * 1e-5
    elif edit == "reverse_time":
        cols["t"] = cols["t"][::-1].copy()
    elif edit == "hold":
        v[i:] = v[i]
    elif edit == "shift_km":
        v[i:] += 3000.0
    if edit not in ("degrees", "reverse_time"):
        cols[column] = v
    if edit == "drop":
        cols.pop(column)
    if edit == "string":
        cols[column] = np.array(["a"] * v.size)
    out = tmp_path / os.urandom(4).hex()
    out.mkdir()
    f = out / "drive.parquet"
    pq.write_table(pa.table(cols).replace_schema_metadata(table.schema.metadata), f)
    judge("drive", ["calibrate", str(f), "--map", str(S_CURVE_NET), "-o", str(out / "p.toml")],
          str(f), capsys)  # fmt: skip
    shutil.rmtree(out, ignore_errors=True)


# -- nets and map metadata -----------------------------------------------------------------

NET_EDITS = st.sampled_from(
    ["width0", "width-", "widthnan", "shapenan", "shapeinf", "dropedge", "meta_list",
     "meta_routes_str", "meta_bad_json", "truncate", "shape_back", "none"]
)  # fmt: skip


@settings(max_examples=examples(160), **SETTINGS)
@given(NET_EDITS, st.integers(0, 2**31 - 1))
def test_mutated_nets(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], edit: str, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    folder = tmp_path / os.urandom(4).hex()
    shutil.copytree(S_CURVE_NET.parent, folder)
    net, meta = folder / S_CURVE_NET.name, folder / "s_curve.map.json"
    text = net.read_text()
    widths = [m.start() for m in re.finditer(r'width="[\d.]+"', text)]
    shapes = [m.start() for m in re.finditer(r'shape="', text)]
    if edit.startswith("width") and widths:
        at = widths[int(rng.integers(0, len(widths)))]
        value = {"width0": "0", "width-": "-3.7", "widthnan": "nan"}[edit]
        text = text[:at] + re.sub(r'width="[\d.]+"', f'width="{value}"', text[at:], count=1)
    elif edit.startswith("shape") and shapes:
        at = shapes[int(rng.integers(0, len(shapes)))] + len('shape="')
        value = {"shapenan": "nan,nan ", "shapeinf": "inf,0 ", "shape_back": "0,0 1e5,1e5 "}[edit]
        text = text[:at] + value + text[at:]
    elif edit == "dropedge":
        text = re.sub(r'<edge id="-r1".*?</edge>', "", text, count=1, flags=re.S)
    elif edit == "truncate":
        text = text[: int(len(text) * rng.uniform(0.1, 0.9))]
    elif edit == "meta_list":
        meta.write_text("[1, 2]")
    elif edit == "meta_routes_str":
        m = json.loads(meta.read_text())
        m["routes"] = {"forward": "-r0", "backward": 3}
        meta.write_text(json.dumps(m))
    elif edit == "meta_bad_json":
        meta.write_text("{")
    net.write_text(text)
    sc = dict(SCENARIO, route={"map": str(net), "start": 800.0, "duration": 3.0})  # type: ignore[dict-item]
    f = folder / "s.toml"
    f.write_text(toml(sc))
    judge("net", ["run", str(f), "-o", str(folder / "run")], "s_curve", capsys)
    shutil.rmtree(folder, ignore_errors=True)


# -- recordings and their mapping files (drives import) -------------------------------------

HLB4AV_NAMES = {  # our column -> the authors' signal (scenarios/mappings/hlb4av.toml)
    "speed": "VelocityX",
    "yaw_rate": "YawRate",
    "lane_left": "LaneEdgePositionLeft",
    "lane_right": "LaneEdgePositionRight",
    "lane_curvature": "LaneCurvature",
    "lat": "LatPos_abs",
    "lon": "LongPos_abs",
}


@pytest.fixture(scope="module")
def recording(drive_file: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The synthetic drive as the authors' signals (CSV columns) and their mapping."""
    import tomllib

    import pyarrow.parquet as pq

    from tests.conftest import ROOT

    table = pq.read_table(drive_file)
    c = {n: table.column(n).to_numpy() for n in table.column_names}
    cols = {new: c[old] for old, new in HLB4AV_NAMES.items()}
    cols["GPS_time"] = (c["t"] + 1.7e9) * 1000.0
    cols["LaneOrientation"] = -c["lane_heading"]
    mapping = tomllib.loads((ROOT / "scenarios" / "mappings" / "hlb4av.toml").read_text())
    mapping["drive"]["format"] = "csv"
    return {"columns": cols, "mapping": mapping}


RECORDING_EDITS = st.sampled_from(
    ["nan", "scale1000", "drop", "reverse_time", "hold", "string", "truncate", "empty",
     "garbage", "lost_lane", "flip", "none"]
)  # fmt: skip


@settings(max_examples=examples(120), **SETTINGS)
@given(
    RECORDING_EDITS,
    st.sampled_from(["GPS_time", *HLB4AV_NAMES.values(), "LaneOrientation"]),
    st.integers(0, 2**31 - 1),
)
def test_mutated_recordings(
    recording: dict[str, Any],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    edit: str,
    column: str,
    seed: int,
) -> None:
    import pandas as pd

    rng = np.random.default_rng(seed)
    cols = {k: np.asarray(v, dtype=float).copy() for k, v in recording["columns"].items()}
    v = cols[column]
    i = int(rng.integers(0, v.size))
    if edit == "nan":
        v[i : i + int(rng.integers(1, 50))] = np.nan
    elif edit == "scale1000":
        v *= 1000.0
    elif edit == "reverse_time":
        cols["GPS_time"] = cols["GPS_time"][::-1].copy()
    elif edit == "hold":
        v[i:] = v[i]
    elif edit == "lost_lane":
        cols["LaneEdgePositionLeft"][i:] = 0.0
    elif edit == "flip":
        v *= -1.0
    out = tmp_path / os.urandom(4).hex()
    out.mkdir()
    f = out / "recording.csv"
    frame = pd.DataFrame(cols)
    if edit == "drop":
        frame = frame.drop(columns=[column])
    if edit == "string":
        frame[column] = frame[column].astype(str).where(frame.index != i, "n/a")
    text = frame.to_csv(index=False)
    if edit == "truncate":
        text = text[: int(len(text) * rng.uniform(0.0, 0.5))]
    elif edit == "empty":
        text = ""
    elif edit == "garbage":
        text = rng.bytes(int(rng.integers(1, 2000))).decode("latin-1")
    f.write_text(text, encoding="latin-1")
    mapping = _mapping_file(out, recording["mapping"])
    argv = ["drives", "import", str(f), "--mapping", str(mapping), "-o", str(out / "d.parquet")]
    if judge("recording", argv, "recording.csv", capsys) == 0:
        _assert_finite_drive(out / "d.parquet")
    shutil.rmtree(out, ignore_errors=True)


def _assert_finite_drive(path: Path) -> None:
    """An imported drive: every signal finite but the camera's where it lost the lane."""
    from sim.config import drive_file as drive_io

    c = drive_io.load_checked(path).columns
    for k in ("t", "speed", "yaw_rate"):
        assert np.all(np.isfinite(c[k])), k
    seen = c["lane_valid"] > 0.5
    for k in ("lane_left", "lane_right", "lane_heading", "lane_curvature"):
        assert np.all(np.isfinite(c[k][seen])), k


def _mapping_file(folder: Path, mapping: dict[str, Any]) -> Path:
    f = folder / "mapping.toml"
    f.write_text(toml(mapping))
    return f


@settings(max_examples=examples(120), **SETTINGS)
@given(st.data())
def test_mutated_mappings(
    recording: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str], data: Any
) -> None:
    import pandas as pd

    mapping = data.draw(mutated(recording["mapping"], [("drive", "rate"), ("drive", "x")]))
    out = tmp_path / os.urandom(4).hex()
    out.mkdir()
    f = out / "recording.csv"
    pd.DataFrame(recording["columns"]).to_csv(f, index=False)
    argv = ["drives", "import", str(f), "--mapping", str(_mapping_file(out, mapping))]
    if (
        judge(
            "mapping",
            [*argv, "-o", str(out / "d.parquet")],
            ("mapping.toml", "recording.csv"),
            capsys,
        )
        == 0
    ):
        _assert_finite_drive(out / "d.parquet")
    shutil.rmtree(out, ignore_errors=True)


# -- map folders: [map] keys, lanes that begin and end ---------------------------------------

MAP_TABLE = {
    "name": "fz",
    "lane_width": 3.5,
    "edge_length": 400.0,
    "curve_resolution": 2.0,
    "speed_limit": 90.0,
    "lanes_per_direction": 1,
    "lane_pattern": "2+1",
}
PATTERNS = st.one_of(
    st.sampled_from(["none", "2+1", "climbing", "drop", "2 + 1", "DROP", "", "zipper"]),
    st.text(max_size=6),
)


@pytest.fixture(scope="module")
def map_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from sim.mapbuild.build import generate
    from sim.mapbuild.recipe import Recipe

    folder = tmp_path_factory.mktemp("fuzz_map") / "fz"
    generate(folder, Recipe(seed=3, length=1600.0, lane_pattern="2+1"), "fz")
    return folder


@settings(max_examples=examples(30), **SETTINGS)
@given(st.data())
def test_mutated_map_tables(
    map_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], data: Any
) -> None:
    """``ldmsim map build`` of a map.toml with mutated [map] keys (the lane pattern among
    them): a net whose every route direction loads and never folds, or one line naming
    map.toml."""
    from sim.config.tomlio import dumps_toml
    from sim.world.road import Road

    table = data.draw(mutated({"map": MAP_TABLE}, [("map", "nonsense")]))
    if isinstance(table.get("map"), dict) and data.draw(st.booleans()):
        table["map"]["lane_pattern"] = data.draw(PATTERNS)
    folder = tmp_path / os.urandom(4).hex()
    shutil.copytree(map_folder, folder)
    try:
        text = dumps_toml(table)
    except Exception:  # a value TOML cannot hold: a user could not have written it either
        return
    (folder / "map.toml").write_text(text)
    if judge("map table", ["map", "build", str(folder)], ("map.toml", "netconvert"), capsys) == 0:
        net = next(folder.glob("*.net.xml"))
        for direction in ("forward", "backward"):
            road = Road.from_net(net, direction, cache=False)
            steps = np.stack([np.diff(road.x), np.diff(road.y)])
            assert (np.sum(steps[:, 1:] * steps[:, :-1], axis=0) > 0.0).all()
    shutil.rmtree(folder, ignore_errors=True)


@settings(max_examples=examples(16), **SETTINGS)
@given(PATTERNS, st.integers(-1, 5))
def test_generated_lane_patterns(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], pattern: str, lanes: int
) -> None:
    out = tmp_path / os.urandom(4).hex()
    argv = ["map", "generate", "--seed", "7", "--length", "1200", "--lanes", str(lanes),
            "--lane-pattern", pattern, "-o", str(out)]  # fmt: skip
    judge("map generate", argv, ("lane_pattern", "lanes_per_direction"), capsys)
    shutil.rmtree(out, ignore_errors=True)


@settings(max_examples=examples(10), **SETTINGS)
@given(st.sampled_from(["new", "an earlier road", "a map's folder", "a reference line only",
                        "someone's folder", "a file"]))  # fmt: skip
def test_generate_targets(tmp_path: Path, capsys: pytest.CaptureFixture[str], target: str) -> None:
    """``map generate -o`` into a new folder, an earlier generated road (made again), a
    map's own folder or its reference line (it wrote its recipe over theirs), someone's
    folder or a file: a road, or one line naming -o, and the map's files as they were."""
    from tests.conftest import ROOT

    out = tmp_path / os.urandom(3).hex()
    argv = ["-q", "map", "generate", "--seed", "7", "--length", "1200", "-o", str(out)]
    if target == "an earlier road":
        assert main(argv) == 0
    elif target == "a map's folder":
        shutil.copytree(ROOT / "maps" / "s_curve", out)
    elif target == "a reference line only":
        out.mkdir()
        shutil.copy(ROOT / "maps" / "s_curve" / "alignment.toml", out)
    elif target == "someone's folder":
        out.mkdir()
        (out / "notes.txt").write_text("keep me")
    elif target == "a file":
        out.write_text("keep me")
    before = {p: p.read_bytes() for p in ([out] if out.is_file() else out.glob("*")) if p.is_file()}
    code = judge(f"map generate -o {target}", argv, str(out), capsys)
    if target in ("a map's folder", "a reference line only", "a file"):
        assert code == 2
    if code == 2 or target == "someone's folder":
        assert all(p.read_bytes() == b for p, b in before.items() if p.name == "notes.txt"
                   or code == 2)  # fmt: skip
    shutil.rmtree(out, ignore_errors=True) if out.is_dir() else out.unlink(missing_ok=True)


# -- command-line values: --timeout, --junit, render's --every and -o -------------------------

TIMEOUTS = st.one_of(
    st.sampled_from(["0", "-1", "nan", "inf", "-inf", "1e-9", "1e400", "", " ", "3s"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=6),
)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    from tests.conftest import ROOT

    folder = tmp_path_factory.mktemp("fuzz_run")
    text = (ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml").read_text()
    text = text.replace("../../maps", str(ROOT / "maps"))
    scenario = folder / "s.toml"
    scenario.write_text(text.replace("[route]", "[route]\nstart = 1000.0\nduration = 4.0", 1))
    assert main(["run", str(scenario), "-o", str(folder / "run")]) == 0
    return scenario, folder / "run"


@settings(max_examples=examples(40), **SETTINGS)
@given(TIMEOUTS)
def test_fuzzed_timeouts(
    short_run: tuple[Path, Path], capsys: pytest.CaptureFixture[str], value: str
) -> None:
    if value.startswith("-"):
        value = " " + value  # argparse would read it as an option: as a shell user quotes it
    try:
        code = main(["check", str(short_run[0]), "--timeout", value])
    except SystemExit as stop:  # argparse's own exit: its line names the option
        assert stop.code == 2
        assert "--timeout" in capsys.readouterr().err
        OUTCOMES["--timeout: clean rejection"] += 1
        return
    assert code in (0, 1), code
    OUTCOMES["--timeout: ran"] += 1


@settings(max_examples=examples(40), **SETTINGS)
@given(
    st.one_of(st.integers(-10, 10), st.integers(10**5, 10**9)),
    st.sampled_from(["a.gif", "a.GIF", "a.png", "a", "dir", "sub/x.gif", ""]),
)
def test_fuzzed_render_options(
    short_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    every: int, name: str,
) -> None:  # fmt: skip
    out = tmp_path / os.urandom(3).hex()
    out.mkdir()
    if name == "dir":
        (out / "dir").mkdir()
    target = str(out / name) if name else str(out)
    argv = ["render", str(short_run[1]), "--every", str(every), "-o", target]
    if judge("render", argv, ("--every", "-o"), capsys) == 0:
        assert any(p.suffix.lower() == ".gif" for p in out.rglob("*"))
    shutil.rmtree(out, ignore_errors=True)


@settings(max_examples=examples(20), **SETTINGS)
@given(st.sampled_from(["", " ", "scenario", "folder", "new/j.xml", "j.xml", "run", "newdir/",
                        "notes.toml", "old.xml"]))  # fmt: skip
def test_fuzzed_junit_targets(
    short_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str], where: str
) -> None:
    """Where ``--junit`` may write: a new file or folder, an earlier report; never over a
    scenario or another file (``notes.toml`` is not a report)."""
    scenario = short_run[0]
    before = scenario.read_text()
    out = tmp_path / os.urandom(3).hex()
    out.mkdir()
    (out / "notes.toml").write_text("mine = 1\n")
    (out / "old.xml").write_text('<?xml version="1.0"?><testsuites name="x"></testsuites>')
    target = {
        "scenario": str(scenario), "folder": str(out), "run": str(short_run[1]),
    }.get(where, str(out / where) + ("/" if where.endswith("/") else "") if where.strip()
          else where)  # fmt: skip
    code = judge("--junit", ["check", str(scenario), "--junit", target], ("--junit",), capsys)
    assert scenario.read_text() == before  # never written over
    assert (out / "notes.toml").read_text() == "mine = 1\n"
    if code == 0 and where == "newdir/":
        assert (out / "newdir" / "ldmsim-check.xml").is_file()
    shutil.rmtree(out, ignore_errors=True)


# -- run folders read back by plot and render -----------------------------------------------

RUN_EDITS = st.sampled_from(
    [
        ("timeseries.parquet", "truncate"), ("timeseries.parquet", "empty"),
        ("timeseries.parquet", "dir"), ("timeseries.parquet", "drop_s"),
        ("timeseries.parquet", "no_rows"), ("timeseries.parquet", "text_column"),
        ("timeseries.parquet", "nan_x"), ("timeseries.parquet", "inf_s"),
        ("timeseries.parquet", "one_row"), ("scenario.json", "bad_direction"),
        ("metrics.json", "not_json"), ("metrics.json", "list"), ("metrics.json", "curves_str"),
        ("metrics.json", "curve_no_start"), ("metrics.json", "missing"),
        ("scenario.json", "not_json"), ("scenario.json", "no_route"),
        ("scenario.json", "no_vehicle"), ("scenario.json", "bad_route"),
        ("scenario.json", "width_str"), ("none", "none"),
    ]
)  # fmt: skip


def _edit_run(run: Path, file: str, how: str) -> None:
    import json as _json

    import pandas as pd

    f = run / file
    if file == "timeseries.parquet":
        frame = pd.read_parquet(f)
        if how == "truncate":
            f.write_bytes(f.read_bytes()[: len(f.read_bytes()) // 2])
        elif how == "empty":
            f.write_bytes(b"")
        elif how == "dir":
            f.unlink()
            f.mkdir()
        elif how == "drop_s":
            frame.drop(columns=["s"]).to_parquet(f)
        elif how == "no_rows":
            frame.iloc[:0].to_parquet(f)
        elif how == "text_column":
            frame.assign(v=frame["v"].astype(str)).to_parquet(f)
        elif how == "nan_x":
            frame.assign(x=np.nan).to_parquet(f)
        elif how == "inf_s":
            frame.assign(s=np.where(np.arange(len(frame)) == 7, np.inf, frame["s"])).to_parquet(f)
        elif how == "one_row":
            frame.iloc[:1].to_parquet(f)
    elif file != "none":
        data = _json.loads(f.read_text())
        edits = {
            "not_json": "{nope", "list": "[1, 2]", "missing": None,
            "curves_str": _json.dumps({**data, "curves": "all"}),
            "curve_no_start": _json.dumps({**data, "curves": [{"number": 1, "s_end": 5.0}]}),
            "no_route": _json.dumps({k: v for k, v in data.items() if k != "route"}),
            "no_vehicle": _json.dumps({k: v for k, v in data.items() if k != "vehicle"}),
            "bad_route": _json.dumps({**data, "route": {**data.get("route", {}), "start": "x"}}),
            "bad_direction": _json.dumps(
                {**data, "route": {**data.get("route", {}), "direction": "sideways"}}
            ),
            "width_str": _json.dumps({**data, "vehicle": {**data.get("vehicle", {}), "width": 0}}
                                     | {"vehicle": {"width": "w"}}),
        }  # fmt: skip
        text = edits[how]
        if text is None:
            f.unlink()
        else:
            f.write_text(text)


@settings(max_examples=examples(60), **SETTINGS)
@given(RUN_EDITS, st.sampled_from(["plot", "render"]), st.sampled_from([None, 2, 3, 99]))
def test_mutated_run_folders(
    short_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    edit: tuple[str, str], command: str, curve: int | None,
) -> None:  # fmt: skip
    """A broken run folder, drawn whole or on a curve: the run (1000-1100 m) drives into
    curve 2, not curve 3, and the road has no curve 99."""
    run = tmp_path / os.urandom(3).hex()
    shutil.copytree(short_run[1], run)
    _edit_run(run, *edit)
    gif = ["render", str(run), "-o", str(run / "a.gif")]
    argv = ["plot", str(run)] if command == "plot" else gif
    if curve is not None:
        argv += ["--curve", str(curve)]
    names = (edit[0], str(run)) if edit[0] != "none" else (str(run),)
    judge(f"run folder ({command})", argv, names, capsys)
    shutil.rmtree(run, ignore_errors=True)


@settings(max_examples=examples(24), **SETTINGS)
@given(st.sampled_from(["new", "a run", "a run and its scenario", "a run and notes",
                        "a run, the current folder", "notes", "a file"]),
       st.booleans())  # fmt: skip
def test_fuzzed_run_targets(
    short_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch, target: str, force: bool,
) -> None:  # fmt: skip
    """``run -o`` (with and without --force) into a new folder, a run folder (replaced
    whole), one that also holds the scenario being run (it replaced the scenario), the
    current folder, or someone's folder or file: a run, or one line naming -o, and the
    user's files as they were."""
    scenario, run = short_run
    base = tmp_path / os.urandom(3).hex()
    base.mkdir()
    out = base / ("t" if target != "a file" else "t.txt")
    src = scenario
    if target.startswith("a run"):
        shutil.copytree(run, out)
    if target == "a run and its scenario":
        src = out / "s.toml"
        shutil.copy(scenario, src)
    if target in ("a run and notes", "notes"):
        out.mkdir(exist_ok=True)
        (out / "notes.txt").write_text("keep me")
    if target == "a file":
        out.write_text("keep me")
    if target == "a run, the current folder":
        monkeypatch.chdir(out)
    mine = {p: p.read_bytes() for p in [src, *out.rglob("*.txt")] if p.is_file()}
    code = main(["-q", "run", str(src), "-o", str(out), *(["--force"] if force else [])])
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        assert len(err) == 1 and err[0].startswith("ldmsim: error: ") and str(out) in err[0], err
        assert all(p.read_bytes() == b for p, b in mine.items())
        OUTCOMES[f"run -o {target}: refused"] += 1
    else:
        assert code == 0 and target in ("new", "a run", "a run and notes"), (target, code, err)
        assert target == "new" or force
        assert sorted(p.name for p in out.iterdir()) == sorted(RUN_FILES)
        OUTCOMES[f"run -o {target}: written"] += 1
    monkeypatch.chdir(tmp_path)
    shutil.rmtree(base, ignore_errors=True)


@pytest.fixture(scope="module")
def one_drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("fuzz_drive")
    assert main(["-q", "drivers", "generate", "--count", "1", "--seed", "0", "-o",
                 str(folder)]) == 0  # fmt: skip
    return folder / "driver01_forward.parquet"


@settings(max_examples=examples(24), **SETTINGS)
@given(st.sampled_from(["calibrate", "map show"]),
       st.sampled_from(["new", "the input", "the map", "someone's file", "a folder",
                        "an earlier output", "another kind"]))  # fmt: skip
def test_fuzzed_single_file_outputs(
    one_drive: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str,
    target: str,
) -> None:  # fmt: skip
    """``calibrate -o`` and ``map show -o`` at a new name, the command's own input, the map,
    someone's file, a folder, an earlier output of theirs or a file of another kind
    (``calibrate -o d.parquet`` wrote the parameters over the drive, ``map show -o
    x.xml`` was an internal error): an output, or one line naming -o, and the user's files
    as they were."""
    base = tmp_path / os.urandom(3).hex()
    base.mkdir()
    drive = base / "d.parquet"
    shutil.copy(one_drive, drive)
    net = base / "s_curve.net.xml"
    shutil.copy(S_CURVE_NET, net)
    name = "p.toml" if command == "calibrate" else "m.png"
    out = {"the input": drive if command == "calibrate" else net, "the map": net,
           "a folder": base, "another kind": base / "m.xml"}.get(target, base / name)  # fmt: skip
    if target == "someone's file":
        out.write_text("someone's notes")
    if target == "an earlier output":
        first = ["-q", "calibrate", str(drive), "-o", str(out)] if command == "calibrate" else [
            "map", "show", str(net), "-o", str(out)]  # fmt: skip
        assert main(first) == 0
        capsys.readouterr()
    kept = {p: p.read_bytes() for p in base.iterdir() if p.is_file() and p != out}
    if target in ("the input", "the map", "someone's file"):
        kept[out] = out.read_bytes()
    argv = (["-q", "calibrate", str(drive), "-o", str(out)] if command == "calibrate"
            else ["map", "show", str(net), "-o", str(out)])  # fmt: skip
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert all(p.read_bytes() == b for p, b in kept.items()), (command, target)
    if code == 2:
        assert len(err) == 1 and err[0].startswith("ldmsim: error: "), err
        OUTCOMES[f"{command} -o {target}: refused"] += 1
    else:
        assert code == 0, (command, target, code, err[-3:])
        assert target in ("new", "an earlier output") or (
            command == "calibrate" and target == "another kind"  # a new file
        ), (command, target)
        OUTCOMES[f"{command} -o {target}: written"] += 1
    shutil.rmtree(base, ignore_errors=True)


# -- OpenDRIVE and OSM files through map import ----------------------------------------------

XODR_ATTRS = ("s", "x", "y", "hdg", "length", "a", "b", "sOffset", "id", "curvature")
ATTR_VALUES = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "1e10", "-1", "0", "", "x", "1e308", "3.5"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    # lane widths around zero (a survey's rounding: within 1 cm of it is zero)
    st.sampled_from(["-0.0018", "-0.0099", "-0.0101", "0.0099", "-1e-7"]),
)
OSM_EDITS = st.sampled_from(
    ["lat_nan", "lon_big", "lanes_text", "lanes_0", "no_highway", "dup_node", "dangling_ref",
     "swap_latlon", "truncate", "none"]
)  # fmt: skip
OSM_ROAD = OSM  # the two-lane OSM way of tests/sim/world/test_netroute.py


def _imported_road_is_sane(net: Path) -> None:
    from sim.config.errors import RoadError
    from sim.world.road import Road

    try:
        road = Road.from_net(net, cache=False)
    except RoadError:
        return  # a net that is not one road: the import said so
    steps = np.stack([np.diff(road.x), np.diff(road.y)])
    assert (np.sum(steps[:, 1:] * steps[:, :-1], axis=0) > 0.0).all()
    assert np.isfinite(road.curvature).all() and (road.halves > 0.0).all()


@settings(max_examples=examples(60), **SETTINGS)
@given(st.sampled_from(XODR_ATTRS), ATTR_VALUES, st.integers(0, 2**31 - 1))
def test_mutated_opendrive_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], attr: str, value: str, seed: int
) -> None:
    """One attribute of the S-curve's OpenDRIVE set to a hostile value: a net whose road
    is finite and never folds, or one line naming the file (never netconvert's silence)."""
    rng = np.random.default_rng(seed)
    text = S_CURVE_NET.with_name("s_curve.xodr").read_text()
    hits = [m for m in re.finditer(rf' {attr}="[^"]*"', text)]
    if hits:
        m = hits[int(rng.integers(0, len(hits)))]
        text = text[: m.start()] + f' {attr}="{value}"' + text[m.end() :]
    folder = tmp_path / os.urandom(4).hex()
    folder.mkdir()
    src = folder / "road.xodr"
    src.write_text(text)
    argv = ["map", "import", str(src), "-o", str(folder / "m")]
    if judge("opendrive", argv, str(src), capsys) == 0:
        _imported_road_is_sane(folder / "m" / "road.net.xml")
    shutil.rmtree(folder, ignore_errors=True)


@settings(max_examples=examples(30), **SETTINGS)
@given(OSM_EDITS, st.sampled_from(["new", "someone's net", "someone's net, --force"]))
def test_mutated_osm_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], edit: str, there: str
) -> None:
    """A broken OSM file imported into a new folder or one that holds a net of its name
    (replaced only with --force, and only by a whole net): a net, or one line."""
    text = OSM_ROAD
    text = {
        "lat_nan": text.replace('lat="47.0030"', 'lat="nan"'),
        "lon_big": text.replace('lon="18.6050"', 'lon="1800.0"'),
        "lanes_text": text.replace('v="2"', 'v="two"'),
        "lanes_0": text.replace('v="2"', 'v="0"'),
        "no_highway": text.replace('<tag k="highway" v="secondary"/>', ""),
        "dup_node": text.replace('<node id="2"', '<node id="1"'),
        "dangling_ref": text.replace('<nd ref="3"/>', '<nd ref="99"/>'),
        "swap_latlon": re.sub(r'lat="([\d.]+)" lon="([\d.]+)"', r'lat="\2" lon="\1"', text),
        "truncate": text[: len(text) // 2],
        "none": text,
    }[edit]
    folder = tmp_path / os.urandom(4).hex()
    folder.mkdir()
    src = folder / "road.osm"
    src.write_text(text)
    net = folder / "m" / "road.net.xml"
    if there != "new":
        net.parent.mkdir()
        net.write_text("someone's net")
    argv = ["map", "import", str(src), "-o", str(folder / "m")]
    argv += ["--force"] if there.endswith("--force") else []
    if judge("osm", argv, (str(src), str(folder / "m")), capsys) == 0:
        _imported_road_is_sane(net)
    elif there != "new":
        assert net.read_text() == "someone's net"  # refused, or the conversion failed
    assert there == "new" or there.endswith("--force") or net.read_text() == "someone's net"
    shutil.rmtree(folder, ignore_errors=True)


# -- CommonRoad files through map import, and exports of scenarios and runs ---------------


@pytest.fixture(scope="module")
def commonroad_file(tmp_path_factory: pytest.TempPathFactory) -> str:
    """A CommonRoad scenario (commonroad-io's writer): a curved lane of 4 lanelets with an
    oncoming neighbour and a planning problem."""
    from tests.sim.ecosystem.test_commonroad import centre_line, write_commonroad

    path = tmp_path_factory.mktemp("fuzz_cr") / "cr.xml"
    centre = centre_line([(80.0, 0.0), (150.0, 1 / 200.0), (80.0, 0.0)])
    write_commonroad(path, centre, "oncoming", per_lanelet=80)
    return path.read_text()


CR_TEXT = st.one_of(
    st.sampled_from(["nan", "inf", "-1e12", "1e300", "", "x", "0", "-5", "3.5", "99999"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(2**40), 2**40).map(str),
)
CR_TAGS = ("x", "y", "velocity", "orientation", "intervalEnd", "exact")
CR_ATTRS = ("ref", "id", "drivingDir", "timeStepSize")
CR_DROPS = ("point", "leftBound", "rightBound", "successor", "predecessor", "adjacentLeft",
            "planningProblem", "initialState", "goalState", "position", "lanelet")  # fmt: skip


@settings(max_examples=examples(120), **SETTINGS)
@given(
    st.sampled_from(["text", "attr", "drop", "truncate", "lanelets"]),
    st.sampled_from(CR_TAGS + CR_ATTRS + CR_DROPS),
    CR_TEXT,
    st.integers(0, 2**31 - 1),
    st.lists(st.integers(-3, 600), min_size=1, max_size=5),
)
def test_mutated_commonroad_files(
    commonroad_file: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    how: str, name: str, value: str, seed: int, ids: list[int],
) -> None:  # fmt: skip
    """One element's text, one attribute or one element of a CommonRoad file made hostile
    (or the route named with odd ``--lanelets``): an imported road that is finite and
    never folds with a scenario that loads, or one line naming the file."""
    rng = np.random.default_rng(seed)
    text = commonroad_file
    if how == "text" and name in CR_TAGS:
        hits = list(re.finditer(rf"<{name}>[^<]*</{name}>", text))
        if hits:
            m = hits[int(rng.integers(0, len(hits)))]
            text = text[: m.start()] + f"<{name}>{value}</{name}>" + text[m.end() :]
    elif how == "attr" and name in CR_ATTRS:
        hits = list(re.finditer(rf' {name}="[^"]*"', text))
        if hits:
            m = hits[int(rng.integers(0, len(hits)))]
            text = text[: m.start()] + f' {name}="{value}"' + text[m.end() :]
    elif how == "drop" and name in CR_DROPS:
        hits = list(re.finditer(rf"<{name}[ >/].*?(</{name}>|/>)", text, re.S))
        if hits:
            m = hits[int(rng.integers(0, len(hits)))]
            text = text[: m.start()] + text[m.end() :]
    elif how == "truncate":
        text = text[: int(rng.integers(0, len(text)))]
    folder = tmp_path / os.urandom(4).hex()
    folder.mkdir()
    src = folder / "scenario.xml"
    src.write_text(text)
    argv = ["map", "import", str(src), "-o", str(folder / "m")]
    if how == "lanelets":
        argv += ["--lanelets", ",".join(map(str, ids))]
    if judge("commonroad", argv, str(src), capsys) == 0:
        _imported_road_is_sane(folder / "m" / "scenario.net.xml")
        from sim.config.scenario import load

        load(folder / "m" / "scenario.toml")
    else:
        assert not (folder / "m").exists()  # nothing half-written
    shutil.rmtree(folder, ignore_errors=True)


@settings(max_examples=examples(40), **SETTINGS)
@given(
    RUN_EDITS,
    st.sampled_from(["commonroad", "openscenario"]),
    st.sampled_from(["run", "scenario", "missing", "not_toml", "folder_output", "exists"]),
    st.sampled_from([[], ["--force"], ["--lanes", "ego"], ["--lanes", "all"]]),
)
def test_fuzzed_exports(
    short_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    edit: tuple[str, str], fmt: str, source: str, options: list[str],
) -> None:  # fmt: skip
    """``ldmsim export`` of broken run folders, scenarios that are not, outputs that exist
    or are folders, and odd options: a valid file (exit 0) or one line naming the input."""
    folder = tmp_path / os.urandom(3).hex()
    folder.mkdir()
    run = folder / "run"
    shutil.copytree(short_run[1], run)
    out = folder / ("x.xml" if fmt == "commonroad" else "x")
    names: tuple[str, ...] = (str(run), edit[0])
    if source == "run":
        _edit_run(run, *edit)
        src = str(run)
    elif source == "scenario":
        src = str(short_run[0])
        names = (src,)
    elif source == "missing":
        src = str(folder / "nope.toml")
        names = (src,)
    elif source == "not_toml":
        (folder / "bad.toml").write_text("[route\nmap = ")
        src, names = str(folder / "bad.toml"), (str(folder / "bad.toml"),)
    elif source == "folder_output":
        src = str(run)
        if fmt == "commonroad":
            out.mkdir()
    else:
        src = str(run)
        out.mkdir() if fmt == "openscenario" else out.write_text("old")
    if options[:1] == ["--lanes"] and fmt == "openscenario":
        options = []
    argv = ["export", fmt, src, "-o", str(out), *options]
    try:
        code = main(argv)
    except SystemExit as stop:  # argparse's own exit: its line names the option
        assert stop.code == 2 and "--lanes" in capsys.readouterr().err
        OUTCOMES[f"export ({fmt}): clean rejection"] += 1
        shutil.rmtree(folder, ignore_errors=True)
        return
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        last = err[-1] if err else ""
        names = (*names, str(out))
        assert last.startswith("ldmsim: error: ") and any(n in last for n in names), (names, err)
        OUTCOMES[f"export ({fmt}): clean rejection"] += 1
    else:
        assert code == 0, (code, err[-3:])
        OUTCOMES[f"export ({fmt}): ran"] += 1
        if fmt == "commonroad":
            from sim.ecosystem.commonroad import commonroad_xsd, schema_errors

            assert schema_errors(out, commonroad_xsd()) == []
        else:
            (xosc,) = out.glob("*.xosc")
            from sim.ecosystem.commonroad import schema_errors
            from sim.ecosystem.openscenario import schema_path

            assert schema_errors(xosc, schema_path()) == []
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]  # no stage left
    shutil.rmtree(folder, ignore_errors=True)


# -- the files every reader validates through sim.config.validate ------------------------------


def _file_kinds() -> dict[str, tuple[dict[str, Any], Any]]:
    """kind -> (a valid table of it, what reads its file): the readers that had no command
    of their own in this suite (an alignment, a suite, a drivers.toml) or whose tables
    the validator now checks first."""
    import tomllib

    from sim.config import params_file
    from sim.mapbuild.generate import read_suite
    from sim.study.drivers import read_population
    from sim.world import alignment

    data = Path(__file__).resolve().parent / "sim" / "config" / "files"
    root = Path(__file__).resolve().parents[1]
    return {
        "alignment.toml": (
            tomllib.loads((root / "maps" / "s_curve" / "alignment.toml").read_text()),
            alignment.load,
        ),
        "suite.toml": (
            {"road": [{"name": "a", "seed": 1}, {"name": "b", "seed": 2, "length": 900.0}]},
            read_suite,
        ),
        "drivers.toml": (
            tomllib.loads((data / "drivers.toml").read_text()),
            lambda p: read_population(p.parent),
        ),
        "params.toml": (
            tomllib.loads((data / "params.toml").read_text()),
            lambda p: params_file.load(p, "ldm"),
        ),
    }


def _list_leaves(d: Any) -> dict[str, Any]:
    """``d`` with its lists of tables as tables keyed by index (for :func:`mutated`)."""
    if isinstance(d, list) and d and all(isinstance(x, dict) for x in d):
        return {str(i): _list_leaves(x) for i, x in enumerate(d)}
    if isinstance(d, dict):
        return {k: _list_leaves(v) for k, v in d.items()}
    return d


def _back(d: Any) -> Any:
    if isinstance(d, dict) and d and all(k.isdigit() for k in d):
        return [_back(d[k]) for k in sorted(d, key=int)]
    if isinstance(d, dict):
        return {k: _back(v) for k, v in d.items()}
    return d


@settings(max_examples=examples(160), **SETTINGS)
@given(st.sampled_from(["alignment.toml", "suite.toml", "drivers.toml", "params.toml"]), st.data())
def test_mutated_validated_files(tmp_path: Path, kind: str, data: Any) -> None:
    """An alignment, a suite, a drivers.toml and a parameter file with one to three keys
    set to odd values, deleted or added: read, or a UserError whose every line names the
    file (``sim.config.validate``'s translator and the readers' own checks)."""
    import tomli_w

    from sim.config.errors import UserError

    base, reader = _file_kinds()[kind]
    table = _back(data.draw(mutated(_list_leaves(base), [("nonsense",), ("0", "nonsense")])))
    folder = tmp_path / os.urandom(4).hex()
    folder.mkdir()
    f = folder / kind
    try:
        f.write_text(tomli_w.dumps(table))
    except Exception:  # a value TOML cannot hold: a user could not have written it either
        return
    try:
        reader(f)
    except UserError as exc:
        lines = str(exc).splitlines()
        assert lines and all(line.startswith(str(f)) for line in lines), lines
        OUTCOMES[f"{kind}: clean rejection"] += 1
    else:
        OUTCOMES[f"{kind}: read"] += 1
    shutil.rmtree(folder, ignore_errors=True)


@settings(max_examples=examples(40), **SETTINGS)
@given(
    st.floats(20.0, 400.0),  # [m] the route's length
    st.floats(0.0, 0.9),  # the start, as a share of it
    st.floats(-2.5, 2.5),  # [m] the start off the lane's centre
    st.floats(-0.5, 0.5),  # [rad] its heading off the lane's
    st.one_of(st.none(), st.floats(0.0, 1.2)),  # the goal, a share past the start (None: end)
    st.sampled_from(["0", "1", "2", "15", "2000"]),  # the goal's last time step
    st.sampled_from(["2020a", "2018b", "2018a", "2017a", ""]),  # the format version declared
    st.floats(1.0, 30.0),  # [m/s] the initial velocity
    st.one_of(st.none(), st.floats(1.0, 40.0)),  # [m] a 90 deg turn's radius (None: straight)
)
def test_generated_commonroad_problems_import_to_scenarios_that_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], length: float, start: float,
    across: float, turn: float, goal: float | None, last: str, version: str, speed: float,
    radius: float | None,
) -> None:  # fmt: skip
    """Routes shorter than the view range, starts off the lane and turned, goals near the
    start, short goal times, every format version and turns down to R = 1 m (bounds that
    cross): the import exits 0 with a scenario that runs as written and its notes in the
    folder, or one line naming the file; what it imports exports to lanelets whose
    outlines are simple polygons."""
    from sim.config.scenario import load
    from sim.ecosystem.commonroad.to_sumo import NOTES
    from sim.run.runner import run_scenario
    from tests.sim.ecosystem.test_commonroad import centre_line, write_commonroad

    folder = tmp_path / os.urandom(4).hex()
    folder.mkdir()
    src = folder / "scenario.xml"
    at = start * length
    goal_at = None if goal is None else min(at + goal * (length - at), length - 0.5)
    pieces = [(length, 0.0)]
    if radius is not None:  # the turn in the route's middle
        pieces = [(0.5 * length, 0.0), (0.5 * math.pi * radius, 1.0 / radius), (0.5 * length, 0.0)]
    write_commonroad(
        src, centre_line(pieces), per_lanelet=60, start=at, goal=goal_at, speed=speed,
        across=across,
    )  # fmt: skip
    text = src.read_text()
    text = re.sub(r'commonRoadVersion="[^"]*"', f'commonRoadVersion="{version}"', text)
    text = re.sub(r"<intervalEnd>2000</intervalEnd>", f"<intervalEnd>{last}</intervalEnd>", text)
    text = re.sub(
        r"(<orientation>\s*<exact>)([^<]*)(</exact>)",
        lambda m: f"{m[1]}{float(m[2]) + turn!r}{m[3]}", text, count=1,
    )  # fmt: skip
    src.write_text(text)
    out = folder / "m"
    argv = ["map", "import", str(src), "-o", str(out)]
    if judge("commonroad problem", argv, str(src), capsys) == 0:
        assert (out / NOTES).is_file()
        run_scenario(load(out / "scenario.toml"))  # as written: no refusal
        from sim.ecosystem.commonroad import export_commonroad
        from sim.ecosystem.commonroad.lanelets import crossing
        from tests.sim.ecosystem.test_commonroad import _read

        back = folder / "back.xml"
        export_commonroad(out / "scenario.toml", back)  # checked against the schema inside
        scenario, _ = _read(back)
        for lanelet in scenario.lanelet_network.lanelets:
            assert crossing(lanelet.left_vertices, lanelet.right_vertices) == ""
    else:
        assert not out.exists()
    shutil.rmtree(folder, ignore_errors=True)


MISBEHAVING = st.sampled_from(
    [("planner", "Exits", h) for h in ("exit0", "exit3", "keyboard", "generator", "chdir",
                                        "os_exit0")]
    + [("planner", "Bad", h) for h in ("nan", "short", "ints", "complex", "lengths",
                                        "repeated", "huge", "text")]
    + [("vehicle", "ReadsBad", h) for h in ("nan", "huge", "text")]
)  # fmt: skip


@settings(max_examples=examples(40), **SETTINGS)
@given(MISBEHAVING, st.sampled_from(["run", "check"]))
def test_misbehaving_plugins_are_their_own_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: tuple[str, str, str], cmd: str
) -> None:
    """Plugins that exit (sys.exit, os._exit), raise BaseExceptions, change the working
    folder, return paths ldmsim cannot follow or read-outs no car has: `run` exits 4 naming
    the plugin and writes nothing, `check` exits 1 with its JUnit file; the working folder
    stays where it was."""
    from tests.sim.run.test_plugins import CASES

    role, name, how = case
    table = dict(PLUGIN_SCENARIO)
    table = json.loads(json.dumps(table))
    table["planner"] = {"kind": "python", "entry": f"{CASES}:Midlane", "options": {}}
    table["vehicle"] = {"model": "kinematic"}
    if role == "planner":
        table["planner"] = {"kind": "python", "entry": f"{CASES}:{name}", "options": {"how": how}}
    else:
        table["vehicle"] = {"model": "python", "entry": f"{CASES}:{name}", "options": {"how": how}}
    folder = tmp_path / os.urandom(4).hex()
    folder.mkdir()
    f = folder / "s.toml"
    f.write_text(toml(table))
    cwd = os.getcwd()
    if cmd == "run":
        code = main(["run", str(f), "-o", str(folder / "out"), "--timeout", "30"])
        assert code == 4, (code, capsys.readouterr().err[-400:])
        assert not (folder / "out").exists()
    else:
        code = main(["check", str(f), "--junit", str(folder / "j.xml")])
        assert code == 1 and (folder / "j.xml").is_file()
    assert os.getcwd() == cwd
    err = capsys.readouterr().err
    assert f"{CASES}:{name}" in err and "internal error" not in err
    OUTCOMES[f"misbehaving plugin ({cmd}): the plugin's error"] += 1
    shutil.rmtree(folder, ignore_errors=True)


@settings(max_examples=examples(400), **SETTINGS)
@given(st.one_of(
    st.text(max_size=30),
    st.lists(st.sampled_from(["ldm", "not", "and", "or", "(", ")", "midlane", "x", "()", "'"]),
             max_size=8).map(" ".join),
))  # fmt: skip
def test_fuzzed_check_k_expressions(expr: str) -> None:
    """``check -k EXPR``: a selection, or one UserError naming -k, never anything else."""
    from sim.batch.check import selects
    from sim.config.errors import UserError

    try:
        assert selects(expr, ("s_curve_ldm_pure_pursuit", "smoke")) in (True, False)
        OUTCOMES["check -k: selected or not"] += 1
    except UserError as exc:
        assert str(exc).startswith("-k ")
        OUTCOMES["check -k: clean rejection"] += 1


# -- SBFT competition tests ------------------------------------------------------------

SBFT_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**12, 10**12),
    st.text(max_size=3), st.none(), st.booleans(),
)  # fmt: skip
SBFT_POINTS = st.one_of(
    st.lists(st.tuples(st.floats(0, 200), st.floats(0, 200)), max_size=12),
    st.lists(st.lists(SBFT_VALUES, max_size=4), max_size=8),
    SBFT_VALUES,
    st.dictionaries(st.text(max_size=2), SBFT_VALUES, max_size=2),
)


@settings(max_examples=examples(200), **SETTINGS)
@given(SBFT_POINTS, st.sampled_from([200.0, 50.0, 1000.0]))
def test_sbft_road_points(points: Any, map_size: float) -> None:
    """Whatever a generator passes as road points is a valid or an INVALID test with a
    message, never an exception."""
    from sim.ecosystem.sbft import road as sbft_road
    from sim.ecosystem.sbft.tests import RoadTestFactory

    test = RoadTestFactory.create_road_test(points)
    json.loads(test.to_json())
    checked = sbft_road.check(points, map_size)
    if checked.valid:
        OUTCOMES["sbft road points: valid"] += 1
        assert checked.nodes.shape[0] >= 21 and np.all(np.isfinite(checked.nodes))
    else:
        OUTCOMES["sbft road points: invalid"] += 1
        assert checked.message


@settings(max_examples=examples(40), **SETTINGS)
@given(
    st.sampled_from(["--time-budget", "--test-budget"]),
    st.one_of(st.sampled_from(["0", "-1", "nan", "inf", "1e12", "x", "2"]), st.just("1")),
    st.sampled_from(["--map-size", "--oob-tolerance", "--speed-limit", "--seed"]),
    st.sampled_from(["0", "-5", "nan", "1.5", "301", "200", "x", "1e308"]),
)
def test_sbft_generate_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], budget: str, amount: str, key: str,
    value: str,
) -> None:  # fmt: skip
    here = Path(__file__).resolve().parent / "sim" / "ecosystem" / "sbft_generators"
    out = tmp_path / os.urandom(4).hex()
    try:
        code = main(["-q", "sbft", "generate", "--module-path", str(here), "--module-name",
                     "misbehaving", "--class-name", "Arcs", budget, amount, key, value,
                     "-o", str(out)])  # fmt: skip
    except SystemExit as exc:  # argparse's own refusal of a value that is not a number
        code = int(exc.code or 0)
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        assert err and err[-1].startswith(("ldmsim: error:", "ldmsim sbft generate: error:")), err
        OUTCOMES["sbft options: clean rejection"] += 1
    else:
        assert code == 0, (code, err[-3:])
        assert (out / "generation_stats.csv").is_file()
        OUTCOMES["sbft options: ran"] += 1
    shutil.rmtree(out, ignore_errors=True)


@settings(max_examples=examples(60), **SETTINGS)
@given(
    st.one_of(
        SBFT_POINTS.map(lambda p: {"road_points": p}),
        SBFT_POINTS,
        st.dictionaries(st.text(max_size=4), SBFT_VALUES, max_size=3),
        st.binary(max_size=20),
    ),
    st.sampled_from(["run", "import"]),
)
def test_sbft_test_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: Any, command: str
) -> None:
    """A test file as someone else wrote it, replayed or imported: an outcome (INVALID
    included) or one line naming the file, never a traceback."""
    folder = tmp_path / os.urandom(4).hex()
    folder.mkdir()
    f = folder / "t.json"
    if isinstance(content, bytes):
        f.write_bytes(content)
    else:
        f.write_text(json.dumps(content, default=str))
    out = folder / ("r.json" if command == "run" else "imp")
    code = main(["-q", "sbft", command, str(f), "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        assert err and err[-1].startswith("ldmsim: error: ") and str(f) in err[-1], err
        OUTCOMES[f"sbft {command}: clean rejection"] += 1
    else:
        assert code == 0, (code, err[-3:])
        if command == "run":
            outcome = json.loads(out.read_text())["test_outcome"]
            assert outcome in ("PASS", "FAIL", "ERROR", "INVALID")
        OUTCOMES[f"sbft {command}: ran"] += 1
    shutil.rmtree(folder, ignore_errors=True)


# -- requirements (signal temporal logic) --------------------------------------------------

STL_TOKENS = st.sampled_from([
    "always", "eventually", "historically", "once", "until", "since", "not", "and", "or",
    "implies", "->", "abs", "(", ")", "[", "]", ":", "0", "0.5", "-1", "1e3", "2.25", "nan",
    "border_distance", "speed", "lateral_accel", "t", "curvature", "x", "<", "<=", ">", ">=",
    "==", "+", "-", "*", " ", "≥", "'", "__import__", "inf", ";",
])  # fmt: skip


STL_BOUND = st.one_of(
    st.just(""),
    st.builds(lambda a, b: f"[{a:g}:{b:g}]", st.floats(0, 5, allow_nan=False),
              st.floats(0, 5, allow_nan=False)),
    st.builds(lambda a, k: f"[{a * 0.05:g}:{(a + k) * 0.05:g}]", st.integers(0, 60),
              st.integers(0, 60)),
)  # fmt: skip
STL_ATOM = st.builds(
    lambda e, op, c: f"{e} {op} {c}",
    st.sampled_from(["border_distance", "abs(lateral_accel)", "speed - 20", "2 * curvature",
                     "steer_rate * t", "grip", "tracking_error + lateral_offset", "nope"]),
    st.sampled_from(["<", "<=", ">", ">=", "=="]),
    st.sampled_from(["0", "0.2", "-1.5", "3", "1e-3"]),
)  # fmt: skip
STL_STRUCTURED = st.recursive(
    STL_ATOM,
    lambda kids: st.one_of(
        st.builds(lambda op, b, f: f"{op}{b} ({f})", st.sampled_from(
            ["always", "eventually", "historically", "once"]), STL_BOUND, kids),
        st.builds(lambda f: f"not ({f})", kids),
        st.builds(lambda f, op, b, g: f"({f}) {op}{b if op in ('until', 'since') else ''} ({g})",
                  kids, st.sampled_from(["and", "or", "->", "implies", "until", "since"]),
                  STL_BOUND, kids),
    ),
    max_leaves=6,
)  # fmt: skip


@settings(max_examples=examples(400), **SETTINGS)
@given(
    st.one_of(st.lists(STL_TOKENS, max_size=30).map(" ".join), STL_STRUCTURED),
    st.sampled_from([0.05, 0.1, 0.02]),
)
def test_requirement_formulas(text: str, dt: float) -> None:
    """A formula from the language's tokens in any order: a formula whose signals and
    bounds are checked, or one FormulaError line; evaluated, one finite-or-infinite value
    per sample, never NaN from a finite trace."""
    from sim.config.catalog import SIGNALS
    from sim.config.stl import FormulaError, check
    from sim.run.requirements import robustness

    try:
        f = check("r", text, dt, SIGNALS)
    except FormulaError as exc:
        assert "\n" not in str(exc) and str(exc)
        OUTCOMES["requirement formula: refused"] += 1
        return
    n = 17
    rng = np.random.default_rng(len(text))
    sig = {name: rng.normal(size=n) for name in SIGNALS}
    values = robustness(f, sig, dt, n)
    assert values.shape == (n,) and not np.any(np.isnan(values))
    OUTCOMES["requirement formula: evaluated"] += 1


@settings(max_examples=examples(60), **SETTINGS)
@given(
    st.dictionaries(st.text(min_size=0, max_size=8), st.one_of(st.text(max_size=60), SCALARS),
                    max_size=3),
)  # fmt: skip
def test_requirements_tables(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], table: Any
) -> None:
    """A [requirements] table of any names and values: the scenario runs with them, or it
    is one line naming the file (and the requirement), exit 2."""
    sc = dict(SCENARIO, requirements=table)
    f = tmp_path / os.urandom(4).hex() / "s.toml"
    f.parent.mkdir()
    try:
        f.write_text(toml(sc))
    except Exception:  # a name or value TOML cannot write: not a file anyone has
        return
    judge("requirements", ["run", str(f), "-o", str(f.parent / "run")], str(f), capsys)
    shutil.rmtree(f.parent, ignore_errors=True)


# -- --set KEY=VALUE and show ------------------------------------------------------------

SET_KEYS = st.sampled_from([
    "speed.value", "speed", "planner.P.0.1", "planner.P.9.0", "planner.kind", "route.stop",
    "sensor.latency_steps", "nope.key", "expect.min_border_distance_m", "requirements.r",
    "vehicle.wheelbase", "dt", "name", "planner.node_distances", "a..b", "", "controller.x",
])  # fmt: skip
SET_VALUES = st.sampled_from([
    "22.5", "-1", "0", "1e9", "nan", "inf", "true", '"g2"', "g2", "[10, 39, 137]", "[]", "{}",
    '"always (speed >= 0)"', '">= 0.1"', "'x'", "", "= 3", "1979-05-27",
])  # fmt: skip


@settings(max_examples=examples(120), **SETTINGS)
@given(st.lists(st.tuples(SET_KEYS, SET_VALUES, st.booleans()), min_size=1, max_size=3))
def test_set_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], sets: list[tuple[str, str, bool]]
) -> None:
    """``show --set`` with any keys and values: the resolved scenario, or one line naming
    the option (or the file), never a traceback."""
    f = tmp_path / os.urandom(4).hex() / "s.toml"
    f.parent.mkdir()
    f.write_text(toml(SCENARIO))
    argv = ["show", str(f)]
    for key, value, eq in sets:
        argv += ["--set", f"{key}={value}" if eq else f"{key}{value}"]
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        assert len(err) == 1 and err[0].startswith("ldmsim: error: "), err
        assert "--set" in err[0] or str(f) in err[0], err
        OUTCOMES["--set: clean rejection"] += 1
    else:
        assert code == 0, (code, err[-3:])
        OUTCOMES["--set: shown"] += 1
    shutil.rmtree(f.parent, ignore_errors=True)


@settings(max_examples=examples(30), **SETTINGS)
@given(st.floats(0, 3000, allow_nan=False), st.floats(0, 3000, allow_nan=False),
       st.sampled_from(["new", "folder", "foreign", "the source", "a test"]))  # fmt: skip
def test_sbft_export(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], start: float, stop: float, target: str
) -> None:
    """A scenario's road as a competition test, with any start and stop, to a new file, a
    folder, or with --force over someone's file, the scenario itself or a JSON that merely
    looks like a test: a test whose points are finite and inside the map it names, or one
    line, and nothing of the user's replaced."""
    f = tmp_path / os.urandom(4).hex() / "s.toml"
    f.parent.mkdir()
    route = {"map": str(S_CURVE_NET), "start": start}
    if stop > 0.0:
        route["stop"] = stop
    f.write_text(toml({**SCENARIO, "route": route}))
    out = {"folder": f.parent / "t", "the source": f}.get(target, f.parent / "t.json")
    if target == "folder":
        out.mkdir()
    elif target == "foreign":
        out.write_text("someone's notes")
    elif target == "a test":  # the competition's keys, not ldmsim's
        out.write_text(json.dumps({"road_points": [[10, 10], [20, 20]], "ldmsim": "x"}))
    before = out.read_text() if out.is_file() else None
    code = main(["-q", "sbft", "export", str(f), "-o", str(out), "--force"])
    err = capsys.readouterr().err.strip().splitlines()
    if target in ("foreign", "the source", "a test"):
        assert code == 2 and out.read_text() == before, (code, err)
    if code == 2:
        assert len(err) == 1 and err[0].startswith("ldmsim: error: "), err
        OUTCOMES["sbft export: clean rejection"] += 1
    else:
        assert code == 0, (code, err[-3:])
        test = json.loads(out.read_text())
        pts = np.asarray(test["road_points"], dtype=float)
        assert np.all(np.isfinite(pts)) and 2 <= len(pts) <= 500
        assert pts.min() >= 0.0 and pts.max() <= test["ldmsim"]["map_size"]
        OUTCOMES["sbft export: written"] += 1
    shutil.rmtree(f.parent, ignore_errors=True)


@settings(max_examples=examples(12), **SETTINGS)
@given(st.sampled_from(["1", "2", "3", "0", "-1", "x", "1.5", "99999999999999999999"]),
       st.booleans())  # fmt: skip
def test_check_workers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], workers: str, exitfirst: bool
) -> None:
    """``check --workers N`` with any N: the same verdict as one worker, or one line."""
    f = tmp_path / os.urandom(4).hex() / "s.toml"
    f.parent.mkdir()
    f.write_text(toml({**SCENARIO, "expect": {"border_violation_ratio": 0}}))
    argv = ["check", str(f), "--workers", workers] + (["-x"] if exitfirst else [])
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusal of a value that is no count
        code = int(exc.code or 0)
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        assert err and ("--workers" in err[-1] or "argument --workers" in err[-1]), err
        OUTCOMES["check --workers: clean rejection"] += 1
    else:
        assert code == 0, (code, err[-3:])
        OUTCOMES["check --workers: ran"] += 1
    shutil.rmtree(f.parent, ignore_errors=True)


# -- LDMSIM_JIT, the kernels' tier (planner/jit.py) -----------------------------------------

_JIT_FIRST: dict[str, str] = {}  # the first run's metrics.json, which every tier's matches
JIT_VALUES = st.one_of(
    st.sampled_from(["auto", "compiled", "interpreted", " auto", "compiled ", "", "AUTO",
                     "jit", "none", "0", "1", "interpreted,compiled"]),
    st.text(st.characters(blacklist_categories=["Cs"], blacklist_characters="\x00"),
            max_size=12),
)  # fmt: skip


@settings(max_examples=examples(8), **SETTINGS)
@given(value=st.one_of(
    st.sampled_from(["0", "1", "", " 1", "0 ", "2", "yes", "off", "true"]),
    st.text(st.characters(blacklist_categories=["Cs"], blacklist_characters="\x00"),
            max_size=8),
))  # fmt: skip
def test_fuzzed_supervise(value: str) -> None:
    """Any ``LDMSIM_SUPERVISE``: ``ldmsim --version`` says its version and exits 0 (in a
    worker, or with 0 in the process itself), or exits 2 with one line naming the variable
    and the values allowed."""
    import subprocess
    import sys

    env = {**os.environ, "LDMSIM_SUPERVISE": value}
    done = subprocess.run([sys.executable, "-m", "sim.cli", "--version"], env=env,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    err = done.stderr.strip().splitlines()
    if done.returncode == 2:
        assert len(err) == 1 and "LDMSIM_SUPERVISE=" in err[0] and "allowed 1" in err[0], err
        assert (value.strip() or "1") not in ("0", "1")
        OUTCOMES["LDMSIM_SUPERVISE: clean rejection"] += 1
    else:
        assert done.returncode == 0 and not err, (done.returncode, err)
        assert "ldmsim" in done.stdout
        assert (value.strip() or "1") in ("0", "1"), value
        OUTCOMES[f"LDMSIM_SUPERVISE: ran ({value.strip() or '1'})"] += 1


@settings(max_examples=examples(40), **SETTINGS)
@given(value=JIT_VALUES)
def test_fuzzed_jit_tiers(
    value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    """Any ``LDMSIM_JIT``: a run in the tier it names, with the same metrics.json in each
    (compared with the first run's), or one line naming the variable and the tiers
    allowed."""
    f = tmp_path / os.urandom(4).hex() / "s.toml"
    f.parent.mkdir()
    f.write_text(toml(SCENARIO))
    monkeypatch.setenv("LDMSIM_JIT", value)
    code = main(["-q", "run", str(f), "-o", str(f.parent / "run")])
    err = capsys.readouterr().err.strip().splitlines()
    if code == 2:
        assert len(err) == 1 and "LDMSIM_JIT=" in err[0] and "auto, compiled, interpreted" in err[0]
        OUTCOMES["LDMSIM_JIT: clean rejection"] += 1
    else:
        assert code == 0, (code, err[-3:])
        assert (value.strip() or "auto") in ("auto", "compiled", "interpreted"), value
        metrics = (f.parent / "run" / "metrics.json").read_text()
        assert json.loads(metrics)["end_reason"] == "completed"
        assert _JIT_FIRST.setdefault("metrics", metrics) == metrics, value
        OUTCOMES[f"LDMSIM_JIT: ran {jit.tier()}"] += 1
    shutil.rmtree(f.parent, ignore_errors=True)

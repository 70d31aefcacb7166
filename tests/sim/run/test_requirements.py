"""Requirements as signal temporal logic (sim/config/stl.py, sim/run/requirements.py):
hand-written known answers for each operator, edges at the trace's ends included, and
ldmsim's robustness against rtamt's (the reference monitor, a dev dependency) on drawn
formulas and signals."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.config.stl import FormulaError, parse
from sim.run.requirements import robustness

X = np.array([3.0, 1.0, 2.0, -1.0, 4.0])
Y = np.array([0.5, -2.0, 1.0, 0.0, 3.0])
INF = math.inf


def _rob(text: str, dt: float = 1.0, x: np.ndarray = X, y: np.ndarray = Y) -> list[float]:
    f = parse(text)
    return robustness(f, {"x": x, "y": y}, dt, x.size).tolist()


@pytest.mark.parametrize(
    ("formula", "expected"),
    [
        ("x >= 0", [3, 1, 2, -1, 4]),
        ("x > 0", [3, 1, 2, -1, 4]),
        ("x <= 2", [-1, 1, 0, 3, -2]),
        ("x == 2", [-1, -1, 0, -3, -2]),
        ("abs(x) <= 2", [-1, 1, 0, 1, -2]),
        ("x + 1 > 2 * x", [-2, 0, -1, 2, -3]),
        ("x * x >= 1", [8, 0, 3, 0, 15]),
        ("x - 1 < 0", [-2, 0, -1, 2, -3]),
        ("not (x >= 0)", [-3, -1, -2, 1, -4]),
        ("x >= 0 and y < 1", [0.5, 1, 0, -1, -2]),
        ("x >= 0 or y >= 1", [3, 1, 2, -1, 4]),
        ("(x >= 0) -> (x <= 2)", [-1, 1, 0, 3, -2]),
        ("x >= 0 implies x <= 2", [-1, 1, 0, 3, -2]),
        # future operators: the window [t+a, t+b] cut to the trace, empty past its end
        ("always (x >= 0)", [-1, -1, -1, -1, 4]),
        ("eventually (x >= 3.5)", [0.5, 0.5, 0.5, 0.5, 0.5]),
        ("always[0:2] (x >= 0)", [1, -1, -1, -1, 4]),
        ("eventually[1:2] (x >= 3.5)", [-1.5, -1.5, 0.5, 0.5, -INF]),
        ("always[6:8] (x >= 0)", [INF] * 5),
        ("eventually[6:8] (x >= 0)", [-INF] * 5),
        ("(x >= 0) until (x >= 3.5)", [-0.5, -1, -1, -1, 0.5]),
        ("(x >= 0) until[0:2] (x >= 3.5)", [-0.5, -1.5, -1, -1, 0.5]),
        # past operators: [t-b, t-a], empty before the trace's start
        ("historically (x >= 0)", [3, 1, 1, -1, -1]),
        ("once[0:1] (x >= 3.5)", [-0.5, -0.5, -1.5, -1.5, 0.5]),
        ("historically[1:2] (x >= 0)", [INF, 3, 1, 1, -1]),
        ("(x >= 0) since (x >= 3.5)", [-0.5, -0.5, -0.5, -1, 0.5]),
        ("(x >= 0) since[1:2] (x >= 3.5)", [-INF, -0.5, -0.5, -1.5, -1.5]),
    ],
)
def test_each_operator_has_rtamts_value_at_every_sample(formula: str, expected: list) -> None:
    """The values rtamt 0.4.10 gives (discrete time, offline) for these formulas over x =
    [3, 1, 2, -1, 4], y = [0.5, -2, 1, 0, 3], one sample a second, written out by hand."""
    assert _rob(formula) == pytest.approx(expected)


def test_bounds_are_seconds_at_the_runs_step() -> None:
    """At dt = 0.05 s a bound of [0:0.1] s is three samples."""
    assert _rob("always[0:0.1] (x >= 0)", dt=0.05) == pytest.approx([1, -1, -1, -1, 4])


def test_a_trace_of_one_sample_has_a_value() -> None:
    one = np.array([2.0])
    assert _rob("always (x >= 0)", x=one, y=one) == [2.0]
    assert _rob("eventually[1:2] (x >= 0)", x=one, y=one) == [-INF]
    assert _rob("(x >= 0) until (y >= 3)", x=one, y=one) == [-1.0]


@pytest.mark.parametrize(
    ("text", "said"),
    [
        ("", "empty"),
        ("x" * 2001, "2001 characters: at most 2000"),
        ("(" * 41 + "x >= 0" + ")" * 41, "nested 41 parentheses deep"),
        ("always x >= ", "it ends early; expected"),
        ("x ≥ 0", "column 3: '≥' is not part of the language"),
        ("__import__('os')", "is not part of the language"),
        ("x >= nan", "unknown signal"),
        ("always[2:1] (x >= 0)", "the bound [2:1] ends before it begins"),
        ("always[-1:1] (x >= 0)", "column 8: unexpected"),
        ("x >= 0 and", "it ends early"),
        ("x >> 0", "column"),
    ],
)
def test_a_broken_formula_is_one_line_saying_where(text: str, said: str) -> None:
    from sim.config.stl import check

    with pytest.raises(FormulaError, match=None) as err:
        check("r", text, 0.05, {"x": None, "y": None})
    assert said in str(err.value)


# -- against rtamt ---------------------------------------------------------------------

rtamt = pytest.importorskip("rtamt")
DT = 0.25  # exact in binary: rtamt turns a bound into samples by its own division

ATOM = st.builds(
    lambda e, op, c: f"({e} {op} {c})",
    st.sampled_from(["x", "y", "abs(x)", "(x + y)", "(x - y)", "(x * y)", "(2 * x)"]),
    st.sampled_from(["<", "<=", ">", ">=", "=="]),
    st.sampled_from(["0", "1", "-1.5", "0.25", "2"]),
)
BOUND = st.one_of(
    st.just(""),
    st.builds(lambda a, k: f"[{a * DT:g}:{(a + k) * DT:g}]", st.integers(0, 4), st.integers(0, 4)),
)


def _formula(children: Any) -> Any:
    unary = st.builds(
        lambda op, b, f: f"{op}{b if op != 'not' else ''} ({f})",
        st.sampled_from(["not", "always", "eventually", "historically", "once"]), BOUND, children,
    )  # fmt: skip
    binary = st.builds(
        lambda f, op, b, g: f"(({f}) {op}{b if op in ('until', 'since') else ''} ({g}))",
        children, st.sampled_from(["and", "or", "->", "until", "since"]), BOUND, children,
    )  # fmt: skip
    return unary | binary


FORMULAS = st.recursive(ATOM, _formula, max_leaves=5)
# two samples at least: rtamt 0.4.10 fails on a trace of one (an UnboundLocalError in its
# sampling check); ldmsim's value there has its own test above
WALK = st.lists(st.floats(-3.0, 3.0).map(lambda v: round(v, 3)), min_size=2, max_size=25)


def _rtamt(text: str, x: list[float], y: list[float]) -> list[float]:
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.set_sampling_period(DT, "s", 0.1)
    spec.spec = text
    spec.parse()
    out = spec.evaluate({"time": [k * DT for k in range(len(x))], "x": x, "y": y})
    return [v for _, v in out]


def _depth(f: Any) -> int:
    args = getattr(f, "args", ())
    return 1 + max((_depth(a) for a in args), default=0)


@settings(max_examples=220, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(FORMULAS, st.data())
def test_robustness_equals_rtamts_at_every_sample(text: str, data: Any) -> None:
    """Drawn formulas (every operator, bounded and unbounded, nesting up to 4 temporal
    and logical levels) over random walks: ldmsim's value equals rtamt's to 1e-9."""
    x = data.draw(WALK, label="x")
    y = data.draw(st.lists(st.floats(-3.0, 3.0).map(lambda v: round(v, 3)), min_size=len(x),
                           max_size=len(x)), label="y")  # fmt: skip
    theirs = _rtamt(text, x, y)
    ours = robustness(parse(text), {"x": np.array(x), "y": np.array(y)}, DT, len(x))
    assert len(theirs) == ours.size
    for a, b in zip(ours.tolist(), theirs, strict=True):
        if math.isinf(b):
            assert a == b, (text, x, y, ours.tolist(), theirs)
        else:
            assert a == pytest.approx(b, abs=1e-9), (text, x, y, ours.tolist(), theirs)


# -- in a run ----------------------------------------------------------------------------


def test_a_runs_requirements_are_in_its_metrics_its_series_and_its_gate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The robustness of always (border_distance >= 0.2) is the least border distance
    minus 0.2; its signal is a column of timeseries.parquet; check fails a negative one."""
    import pandas as pd

    from sim.cli import main
    from tests.conftest import ROOT

    text = (ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml").read_text()
    text = text.replace("../../maps", str(ROOT / "maps"))
    text += (
        '\n[requirements]\nkeep_margin = "always (border_distance >= 0.2)"\n'
        'tight = "always (abs(lateral_offset) <= 0.001)"\n'
        'recover = "always ((border_distance < 0.3) -> eventually[0:2] '
        '(border_distance >= 0.5))"\n'
    )
    f = tmp_path / "s.toml"
    f.write_text(text)
    assert main(["run", str(f), "-o", str(tmp_path / "r")]) == 0
    shown = capsys.readouterr().out
    assert "requirements" in shown and "keep_margin" in shown
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    req = metrics["requirements"]
    assert req["keep_margin"]["robustness"] == pytest.approx(
        metrics["min_border_distance_m"] - 0.2, abs=1e-12
    )
    assert req["keep_margin"]["satisfied"] and not req["tight"]["satisfied"]
    series = pd.read_parquet(tmp_path / "r" / "timeseries.parquet")
    assert req["tight"]["robustness"] == pytest.approx(
        0.001 - float(np.abs(series["lateral_offset"]).max()), abs=1e-12
    )
    first = float(series["t"][int(np.argmax(np.abs(series["lateral_offset"]) > 0.001))])
    assert req["tight"]["first_violation_s"] == pytest.approx(first)
    junit = tmp_path / "j.xml"
    assert main(["check", str(f), "--junit", str(junit)]) == 1
    out = capsys.readouterr().out
    assert "tight" in out and "violated" in out
    xml = junit.read_text()
    assert 'name="requirement keep_margin"' in xml and 'name="requirement tight"' in xml
    assert xml.count("RequirementViolated") == 1


def test_a_broken_requirement_is_refused_at_load_naming_it(tmp_path: Path) -> None:
    from sim.config import scenario as scenario_io
    from sim.config.errors import ScenarioError

    table = {"name": "s", "route": {"map": "x.net.xml"}, "planner": {"kind": "midlane"},
             "controller": {"kind": "pure_pursuit"},
             "requirements": {"m": "always (border_distanse >= 0)"}}  # fmt: skip
    said = (
        r"s.toml: \[requirements\] m = 'always \(border_distanse >= 0\)': unknown "
        r"signal\(s\) \['border_distanse'\]"
    )
    with pytest.raises(ScenarioError, match=said):
        scenario_io.from_dict(table, tmp_path / "s.toml")
    table["requirements"] = {"m": "always[0:0.07] (speed >= 0)"}
    with pytest.raises(ScenarioError, match=r"0.07 s is not a whole number of the run's steps"):
        scenario_io.from_dict(table, tmp_path / "s.toml")
    table["requirements"] = {"a b": "always (speed >= 0)"}
    with pytest.raises(ScenarioError, match="is no bare key"):
        scenario_io.from_dict(table, tmp_path / "s.toml")


def _falsify(tmp_path: Path, objective: str, extra: str = "") -> Path:
    from tests.conftest import ROOT

    text = (ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml").read_text()
    text = text.replace("../../maps", str(ROOT / "maps")).split("[expect]")[0]
    text += '\n[requirements]\nsnug = "always (abs(lateral_accel) <= 1.2)"\n'
    (tmp_path / "base.toml").write_text(text)
    f = tmp_path / "falsify.toml"
    f.write_text(
        f'[search]\nname = "snug"\nbase = "base.toml"\nobjective = {objective}\ntrials = 6\n'
        f'seed = 0\nsampler = "random"\n{extra}\n[space]\n'
        '"speed.value" = { low = 10.0, high = 35.0 }\n'
        '"sensor.latency_steps" = { low = 0, high = 8, step = 1 }\n'
    )
    return f


def test_a_search_falsifies_a_requirement_and_names_the_counter_example(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """objective = { requirement = "snug" } minimises its robustness; the first trial
    below 0 is the counter-example, with its parameters and first violation time; sweeps'
    and searches' rows carry each requirement's robustness."""
    import pandas as pd

    from sim.cli import main

    f = _falsify(tmp_path, '{ requirement = "snug" }', "stop_at_first = true")
    assert main(["search", str(f), "-o", str(tmp_path / "s")]) == 0
    out = capsys.readouterr().out
    assert "falsify requirement snug" in out
    assert "counter-example: trial" in out and "snug first violated at t = " in out
    rows = pd.concat(pd.read_parquet(p) for p in (tmp_path / "s" / "runs").glob("*.parquet"))
    assert "requirements.snug.robustness" in rows.columns
    np.testing.assert_allclose(rows["objective"], rows["requirements.snug.robustness"])
    assert (rows["objective"] < 0).sum() == 1  # stopped at the first
    (tmp_path / "b").mkdir()
    bad = _falsify(tmp_path / "b", '{ requirement = "nope" }')
    assert main(["search", str(bad), "-o", str(tmp_path / "s2")]) == 2
    assert "requirement 'nope' is not one of the base scenario's [requirements] ['snug']" in (
        capsys.readouterr().err
    )


def test_repeated_searches_give_a_falsification_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from sim.cli import main

    f = _falsify(tmp_path, '{ requirement = "snug" }', "stop_at_first = true")
    assert main(["-q", "search", str(f), "-o", str(tmp_path / "r"), "--repeat", "3"]) == 0
    out = capsys.readouterr().out
    assert "falsified " in out and " of 3 (" in out
    table = (tmp_path / "r" / "falsification.csv").read_text().splitlines()
    assert table[0] == "requirement,instance,falsified,simulations,best robustness,wall s"
    assert [row.split(",")[1] for row in table[1:]] == ["0", "1", "2"]
    assert all((tmp_path / "r" / f"seed-{k}" / "study.db").is_file() for k in range(3))
    (tmp_path / "p").mkdir()
    plain = _falsify(tmp_path / "p", '{ metric = "min_border_distance_m" }')
    assert main(["search", str(plain), "-o", str(tmp_path / "q"), "--repeat", "2"]) == 2
    assert "--repeat counts falsifications" in capsys.readouterr().err


def test_a_bound_longer_than_the_run_is_cut_to_it_and_a_vacuous_one_ranks_in_a_search(
    tmp_path: Path,
) -> None:
    """eventually[0:1e9] allocated an array of the bound's size (149 GiB: exit 3); a
    requirement violated over windows past the run's end (-inf) had no robustness, so a
    search could not count it a counter-example."""
    from sim.batch.sweep import load_rows
    from sim.cli import main

    x = np.array([1.0, -2.0, 3.0])
    assert _rob("eventually[0:1e9] (x >= 0)", x=x, y=x) == [3.0, 3.0, 3.0]
    assert _rob("always[0:1e9] (x >= 0)", x=x, y=x) == [-2.0, -2.0, 3.0]
    f = _falsify(tmp_path, '{ requirement = "snug" }')
    text = (tmp_path / "base.toml").read_text()
    text = text.replace('snug = "always (abs(lateral_accel) <= 1.2)"',
                        'snug = "eventually[2000:3000] (speed >= 0)"')  # fmt: skip
    (tmp_path / "base.toml").write_text(text)
    assert main(["-q", "search", str(f), "-o", str(tmp_path / "s"), "--trials", "2"]) == 0
    rows = load_rows(tmp_path / "s")
    assert (rows["requirements.snug.robustness"] == -1e300).all()
    assert (rows["objective"] == -1e300).all()  # counter-examples, ranked


@pytest.mark.parametrize(
    "text",
    [
        "x >= 0 -> y >= 0 -> x >= 1",  # left-associative: it grouped to the right
        "not x >= 0 and y >= 0",
        "x >= 0 or y >= 0 and x >= 1",
        "always x >= 0 and y >= 0",
        "x >= 0 until y >= 1 and x >= 2",
        "not always x >= 0",
        "always x >= 0 -> y >= 0",
        "x >= 0 implies y >= 0 or x >= 1",
    ],
)
def test_unparenthesised_formulas_bind_as_rtamts(text: str) -> None:
    """Precedence and associativity without parentheses, against rtamt's own parse."""
    x, y = [3.0, 1.0, 2.0, -1.0, 4.0], [0.5, -2.0, 1.0, 0.0, 3.0]
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.set_sampling_period(1.0, "s", 0.1)
    spec.spec = text
    spec.parse()
    theirs = [v for _, v in spec.evaluate({"time": list(range(5)), "x": x, "y": y})]
    assert _rob(text, x=np.array(x), y=np.array(y)) == theirs


def test_a_vacuous_requirement_passes_no_gate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """always[1000:2000] over a 12 s run is true of nothing (rtamt's +inf): `check` passed
    it, and with it a body 5 m inside a 3.5 m lane. A gate that measured nothing fails."""
    from sim.cli import main
    from tests.conftest import S_CURVE_NET

    f = tmp_path / "vac.toml"
    f.write_text(
        f'name = "vac"\n[route]\nmap = "{S_CURVE_NET}"\nstart = 300.0\nstop = 600.0\n'
        '[planner]\nkind = "midlane"\n[controller]\nkind = "pure_pursuit"\n'
        '[requirements]\nlater = "always[1000:2000] (border_distance >= 5.0)"\n'
    )
    assert main(["check", str(f)]) == 1
    said = capsys.readouterr()
    assert "so it measured nothing" in said.out and "0 passed, 1 failed" in said.err

"""Searches (optuna): the file, determinism, resume, the worst trials, generated roads."""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import optuna
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.batch import search as search_mod
from sim.batch.check import check_paths
from sim.batch.search import (
    SearchError,
    expectation,
    read_search,
    robustness,
    run_search,
    write_worst,
)
from sim.batch.sweep import build_run, expand, load_rows, run_sweep
from sim.cli import main
from sim.config import scenario as scenario_io
from sim.config.bounds import Bound
from sim.mapbuild import generated
from sim.mapbuild.recipe import Recipe
from sim.run.pool import base as pool_base
from sim.run.runner import run_scenario
from tests.conftest import ROOT

BASE = ROOT / "scenarios" / "smoke" / "s_curve_ldm_pure_pursuit.toml"
SPACE = (
    '"speed.value" = { low = 15.0, high = 30.0 }\n'
    '"planner.period" = { low = 5, high = 60, step = 1 }\n'
)


def _file(
    tmp_path: Path,
    space: str = SPACE,
    head: str = "",
    objective: str = '{ metric = "min_border_distance_m", direction = "minimize" }',
    extra: str = "",
    name: str = "search.toml",
) -> Path:
    f = tmp_path / name
    lines = [
        'name = "t"', f'base = "{BASE}"', f"objective = {objective}", "trials = 6", "seed = 3",
        'sampler = "random"', "timeout = 120",
    ]  # fmt: skip
    for line in head.splitlines():  # a head key given replaces the default one
        key = line.split("=")[0].strip()
        lines = [x for x in lines if x.split("=")[0].strip() != key] + [line]
    f.write_text("[search]\n" + "\n".join(lines) + f"\n{extra}\n[space]\n{space}")
    return f


def _trials(out: Path) -> list[tuple[int, str, dict[str, object], float | None]]:
    study = optuna.load_study(study_name="ldmsim", storage=f"sqlite:///{out / 'study.db'}")
    return [(t.number, t.state.name, t.params, t.value) for t in study.get_trials()]


# -- the file ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("objective", "space", "head", "match"),
    [
        (
            '{ metric = "min_border_m" }',
            SPACE,
            "",
            r"\[search\] objective: 'min_border_m' is not a numeric key",
        ),
        ('{ metric = "curves.2.nope" }', SPACE, "", "a curve has no metric 'nope'"),
        (
            '{ metric = "min_border_distance_m", direction = "down" }',
            SPACE,
            "",
            "direction = 'down'",
        ),
        ('{ violate = "min_border_distance_m => 0.2" }', SPACE, "", r"objective.violate"),
        ('{ violate = "nonsense >= 0.2" }', SPACE, "", "'nonsense' is not a numeric key"),
        (
            None,
            '"planner.perio" = { low = 5, high = 60 }',
            "",
            r"\[space\] 'planner.perio': 'perio' is not a key",
        ),
        (
            None,
            '"road.radius" = { low = 5.0, high = 60.0 }',
            "",
            r"'radius' is not an option of a generated road",
        ),
        (
            None,
            '"speed.value" = { low = 30.0, high = 15.0 }',
            "",
            r"'speed.value': low = 30.0 must be below high = 15.0",
        ),
        (
            None,
            '"speed.value" = { low = 0.0, high = 15.0, log = true }',
            "",
            "a log range must stay above 0",
        ),
        (
            None,
            '"speed.value" = { low = 15.0, high = 30.0, step = 4.0 }',
            "",
            r"step 4.0 does not divide the range \[15.0, 30.0\]",
        ),
        (
            None,
            '"speed.value" = { low = 15.0, high = 30.0, steps = 4.0 }',
            "",
            r"unknown key\(s\) \['steps'\]",
        ),
        (None, '"speed.value" = [15.0, 30.0]', "", r"'speed.value': give \{ low = A, high = B \}"),
        (None, '"speed.value" = { choices = [] }', "", "choices must be a list of 1 to"),
        (
            None,
            SPACE,
            'sampler = "bayes"',
            r"key 'search.sampler' = 'bayes': Input should be 'tpe', 'cmaes', 'random' or 'grid'",
        ),
        (
            None,
            '"speed.value" = { low = 15.0, high = 30.0 }',
            'sampler = "grid"',
            "the grid sampler needs a step or choices",
        ),
        (None, SPACE, "stop_at_first = true", "stop_at_first needs objective = { violate"),
        (None, SPACE, "trials = 0", r"'search.trials' = 0: .*allowed range \[1, 100000\]"),
        (None, SPACE, "trials = 2.5", r"'search.trials' = 2.5: Input should be a valid integer"),
        (None, SPACE, 'timeout = "600"', r"'search.timeout' = '600': Input should be a valid num"),
        (None, SPACE, "timeout = -1", r"'search.timeout' = -1: .*allowed range \(0.0, 86400.0\]"),
        (None, SPACE, "budget = 3", r"unknown key 'search.budget'; allowed keys: \['base', "),
        (None, SPACE, 'name = " "', r"key 'search.name' = ' ': String should match"),
    ],
)
def test_a_bad_search_file_is_one_line_naming_the_file_and_key(
    tmp_path: Path, objective: str | None, space: str, head: str, match: str
) -> None:
    kwargs = {"objective": objective} if objective else {}
    f = _file(tmp_path, space, head, name="bad.toml", **kwargs)
    with pytest.raises(SearchError, match=match) as err:
        read_search(f)
    assert str(err.value).startswith(str(f)) and "\n" not in str(err.value)


def test_the_space_becomes_optunas_distributions(tmp_path: Path) -> None:
    spec = read_search(
        _file(
            tmp_path,
            '"speed.value" = { low = 15.0, high = 30.0, step = 2.5 }\n'
            '"planner.period" = { low = 5, high = 60, step = 5 }\n'
            '"road.radius_min" = { low = 60.0, high = 400.0, log = true }\n'
            '"controller.kind" = { choices = ["pure_pursuit", "stanley"] }\n',
        )
    )
    d = spec.distributions()
    assert d["speed.value"] == optuna.distributions.FloatDistribution(15.0, 30.0, step=2.5)
    assert d["planner.period"] == optuna.distributions.IntDistribution(5, 60, step=5)
    assert d["road.radius_min"] == optuna.distributions.FloatDistribution(60.0, 400.0, log=True)
    assert d["controller.kind"].choices == ("pure_pursuit", "stanley")
    grid = {p.key: p.grid() for p in spec.space if p.step or p.choices}
    assert grid["speed.value"] == [15.0, 17.5, 20.0, 22.5, 25.0, 27.5, 30.0]
    assert grid["planner.period"] == list(range(5, 61, 5))


@given(
    st.sampled_from([">=", ">", "<=", "<", "=="]),
    st.floats(-10, 10, allow_nan=False),
    st.floats(-10, 10, allow_nan=False),
)
def test_robustness_is_negative_exactly_where_the_bound_is_broken(
    op: str, bound: float, x: float
) -> None:
    b = Bound("m", op, bound)
    r = robustness(b, x)
    assert search_mod.breaks(b, r) == (not b.holds(x))  # a counter-example, exactly
    if op != "==":  # how far it holds, in the metric's own unit
        assert abs(r) == pytest.approx(abs(x - bound), abs=1e-12)


def test_the_expectation_fails_on_exactly_its_trial(tmp_path: Path) -> None:
    spec = read_search(_file(tmp_path))
    key, bound = expectation(spec, 0.123456789, 0.123456789)
    assert (key, bound) == ("min_border_distance_m", "> 0.123456789")
    b = scenario_io.parse_bounds({key: bound})[0]
    assert not b.holds(0.123456789) and b.holds(0.123456789 + 1e-15)
    violate = read_search(_file(tmp_path, objective='{ violate = "min_border_distance_m >= 0.2" }'))
    assert expectation(violate, -0.05, 0.15) == ("min_border_distance_m", ">= 0.2")
    assert expectation(violate, 0.05, 0.25) == ("min_border_distance_m", "> 0.25")
    equal = read_search(_file(tmp_path, objective='{ violate = "border_violation_ratio == 0" }'))
    assert expectation(equal, -0.1, 0.1) == ("border_violation_ratio", "== 0.0")
    assert expectation(equal, 1e-12, 0.0) is None  # it holds: no bound fails on it alone
    maximize = read_search(
        _file(tmp_path, objective='{ metric = "max_lateral_accel_mps2", direction = "maximize" }')
    )
    assert expectation(maximize, 3.5, 3.5) == ("max_lateral_accel_mps2", "< 3.5")


# -- running -----------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_search_is_the_same_for_the_same_file_seed_and_workers(tmp_path: Path) -> None:
    f = _file(tmp_path)
    spec = read_search(f)
    a = run_search(spec, tmp_path / "a", workers=2)
    run_search(spec, tmp_path / "b", workers=2)
    assert a.counts == {"ok": 6, "failed": 0, "skipped": 0}
    ta, tb = _trials(tmp_path / "a"), _trials(tmp_path / "b")
    assert ta == tb and len(ta) == 6
    assert len({json.dumps(t[2], sort_keys=True) for t in ta}) == 6  # no trial drawn twice
    rows = load_rows(tmp_path / "a")
    assert sorted(rows.trial) == list(range(6)) and rows.key.is_unique
    # the best trial is the smallest objective, and the objective is the metric
    best = min(ta, key=lambda t: t[3] if t[3] is not None else math.inf)
    assert a.best is not None and a.best["trial"] == best[0] and a.best["value"] == best[3]
    for _, r in rows.iterrows():
        assert r.objective == r.min_border_distance_m
    # the same trials serially (1 worker): random draws do not depend on the history
    run_search(spec, tmp_path / "c", workers=1)
    assert [t[2] for t in _trials(tmp_path / "c")] == [t[2] for t in ta]


@pytest.mark.slow
def test_the_worst_trials_reproduce_their_objective_bit_for_bit_and_gate(tmp_path: Path) -> None:
    f = _file(
        tmp_path, SPACE + '"road.seed" = { choices = [1, 2] }\n', extra="[road]\nlength = 800.0\n"
    )
    spec = read_search(f)
    run_search(spec, tmp_path / "s", trials=4)
    folders = write_worst(spec, tmp_path / "s", 2)
    assert [p.name[:3] for p in folders] == ["01_", "02_"]
    rows = load_rows(tmp_path / "s").set_index("trial")
    for folder in folders:
        number = int(folder.name.split("trial")[1])
        assert {p.name for p in (folder / "road").iterdir()} >= {"alignment.toml"}
        sc = scenario_io.load(folder / "scenario.toml")
        assert sc.route.map.startswith("road/") and sc.map_path().is_file()
        metrics = run_scenario(sc).metrics
        assert metrics["min_border_distance_m"] == rows.loc[number, "objective"]  # bit for bit
    report = check_paths([tmp_path / "s" / "worst"], out=lambda _: None)
    # each worst trial fails its gate on its bound (and one that slid, on its ending too)
    assert len(report.scenarios) == 2 and not any(sc.passed for sc in report.scenarios)
    broken = [f for f in report.failures() if "breaks >" in f]
    assert len(broken) == 2
    assert all("breaks >" in f or "the run did not complete" in f for f in report.failures())


@pytest.mark.slow
def test_resume_extends_and_refuses_a_changed_file(tmp_path: Path) -> None:
    f = _file(tmp_path)
    spec = read_search(f)
    out = tmp_path / "s"
    run_search(spec, out, trials=3)
    with pytest.raises(SearchError, match="a search is here already; use --resume"):
        run_search(spec, out, trials=3)
    done = run_search(spec, out, trials=5, resume=True)
    assert done.counts == {"ok": 2, "failed": 0, "skipped": 3}
    assert [t[0] for t in _trials(out)] == list(range(5)) and len(load_rows(out)) == 5
    assert run_search(spec, out, trials=5, resume=True).counts["ok"] == 0  # nothing run twice
    changed = _file(tmp_path, SPACE.replace("30.0", "31.0"), name="changed.toml")
    with pytest.raises(
        SearchError,
        match=r"differs from the file this search ran \(space.speed.value.high: 30.0 -> 31.0\)",
    ):
        run_search(read_search(changed), out, trials=6, resume=True)


def test_a_corrupt_or_locked_study_database_is_named(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = read_search(_file(tmp_path))
    out = tmp_path / "s"
    out.mkdir()
    (out / "study.db").write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(SearchError, match=r"study.db: not a study database"):
        run_search(spec, out, resume=True)
    locked = tmp_path / "l"
    locked.mkdir()
    search_mod.open_study(locked / "study.db", spec, 1, create=True)
    monkeypatch.setattr(search_mod.storage, "DB_TIMEOUT", 0.2)
    holder = sqlite3.connect(locked / "study.db")
    holder.execute("BEGIN EXCLUSIVE")
    try:
        with pytest.raises(
            SearchError, match=r"study\.db: the study database is locked by another process"
        ):
            run_search(spec, locked, resume=True)
    finally:
        holder.rollback()
        holder.close()


@pytest.mark.slow
def test_invalid_trials_are_failed_with_their_reason_and_all_failing_exits_non_zero(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # node 2 beyond node 3 for part of the range: those trials are invalid, the rest run
    f = _file(tmp_path, '"planner.node_distances.1" = { low = 20.0, high = 200.0 }\n', "trials = 8")
    out = run_search(read_search(f), tmp_path / "s", trials=8)
    rows = load_rows(tmp_path / "s")
    bad = rows[rows.status == "failed"]
    assert out.counts["ok"] + out.counts["failed"] == 8 and len(bad) and out.counts["ok"]
    assert all("strictly increasing" in e for e in bad.error)
    assert all(
        json.loads(s)["planner"]["node_distances"][1] < 137
        for s in rows[rows.status == "ok"].scenario
    )
    # every trial invalid: exit 1, and it says so
    never = _file(
        tmp_path, '"planner.node_distances.1" = { low = 150.0, high = 200.0 }\n', name="never.toml"
    )
    assert (
        main(["search", str(never), "-o", str(tmp_path / "n"), "--trials", "2", "--no-progress"])
        == 1
    )
    assert "every trial failed" in capsys.readouterr().err


@pytest.mark.slow
def test_a_violation_search_stops_at_the_first_counter_example(tmp_path: Path) -> None:
    # a bound every run breaks (no run keeps 10 m from the border): trial 0 is the one
    f = _file(
        tmp_path,
        objective='{ violate = "min_border_distance_m >= 10" }',
        head="stop_at_first = true",
    )
    out = run_search(read_search(f), tmp_path / "s", trials=6)
    assert out.counter_example == 0 and out.stopped_early
    assert out.counts["ok"] == 1  # one worker: nothing else was asked
    rows = load_rows(tmp_path / "s")
    assert rows.objective.iloc[0] == pytest.approx(
        rows.min_border_distance_m.iloc[0] - 10.0, abs=1e-12
    )


@pytest.mark.slow
def test_a_killed_search_resumes_into_the_same_trials(tmp_path: Path) -> None:
    f = _file(tmp_path, SPACE + '"road.seed" = { low = 0, high = 3, step = 1 }\n',
              head='sampler = "tpe"', extra="[road]\nlength = 800.0\n")  # fmt: skip
    whole = tmp_path / "whole"
    run_search(read_search(f), whole, trials=6, workers=2)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for attempt in range(5):  # a trial takes milliseconds: the kill may come too late
        out = tmp_path / f"killed{attempt}"
        proc = subprocess.Popen(
            [sys.executable, "-m", "sim.cli", "-q", "search", str(f), "-o", str(out),
             "--workers", "2", "--trials", "6"],
            env=env, start_new_session=True,
        )  # fmt: skip
        journal = out / "runs" / "rows.jsonl"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if journal.is_file() and len(journal.read_text().splitlines()) >= 2:
                break
            time.sleep(0.002)
        with contextlib.suppress(ProcessLookupError):  # it may have finished: a new try
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        if 2 <= len(journal.read_text().splitlines()) < 6:
            break
    assert 2 <= len(journal.read_text().splitlines()) < 6
    run_search(read_search(f), out, trials=6, workers=2, resume=True)
    assert _trials(out) == _trials(whole)
    assert len(load_rows(out)) == 6


@pytest.mark.slow
def test_a_search_runs_on_dask(tmp_path: Path) -> None:
    f = _file(tmp_path)
    run_search(read_search(f), tmp_path / "local", trials=4, workers=2)
    run_search(read_search(f), tmp_path / "dask", trials=4, workers=2, executor="dask")
    assert _trials(tmp_path / "dask") == _trials(tmp_path / "local")


# -- generated roads ---------------------------------------------------------------------------


@pytest.mark.slow
def test_a_sweep_over_generated_roads_builds_each_road_once(tmp_path: Path) -> None:
    f = tmp_path / "sweep.toml"
    f.write_text(
        f'[sweep]\nname = "roads"\nbase = "{BASE}"\n[road]\nlength = 800.0\n[axes]\n'
        '"road.seed" = [1, 2]\n"planner.period" = [20, 30]\n'
    )
    exp = expand(f)
    assert len(exp.runs) == 4
    for run in exp.runs:
        assert run.scenario["route"]["map"].startswith(
            generated.SCHEME
        )  # the same on every machine
        assert run.road is not None and run.road["length"] == 800.0
    run_sweep(exp, tmp_path / "out", workers=2)
    rows = load_rows(tmp_path / "out")
    assert (rows.status == "ok").all()
    built = [p for p in generated.cache_root().iterdir() if not p.name.startswith(".")]
    keys = {generated.road_key(Recipe(**json.loads(r))) for r in rows.road}
    assert keys <= {p.name for p in built} and len(keys) == 2
    # a road's runs share it: the same station range per seed, whatever the period
    for seed in (1, 2):
        ends = rows[rows["axis.road.seed"] == json.dumps(seed)].end_station_m
        assert ends.max() - ends.min() < 5.0


def test_road_keys_and_tables_are_checked(tmp_path: Path) -> None:
    f = tmp_path / "sweep.toml"
    f.write_text(f'[sweep]\nbase = "{BASE}"\n[road]\nradius = 100.0\n[axes]\nseed = [1]\n')
    with pytest.raises(Exception, match=r"sweep.toml: \[road\] 'radius' is not an option"):
        expand(f)
    f.write_text(f'[sweep]\nbase = "{BASE}"\n[road]\nlength = 10.0\n[axes]\nseed = [1]\n')
    with pytest.raises(
        Exception, match=r"sweep.toml: \[road\]: length = 10.0 is outside \[500, 100000\]"
    ):
        expand(f)
    f.write_text(f'[sweep]\nbase = "{BASE}"\n[axes]\n"road.radius_min" = [300.0, 2000.0]\n')
    exp = expand(f)  # radius_min above the default radius_max: that combination is invalid
    assert len(exp.runs) == 1 and "radius_min 2000.0 > radius_max 1000.0" in exp.invalid[0][1]


def test_a_generated_roads_curves_are_its_evaluation_curves(tmp_path: Path) -> None:
    net = generated.cached_road(Recipe(seed=5, length=1500.0, radius_min=120.0, radius_max=300.0))
    meta = json.loads(net.with_name(net.name.replace(".net.xml", ".map.json")).read_text())
    curves = meta["curves"]
    assert curves and [c["number"] for c in curves] == list(range(1, len(curves) + 1))
    for c in curves:
        radius = float(c["name"].split("R ")[1].split(" m")[0])
        assert 120.0 - 1 <= radius <= 300.0 + 1
        assert c["s_end"] > c["s_start"] + 50.0  # an arc of at least 50 m and its spirals
    assert (
        generated.cached_road(Recipe(seed=5, length=1500.0, radius_min=120.0, radius_max=300.0))
        == net
    )


@pytest.mark.slow
def test_the_search_report_draws_history_importances_boundary_and_worst_curve(
    tmp_path: Path,
) -> None:
    f = _file(tmp_path, SPACE, head='bound = "min_border_distance_m >= 0.6"')
    spec = read_search(f)
    run_search(spec, tmp_path / "s", trials=6)
    write_worst(spec, tmp_path / "s", 1)
    assert main(["report", str(tmp_path / "s")]) == 0
    out = tmp_path / "s" / "report"
    for name in ("history.png", "importances.png", "boundary.png", "trials.csv", "report.html"):
        assert (out / name).is_file(), name
    assert list(out.glob("worst_curve*.gif")) and list(out.glob("curve*.png"))
    html = (out / "report.html").read_text()
    assert "Search t" in html and "min_border_distance_m &gt;= 0.6" in html


# -- node distances on the search engine -------------------------------------------------------


@pytest.mark.slow
def test_optimize_nodes_on_the_search_engine_reaches_nelder_meads_cost(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from sim.config.drive_file import load
    from sim.study.calibrate import NodeCost, optimize_nodes
    from sim.world.road import Road
    from tests.conftest import S_CURVE_NET

    ldm_run = tmp_path / "human"  # the LDM of driver 8 on the smoke map: the "human"
    run_scenario(scenario_io.load(BASE), output=ldm_run)
    road, drive = Road.from_net(S_CURVE_NET), load(ldm_run)
    nm = optimize_nodes(road, drive, initial=(40.0, 80.0, 120.0), window=400, step=200)
    # the same problem with the preview where Nelder-Mead left it: the engine's CMA-ES
    # minimises the mean cost itself (the paper averages the windows' optima)
    last = nm.node_distances[-1]
    task = search_mod.NodeTask(
        drive=str(ldm_run), map=str(S_CURVE_NET), window=400, step=200,
        initial=(0.4 * last, 0.7 * last, last),
    )  # fmt: skip
    spec = search_mod.node_search(task, trials=120, seed=0, pinned_last=True)
    out = run_search(spec, tmp := ldm_run.parent / "nodes")
    assert out.best is not None
    assert out.best["value"] <= nm.cost_optimal + 1e-12
    d = np.array(task.distances(out.best["params"]))
    cost = NodeCost(road, drive, 400, 200)
    assert cost.mean(d)[0] == pytest.approx(out.best["value"], rel=1e-12)  # what it reports
    assert not cost.feasible(d) and d[-1] == last
    rows = load_rows(tmp).sort_values("trial")
    assert json.loads(rows.node_distances.iloc[0]) == list(task.initial)  # it starts there
    # the command line: the same engine, and the note on a free last node
    assert main(["-q", "optimize-nodes", str(ldm_run), "--map", str(S_CURVE_NET), "--window",
                 "400", "--step", "200", "--trials", "40"]) == 0  # fmt: skip
    printed = capsys.readouterr()
    assert "(search: 40 trials, cmaes, seed 0)" in printed.out


def test_a_bad_node_search_file_is_named(tmp_path: Path) -> None:
    f = tmp_path / "nodes.toml"
    f.write_text(
        '[search]\nkind = "nodes"\ndrive = "d.parquet"\ninitial = [10, 39, 137]\n'
        '[space]\n"planner.node_distances.3" = { low = 1.0, high = 150.0 }\n'
    )
    with pytest.raises(
        SearchError, match=r"nodes.toml: \[space\] 'planner.node_distances.3': a node search varies"
    ):
        read_search(f)
    f.write_text(
        '[search]\nkind = "nodes"\ndrive = "d.parquet"\ninitial = [10, 39, 137]\n'
        '[space]\n"planner.node_distances.1" = { low = 50.0, high = 100.0 }\n'
    )
    with pytest.raises(SearchError, match=r"the start 39 \(initial\) is outside \[50, 100\]"):
        read_search(f)
    f.write_text('[search]\nkind = "route"\n[space]\n')
    with pytest.raises(SearchError, match=r"kind = 'route'; allowed: \['scenario', 'nodes'\]"):
        read_search(f)


SHIPPED_SEARCHES = sorted(
    str(p.relative_to(ROOT / "scenarios"))
    for p in [*(ROOT / "scenarios" / "searches").glob("*.toml"),
              *(ROOT / "scenarios" / "benchmarks").glob("*/*.toml")]
)  # fmt: skip


@pytest.mark.parametrize("name", SHIPPED_SEARCHES)
def test_the_shipped_search_files_read(name: str) -> None:
    spec = read_search(ROOT / "scenarios" / name)
    assert spec.space and spec.trials >= 27
    if spec.nodes is None:  # every trial's scenario validates at the space's corners
        for corner in (0, 1):
            params = {
                p.key: (p.choices[0] if p.choices else (p.low, p.high)[corner]) for p in spec.space
            }
            params = {
                k: int(v)
                if isinstance(v, float) and next(q for q in spec.space if q.key == k).integer
                else v
                for k, v in params.items()
            }
            build_run(spec.base, spec.base_path, params, spec.road)


def test_a_running_trial_without_parameters_is_refused(tmp_path: Path) -> None:
    spec = read_search(_file(tmp_path))
    out = tmp_path / "s"
    out.mkdir()
    study = search_mod.open_study(out / "study.db", spec, 1, create=True)
    study.set_user_attr("search", spec.fingerprint)
    study._storage.create_new_trial(study._study_id)  # not how the search writes a trial
    with pytest.raises(SearchError, match=r"study.db: trial 0 is running without its parameters"):
        run_search(spec, out, trials=2, resume=True)


@pytest.mark.slow
def test_the_grid_sampler_visits_every_point_once_and_stops(tmp_path: Path) -> None:
    f = _file(
        tmp_path,
        '"speed.value" = { low = 15.0, high = 25.0, step = 5.0 }\n'
        '"planner.period" = { choices = [20, 30] }\n',
        head='sampler = "grid"',
    )
    out = run_search(read_search(f), tmp_path / "g", trials=50, workers=2)  # capped at 6
    points = {(t[2]["speed.value"], t[2]["planner.period"]) for t in _trials(tmp_path / "g")}
    assert out.counts["ok"] == 6 and points == {
        (v, p) for v in (15.0, 20.0, 25.0) for p in (20, 30)
    }
    again = run_search(read_search(f), tmp_path / "g", trials=50, workers=2, resume=True)
    assert again.counts == {"ok": 0, "failed": 0, "skipped": 6}


@pytest.mark.slow
def test_a_strict_bound_broken_at_its_limit_is_a_counter_example_also_after_a_resume(
    tmp_path: Path,
) -> None:
    # every run of the smoke scenario keeps its lane: a ratio of 0 breaks "> 0" at the limit
    f = _file(tmp_path, objective='{ violate = "border_violation_ratio > 0" }',
              head="stop_at_first = true")  # fmt: skip
    out = run_search(read_search(f), tmp_path / "s", trials=4)
    assert out.counter_example == 0 and out.stopped_early and out.counts["ok"] == 1
    again = run_search(read_search(f), tmp_path / "s", trials=4, resume=True)
    assert again.counter_example == 0 and again.counts["ok"] == 0


def test_a_new_search_refuses_a_folder_with_rows_and_a_failed_start_leaves_no_study(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = read_search(_file(tmp_path))
    out = tmp_path / "s"
    (out / "runs").mkdir(parents=True)
    (out / "runs" / "rows.jsonl").write_text('{"key": "abc", "status": "ok"}\n')
    with pytest.raises(SearchError, match=r"runs: holds 1 rows of another search or sweep"):
        run_search(spec, out)
    empty = tmp_path / "e"
    monkeypatch.setattr(pool_base, "DASK_CONNECT_TIMEOUT", 0.5)  # nothing listens there
    with pytest.raises(Exception, match="no dask scheduler answers"):
        run_search(spec, empty, executor="dask", scheduler="tcp://127.0.0.1:9")
    assert not (empty / "study.db").exists()  # a retry needs no --resume


@pytest.mark.parametrize(
    ("space", "match"),
    [
        ('"planner.node_distances.7" = { low = 20.0, high = 60.0 }',
         r"\[space\] axis 'planner.node_distances.7': the base scenario's list has 3 elements"),
        ('"speed.value.x" = { low = 1.0, high = 2.0 }',
         r"'speed.value' is a value, not a table: 'x' names nothing"),
        ('"controller.kind" = { choices = [15.0, "a"] }',
         r"choices are all numbers, all strings or all booleans"),
        ('"road.radius_min" = { low = 0.0, high = 400.0 }',
         r"'road.radius_min': radius_min = 0.0 is outside \[30, 20000\] \(such trials would"),
        ('"road.lanes_per_direction" = { low = 1.0, high = 2.5 }',
         r"lanes_per_direction = 2.5: allowed a whole number"),
    ],
)  # fmt: skip
def test_a_space_key_every_trial_would_fail_on_is_named_before_the_first(
    tmp_path: Path, space: str, match: str
) -> None:
    """A [space] key naming a list element out of range, or into a value that is no
    table, failed every trial and the search exited 1 with "every trial failed"; mixed
    choices were taken. Each is one line naming the file and the key, before any trial."""
    f = _file(tmp_path, space, name="bad.toml")
    with pytest.raises(SearchError, match=match) as err:
        read_search(f)
    assert str(err.value).startswith(str(f)) and "\n" not in str(err.value)


def test_a_foreign_or_empty_study_file_is_refused_and_left_as_it_was(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """report and --resume on a zero-byte or foreign SQLite study.db wrote optuna's schema
    into it before they refused; a new search took a folder of other files; a search that
    failed before a trial left its new folder behind."""
    from sim.report.search import search_report

    spec = read_search(_file(tmp_path))
    def foreign(p: Path) -> None:
        with sqlite3.connect(p) as con:
            con.execute("create table t (a)")

    for name, make in (("empty", lambda p: p.write_bytes(b"")), ("foreign", foreign)):
        out = tmp_path / name
        out.mkdir()
        db = out / "study.db"
        make(db)
        before = db.read_bytes()
        with pytest.raises(SearchError, match=r"study.db: not a study database of ldmsim"):
            run_search(spec, out, trials=1, resume=True)
        (out / "search.json").write_text(json.dumps({"name": "x"}))
        with pytest.raises(SearchError, match=r"not a study database of ldmsim|search.json"):
            search_report(out)
        assert db.read_bytes() == before
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(SearchError, match=r"other: holds notes.txt, not a search's files"):
        run_search(spec, other, trials=1)
    fresh = tmp_path / "fresh"
    monkeypatch.setattr(pool_base, "DASK_CONNECT_TIMEOUT", 0.5)
    with pytest.raises(Exception, match="no dask scheduler answers"):
        run_search(spec, fresh, executor="dask", scheduler="tcp://127.0.0.1:9")
    assert not fresh.exists()  # it failed before a trial: the folder it made is gone

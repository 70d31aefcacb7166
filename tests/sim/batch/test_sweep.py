"""Sweeps: expansion, failures, resume after SIGKILL, dask, and the CI gate."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sim.batch.sweep import SweepError, done_keys, expand, load_rows, run_sweep
from sim.cli import main
from sim.report.sweep import node_pair_grid
from tests.conftest import ROOT

BASE = ROOT / "scenarios" / "smoke" / "s_curve_ldm_pure_pursuit.toml"


def _sweep(tmp_path: Path, axes: str, head: str = "") -> Path:
    f = tmp_path / "sweep.toml"
    f.write_text(f'[sweep]\nname = "t"\nbase = "{BASE}"\n{head}\n[axes]\n{axes}\n')
    return f


def _comparable(rows: pd.DataFrame) -> pd.DataFrame:
    return rows.drop(columns=["elapsed_s"]).sort_values("key").reset_index(drop=True)


def test_expansion_is_a_product_and_lists_invalid_combinations(tmp_path: Path) -> None:
    f = _sweep(
        tmp_path,
        '"planner.period" = { range = [10, 30, 10] }\n'
        '"planner.node_distances" = [[10, 39, 137], [39, 10, 137], [10, 39, 160]]',
    )
    exp = expand(f)
    assert len(exp.runs) == 3  # 3 periods x 1 valid node set
    assert len(exp.invalid) == 6
    reasons = " ".join(r for _, r in exp.invalid)
    assert "strictly increasing" in reasons and "beyond the sensor's view range" in reasons
    assert len({r.key for r in exp.runs}) == 3


@pytest.mark.parametrize(
    ("name", "runs"), [("retrigger", 12), ("node_distances", 16), ("n_nodes", 10)]
)
def test_shipped_sweeps_expand(name: str, runs: int) -> None:
    exp = expand(ROOT / "scenarios" / "sweeps" / f"{name}.toml")
    assert len(exp.runs) == runs and not exp.invalid


def test_bad_sweep_files(tmp_path: Path) -> None:
    with pytest.raises(SweepError, match="zip' needs axes of one length"):
        expand(_sweep(tmp_path, 'seed = [1, 2]\n"planner.period" = [10]', 'mode = "zip"'))
    with pytest.raises(SweepError, match=r"unknown key 'sweep.workers'; allowed keys: \['base'"):
        expand(_sweep(tmp_path, "seed = [1]", "workers = 3"))
    with pytest.raises(SweepError, match=r"'sweep.mode' = 'grid': Input should be 'product' or"):
        expand(_sweep(tmp_path, "seed = [1]", 'mode = "grid"'))
    with pytest.raises(SweepError, match=r"'sweep.timeout' = 0: .*allowed range \(0.0, 86400.0\]"):
        expand(_sweep(tmp_path, "seed = [1]", "timeout = 0"))
    f = tmp_path / "headless.toml"
    f.write_text("[axes]\nseed = [1]\n")
    with pytest.raises(SweepError, match=r"missing key 'sweep' \(a \[sweep\] table with the base"):
        expand(f)
    with pytest.raises(SweepError, match="axis 'seed' must be a list"):
        expand(_sweep(tmp_path, "seed = 3"))


def test_failed_runs_are_rows_and_the_sweep_goes_on(tmp_path: Path) -> None:
    f = _sweep(tmp_path, '"route.start" = [0.0, 2500.0]')
    counts = run_sweep(expand(f), tmp_path / "out")
    assert counts == {"ok": 1, "failed": 1, "skipped": 0}
    rows = load_rows(tmp_path / "out")
    failed = rows[rows.status == "failed"].iloc[0]
    assert "ScenarioError" in failed.error and "route.start = 2500.0 m" in failed.error
    timed = _sweep(tmp_path, '"planner.period" = [10, 20]', "timeout = 0.001")
    counts = run_sweep(expand(timed), tmp_path / "out2")
    assert counts["failed"] == 2
    assert (load_rows(tmp_path / "out2").error.str.contains("timeout")).all()


@pytest.mark.slow
def test_sigkill_then_resume_gives_every_run_once_and_the_serial_numbers(tmp_path: Path) -> None:
    f = _sweep(tmp_path, '"planner.period" = { range = [5, 60, 5] }\nseed = [0, 1, 2, 3, 4]')
    serial = tmp_path / "serial"
    run_sweep(expand(f), serial)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "sim.cli", "sweep", str(f), "-o", str(out), "--no-progress"]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline and len(done_keys(out)) < 3:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = len(done_keys(out))
    assert 3 <= partial < 60
    assert main(["sweep", str(f), "-o", str(out), "--resume", "--no-progress"]) == 0
    rows = load_rows(out)
    assert len(rows) == 60 and rows.key.is_unique
    pd.testing.assert_frame_equal(_comparable(rows), _comparable(load_rows(serial)))


@pytest.mark.slow
def test_dask_local_cluster_gives_the_serial_rows(tmp_path: Path) -> None:
    f = _sweep(tmp_path, '"planner.period" = [10, 20, 30, 40]')
    run_sweep(expand(f), tmp_path / "serial")
    run_sweep(expand(f), tmp_path / "dask", workers=2, executor="dask")
    pd.testing.assert_frame_equal(
        _comparable(load_rows(tmp_path / "dask")), _comparable(load_rows(tmp_path / "serial"))
    )


@pytest.mark.slow
def test_report_writes_a_page(tmp_path: Path) -> None:
    f = _sweep(tmp_path, '"planner.period" = [10, 30]\nseed = [0, 1]')
    run_sweep(expand(f), tmp_path / "out", workers=2)
    assert main(["report", str(tmp_path / "out")]) == 0
    page = (tmp_path / "out" / "report.html").read_text()
    assert "Best configurations" in page and "data:image/png;base64," in page
    assert (tmp_path / "out" / "vs_planner_period.png").is_file()


def test_node_lists_of_different_lengths_are_plotted_against_their_count(
    tmp_path: Path,
) -> None:
    """The Fig. 5 sweep's shape: a constant axis and node lists of 1-3 nodes, zipped."""
    f = _sweep(
        tmp_path,
        '"planner.zero_offsets" = [true, true, true]\n'
        '"planner.node_distances" = [[150], [75, 150], [50, 100, 150]]',
        head='mode = "zip"',
    )
    run_sweep(expand(f), tmp_path / "out")
    assert main(["report", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "vs_number_of_nodes.png").is_file()
    assert not (tmp_path / "out" / "vs_planner_zero_offsets.png").exists()


def test_check_fails_on_a_broken_bound_and_survives_a_raising_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = (ROOT / "scenarios" / "smoke" / "s_curve_midlane_lqr.toml").read_text()
    good = good.replace('map = "../../maps', f'map = "{ROOT}/maps')
    (tmp_path / "a_good.toml").write_text(good)
    (tmp_path / "b_tight.toml").write_text(
        good.replace('rms_tracking_error_m = "<= 0.05"', 'rms_tracking_error_m = "<= 1e-9"')
    )
    (tmp_path / "c_raises.toml").write_text(good.replace("[route]", "[route]\nstart = 2590.0"))
    assert main(["check", str(tmp_path)]) == 1
    out = capsys.readouterr()
    assert "a_good.toml: border_violation_ratio = 0 == 0  ok" in out.out
    assert "b_tight.toml: rms_tracking_error_m" in out.err and "breaks <= 1e-09" in out.err
    assert "c_raises.toml: raised ScenarioError" in out.err


@pytest.mark.slow
def test_a_sweep_of_a_traffic_scenario_records_the_traffic_metrics(tmp_path: Path) -> None:
    base = ROOT / "scenarios" / "smoke" / "s_curve_ldm_traffic.toml"
    f = tmp_path / "sweep.toml"
    f.write_text(f'[sweep]\nbase = "{base}"\n[axes]\n"route.duration" = [20.0, 30.0]\n')
    counts = run_sweep(expand(f), tmp_path / "out")
    assert counts["ok"] == 2
    rows = load_rows(tmp_path / "out")
    for col in ("collisions_sumo", "collisions_footprint", "sumo_lateral_mismatch_max_m"):
        assert col in rows.columns and rows[col].notna().all()
    assert (rows.traffic_vehicles_seen > 0).all()


def test_report_draws_heatmaps_over_the_node_pairs_that_vary(tmp_path: Path) -> None:
    """Rows made by hand: the heatmap cell is the mean of its runs' metric."""
    runs = tmp_path / "out" / "runs"
    runs.mkdir(parents=True)
    rms = {(20, 39): 0.01, (20, 60): 0.02, (30, 39): 0.03, (30, 60): 0.04}
    for i, ((near, mid), value) in enumerate(rms.items()):
        row = {
            "key": f"k{i}",
            "axis.planner.node_distances": f"[{near}, {mid}, 137]",
            "status": "ok",
            "error": "",
            "border_violation_ratio": 0.0,
            "min_border_distance_m": 0.5 - value,
            "rms_tracking_error_m": value,
            "max_tracking_error_m": 2 * value,
            "max_lateral_accel_mps2": 1.0,
            "replans": 10,
            "elapsed_s": 0.1,
        }
        pd.DataFrame([row]).to_parquet(runs / f"k{i}.parquet", index=False)
    assert main(["report", str(tmp_path / "out")]) == 0
    out = tmp_path / "out"
    assert (out / "heatmap_rms_tracking_error_m.png").is_file()
    assert (out / "heatmap_min_border_distance_m.png").is_file()
    best = pd.read_csv(out / "best.csv")
    assert best.iloc[0]["rms_tracking_error_m"] == pytest.approx(0.01)
    nodes = np.array([[20, 39, 137], [20, 39, 137], [30, 60, 137]], float)
    xi, xj, grid = node_pair_grid(nodes, np.array([1.0, 3.0, 5.0]), 0, 1)
    np.testing.assert_array_equal(xi, [20, 30])
    np.testing.assert_array_equal(xj, [39, 60])
    np.testing.assert_array_equal(grid, [[2.0, np.nan], [np.nan, 5.0]])


def test_a_second_sweep_into_the_same_folder_is_told_who_holds_it(tmp_path: Path) -> None:
    import json as json_
    import os as os_
    import socket

    from sim.batch.sweep import SweepError

    out = tmp_path / "out"
    out.mkdir()
    holder = {"pid": os_.getppid(), "host": socket.gethostname(), "since": time.time()}
    (out / ".sweep.lock").write_text(json_.dumps(holder))
    f = _sweep(tmp_path, '"planner.period" = [10]')
    with pytest.raises(SweepError, match=rf"another sweep \(pid {holder['pid']} on"):
        run_sweep(expand(f), out)
    # a lock whose process is gone is taken over, and released at the end
    holder["pid"] = 2**22 + 12345
    (out / ".sweep.lock").write_text(json_.dumps(holder))
    assert run_sweep(expand(f), out)["ok"] == 1
    assert not (out / ".sweep.lock").exists()
    # so is one whose process has ended and is not yet reaped (a zombie: a killed
    # command's worker whose new parent has not waited for it yet)
    child = os_.fork()
    if child == 0:
        os_._exit(0)
    try:
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:  # until it is a zombie
            state = Path(f"/proc/{child}/stat").read_text().rpartition(")")[2].split()[0]
            if state == "Z":
                break
            time.sleep(0.01)
        assert state == "Z"
        holder["pid"] = child
        (out / ".sweep.lock").write_text(json_.dumps(holder))
        assert run_sweep(expand(f), out, resume=True)["skipped"] == 1  # taken over
    finally:
        os_.waitpid(child, 0)


def test_a_sweep_with_no_valid_run_fails(tmp_path: Path) -> None:
    f = _sweep(tmp_path, '"planner.node_distances" = [[10, 39, 160]]')
    assert main(["sweep", str(f), "-o", str(tmp_path / "out")]) == 2


@pytest.mark.slow
@pytest.mark.parametrize("group", [False, True], ids=["to the process", "to its group"])
def test_ctrl_c_is_one_line_and_leaves_no_partial_run(tmp_path: Path, group: bool) -> None:
    """SIGINT to the process the shell started (passed on to the command's worker) or to
    its whole process group (as a terminal's Ctrl-C or a CI runner's cancel: the worker
    has it twice, and takes it once): exit 130, one line, no partial run."""
    slow = (ROOT / "scenarios" / "m62_ldm_pure_pursuit.toml").read_text()
    slow = slow.replace('map = "../maps', f'map = "{ROOT}/maps').replace("seed = 0", "dt = 0.01")
    slow = slow.replace("[planner]", "[speed]\nvalue = 2.5\n\n[planner]")
    scen = tmp_path / "slow.toml"  # 40 km at 2.5 m/s and 100 Hz: 1.6 M steps, some seconds
    scen.write_text(slow)
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "sim.cli", "run", str(scen), "-o", str(out)]

    def fresh_signals() -> None:  # as from a shell: SIGINT neither blocked nor ignored
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    proc = subprocess.Popen(
        cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True, preexec_fn=fresh_signals,
        start_new_session=group,
    )  # fmt: skip
    # inside the run: past the interpreter's start (a Ctrl-C there is Python's own, not
    # ldmsim's) once the compiled code's library is loaded in the command's worker (the
    # process's child: sim.config.supervise), then into the 40 km loop (on the compiled
    # path: in a kernel, most likely); a loaded machine takes longer to start
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and proc.poll() is None:
        workers = children.read_text().split() if children.exists() else []
        maps = [Path(f"/proc/{w}/maps") for w in workers]
        if any(m.exists() and "llvmlite" in m.read_text(errors="replace") for m in maps):
            break
        time.sleep(0.05)
    time.sleep(1.5)
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)  # to the process the shell started: passed on
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-2000:]
    assert err.strip().splitlines() == ["ldmsim: interrupted"]
    assert not out.exists() and not list(tmp_path.glob(".run.*"))


def test_rows_are_journalled_then_batched_into_parts_and_read_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sim.batch import sweep
    from sim.batch.sweep import rows

    monkeypatch.setattr(rows, "ROW_BATCH", 3)  # the store reads it at add time
    f = _sweep(tmp_path, '"planner.period" = [10, 20, 30, 40, 50, 60, 70]')
    out = tmp_path / "out"
    assert run_sweep(expand(f), out)["ok"] == 7
    runs = out / "runs"
    parts = sorted(runs.glob("part-*.parquet"))
    assert [len(pd.read_parquet(p)) for p in parts] == [3, 3, 1]  # the last at the end
    assert (runs / "rows.jsonl").read_text() == ""
    rows = load_rows(out)
    assert len(rows) == 7 and rows.key.is_unique
    # a kill between writing a part and emptying the journal, and one in mid-line:
    # every finished row once, the cut line not at all
    journal = runs / "rows.jsonl"
    first = pd.read_parquet(parts[0]).to_dict("records")
    journal.write_text("".join(json.dumps(r) + "\n" for r in first) + '{"key": "cut", "sta')
    again = load_rows(out)
    assert len(again) == 7 and set(again.key) == set(rows.key) == done_keys(out)
    # resume: nothing left to run; the rows already in a part are not written again, and a
    # row finished after the cut line is not swallowed by it
    assert run_sweep(expand(f), out, resume=True) == {"ok": 0, "failed": 0, "skipped": 7}
    assert sum(len(pd.read_parquet(p)) for p in runs.glob("part-*.parquet")) == 7
    store = sweep.RowStore(out)
    assert journal.read_text() == ""  # the cut line is gone
    store.add({"key": "late", "status": "ok"})
    journal.write_text(journal.read_text() + '{"key": "cut again", "sta')  # killed here
    assert "late" in done_keys(out)
    store2 = sweep.RowStore(out)  # a resume after that kill
    store2.add({"key": "later", "status": "ok"})
    assert {"late", "later"} <= done_keys(out)


def test_a_ctrl_c_inside_compiled_code_stops_the_sweep_not_one_failed_row(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sim.run.runner as runner

    def interrupted(*args: object, **kwargs: object) -> None:  # numba's wrapping of SIGINT
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("CPUDispatcher(...) returned a result with an exception set") from exc

    monkeypatch.setattr(runner, "run_scenario", interrupted)
    f = _sweep(tmp_path, '"planner.period" = [10, 20]')
    with pytest.raises(KeyboardInterrupt):
        run_sweep(expand(f), tmp_path / "out")
    assert done_keys(tmp_path / "out") == set()  # no run recorded as failed


@pytest.mark.parametrize("workers", [0, -1, True, 10**8])
def test_workers_are_bounded_before_anything_starts(tmp_path: Path, workers: int) -> None:
    from sim.run.pool import check_workers, max_local_workers

    f = _sweep(tmp_path, '"planner.period" = [10, 20]')
    with pytest.raises(
        SweepError, match=rf"--workers {workers}: allowed 1 to {max_local_workers()}"
    ):
        run_sweep(expand(f), tmp_path / "out", workers=workers)  # never forks them
    check_workers(max_local_workers(), "local")
    check_workers(1024, "dask")
    with pytest.raises(SweepError, match="allowed 1 to 1024 dask workers"):
        check_workers(1025, "dask")

"""The process the shell starts and the command's worker (sim.config.supervise): signals a
process sends are passed on, a kill -9 ends both, and the verdict is the exit code."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _slow_run(tmp_path: Path, stderr: int = subprocess.PIPE) -> subprocess.Popen[str]:
    """`ldmsim run` of the 40 km M62 at 1 m/s and 100 Hz (4 M steps: tens of seconds),
    started."""
    slow = (ROOT / "scenarios" / "m62_ldm_pure_pursuit.toml").read_text()
    slow = slow.replace('map = "../maps', f'map = "{ROOT}/maps').replace("seed = 0", "dt = 0.01")
    slow = slow.replace("[planner]", "[speed]\nvalue = 1.0\n\n[planner]")
    scen = tmp_path / "slow.toml"
    scen.write_text(slow)
    cmd = [sys.executable, "-m", "sim.cli", "run", str(scen), "-o", str(tmp_path / "run")]
    return subprocess.Popen(cmd, cwd=ROOT, stderr=stderr, text=True)


def _worker(proc: subprocess.Popen[str]) -> int:
    """The pid of the command's worker, once it runs (the process's one child)."""
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        pids = children.read_text().split() if children.exists() else []
        if pids:
            return int(pids[0])
        time.sleep(0.02)
    raise AssertionError("no worker started")


def _gone(pid: int, within: float) -> bool:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
        except OSError:
            return True
        if state in ("Z", "X"):
            return True
        time.sleep(0.02)
    return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc and prctl")
def test_a_kill_9_of_the_process_ends_its_worker(tmp_path: Path) -> None:
    """SIGKILL cannot be passed on: the worker ends with its parent (it ran on alone)."""
    proc = _slow_run(tmp_path, stderr=subprocess.DEVNULL)  # no pipe the worker holds open
    worker = _worker(proc)
    time.sleep(0.5)
    assert not _gone(worker, within=0.0)
    proc.kill()
    proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert _gone(worker, within=2.0)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_a_sigterm_is_passed_on_and_said_in_the_exit_code(tmp_path: Path) -> None:
    """A CI job's timeout (SIGTERM to the process it started) ends the command's worker;
    the exit code says the signal (128 + 15), no line blames a plugin, no run is left."""
    proc = _slow_run(tmp_path)
    worker = _worker(proc)
    time.sleep(1.0)
    proc.terminate()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err[-600:]
    assert "no verdict" not in err
    assert _gone(worker, within=10.0)
    assert not (tmp_path / "run").exists()

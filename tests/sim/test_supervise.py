"""The process the shell starts and the command's worker (sim.config.supervise): signals a
process sends are passed on, a kill -9 ends both, and the verdict is the exit code."""

from __future__ import annotations

import os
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


def _ldmsim(*args: str, **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "sim.cli", *args], cwd=ROOT, text=True,
                          capture_output=True, timeout=300, **kw)  # type: ignore[call-overload]


def test_a_launcher_that_ignores_sigchld_still_gets_the_verdict() -> None:
    """SIGCHLD ignored by whoever started ldmsim (it survives exec) let the kernel reap the
    worker unseen, and the waiting process hung; it waits for its worker as before now."""

    def ignoring() -> None:
        signal.signal(signal.SIGCHLD, signal.SIG_IGN)

    done = _ldmsim("--version", preexec_fn=ignoring)
    assert done.returncode == 0 and "ldmsim" in done.stdout, done.stderr


def test_output_that_cannot_be_written_is_exit_120() -> None:
    """`ldmsim --help > /dev/full`: the interpreter's exit code for output it could not
    write (buffered output, the default), through the worker too."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "sim.cli", "--help"], cwd=ROOT, env=env,
                              stdout=full, stderr=subprocess.PIPE, text=True,
                              timeout=120)  # fmt: skip
    assert done.returncode == 120, done.stderr[-400:]


def test_someone_elses_thread_and_exit_handlers_end_as_they_would(tmp_path: Path) -> None:
    """A plugin module's non-daemon thread still running when a run succeeds, and its exit
    handler: the interpreter's exit waits for the thread and runs the handler, in the
    worker as in a process of its own (the worker had ended at once, losing both)."""
    (tmp_path / "lingers.py").write_text(
        "import atexit, threading, time\n"
        f"from pathlib import Path\nout = Path({str(tmp_path)!r})\n"
        "atexit.register(lambda: (out / 'handler_ran').write_text('yes'))\n"
        "def late():\n    time.sleep(3.0)\n    (out / 'thread_ended').write_text('yes')\n"
        "threading.Thread(target=late).start()\n"
        "from tests.sim.run.plugin_cases import Exits as Planner\n"
    )
    scen = (ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml").read_text()
    scen = scen.replace("../../maps", str(ROOT / "maps")).replace("period = 30\n", "")
    scen = scen.replace('kind = "midlane"', 'kind = "python"\nentry = "lingers:Planner"\n'
                        'options = { how = "none" }')  # fmt: skip
    f = tmp_path / "s.toml"
    f.write_text(scen)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)]),
           "LDMSIM_SUPERVISE": "1"}  # fmt: skip
    done = _ldmsim("-q", "run", str(f), "-o", str(tmp_path / "run"), env=env)
    assert done.returncode == 0, done.stderr[-800:]
    assert (tmp_path / "thread_ended").exists() and (tmp_path / "handler_ran").exists()


def test_a_reader_that_goes_away_ends_the_command_quietly() -> None:
    """`ldmsim check ... | head -1`: the reader gone was "ldmsim: error: Broken pipe", exit
    2 (a user's error); it is the command's end without a word, 141 (128 + SIGPIPE, as
    `git log | head` ends), and never a pass."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim.cli", "check", str(ROOT / "scenarios" / "smoke")],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stdout is not None and proc.stderr is not None
    assert proc.stdout.readline()  # the first scenario's line, then no reader
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=300) == 141, err[-600:]
    assert "error" not in err


CLEAN_UP = """
import os, signal, sys, time
from sim.config.errors import watch_interrupts
watch_interrupts()
try:
    try:
        os.kill(os.getpid(), signal.SIGINT)  # a group's SIGINT: the worker's own
        time.sleep(5.0)
    finally:
        # ... and the one its parent passes on, a moment later: in the clean-up
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(100):  # the run's clean-up (its staging folder removed)
            time.sleep(0.001)
        print("cleaned up", flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
"""


def test_one_ctrl_c_delivered_twice_interrupts_once_and_its_clean_up_finishes() -> None:
    """A CI runner's cancel signals the whole process group: the command's worker has the
    SIGINT twice (its own, and its parent's passed on). The second, straight after the
    first, would interrupt the first one's clean-up (a run's staging folder was left
    behind, found in CI): it is the same Ctrl-C, taken once."""
    out = subprocess.run(
        [sys.executable, "-c", CLEAN_UP], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert out.stdout.split() == ["cleaned", "up", "interrupted"], out.stderr[-2000:]


def test_a_second_ctrl_c_later_still_interrupts() -> None:
    """A Ctrl-C pressed again a moment later (a clean-up that hangs) interrupts again."""
    from sim.config.errors import SAME_INTERRUPT

    script = CLEAN_UP.replace(
        "        os.kill(os.getpid(), signal.SIGINT)\n        for",
        f"        time.sleep({SAME_INTERRUPT} + 0.2)\n        os.kill(os.getpid(), signal.SIGINT)\n"
        "        for",
    )
    assert script != CLEAN_UP
    out = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert out.stdout.split() == ["interrupted"], out.stderr[-2000:]

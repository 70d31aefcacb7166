"""The README runs as written: its "Test your planner" blocks (the module, the scenario
and the commands, each marked ``<!-- readme-test: NAME -->``) are written where it says,
into a copy of the repository's layout (the maps it names, linked), and its commands run
as a user would type them, through a shell with the installed ``ldmsim``."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MARKED = re.compile(r"<!-- readme-test: (?P<name>[^ ]+) -->\n```[a-z]*\n(?P<body>.*?)```", re.S)


def blocks() -> dict[str, str]:
    return {m["name"]: m["body"] for m in MARKED.finditer((ROOT / "README.md").read_text())}


def test_the_readme_marks_the_blocks_it_is_tested_by() -> None:
    assert set(blocks()) >= {"my_planner.py", "my_scenario.toml", "commands"}


def test_test_your_planner_runs_as_written(tmp_path: Path) -> None:
    """The module and the scenario written where the README says (the repository's folder:
    here a fresh one holding its maps), then each command line run by a shell."""
    found = blocks()
    (tmp_path / "maps").symlink_to(ROOT / "maps")
    for name in ("my_planner.py", "my_scenario.toml"):
        (tmp_path / name).write_text(found[name])
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    env.pop("PYTHONPATH", None)
    for line in found["commands"].strip().splitlines():
        done = subprocess.run(line, shell=True, cwd=tmp_path, env=env, capture_output=True,
                              text=True, timeout=300)  # fmt: skip
        assert done.returncode == 0, (line, done.stdout[-800:], done.stderr[-800:])
    assert (tmp_path / "runs" / "mine" / "metrics.json").is_file()
    junit = (tmp_path / "results" / "mine.xml").read_text()
    assert 'failures="0"' in junit and 'errors="0"' in junit
    words = shlex.split(found["commands"].splitlines()[0])
    assert words[:3] == ["PYTHONPATH=.", "ldmsim", "run"]


@pytest.mark.parametrize(
    "line",
    [
        "ldmsim show scenarios/m62_ldm_pure_pursuit.toml --set 'planner.path=\"g2\"'",
        'ldmsim check scenarios/smoke/ -k "ldm and not traffic" -x',
    ],
)
def test_other_readme_commands_run_as_written(line: str) -> None:
    """Commands of the README's command-line section that run in seconds."""
    readme = (ROOT / "README.md").read_text()
    assert line in readme
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    done = subprocess.run(line, shell=True, cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert done.returncode == 0, (line, done.stdout[-800:], done.stderr[-800:])


@pytest.mark.slow
def test_the_sbft_commands_run_as_written(tmp_path: Path) -> None:
    """The README's SBFT block, line by line, from a folder holding the examples (the
    generated test 2 is valid: with --seed 1 the run repeats)."""
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    env["PYTHONPATH"] = str(ROOT)  # examples/frenetic_ldmsim.py imports sim from the checkout
    text = blocks()["sbft-commands"].replace("\\\n", " ")
    for line in text.strip().splitlines():
        done = subprocess.run(line.split("#")[0], shell=True, cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=600)  # fmt: skip
        assert done.returncode == 0, (line, done.stdout[-800:], done.stderr[-800:])
    replay = (tmp_path / "replay.json").read_text()
    assert '"test_outcome": "PASS"' in replay
    assert (tmp_path / "out" / "frenetic" / "history.csv").is_file()

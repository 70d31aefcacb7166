"""A non-editable install works from another folder: maps and scenarios are package data."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


DATA = ("maps", "scenarios")


def test_packages_are_found_and_the_data_ships_by_globs() -> None:
    """pyproject lists no package by hand; setup.py finds every code package and every
    data folder, and pyproject's data globs match every shipped file (a new map needs no
    edit anywhere)."""
    import runpy

    setup = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert "packages" not in setup
    found = runpy.run_path(str(ROOT / "setup.py"), run_name="setup")["packages"]()
    code = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for top in ("sim", "planner", "controllers")
        for p in (ROOT / top).rglob("__init__.py")
    }
    assert code <= set(found) and "sim.report.templates" in found
    folders = {
        "ldmsim_data." + ".".join(p.relative_to(ROOT).parts)
        for top in DATA
        for p in [ROOT / top, *(ROOT / top).rglob("*")]
        if p.is_dir() and "__pycache__" not in p.parts
    }
    assert folders <= set(found)
    globs = setup["package-data"]["*"]
    for d in DATA:
        files = [p for p in (ROOT / d).rglob("*") if p.is_file() and "__pycache__" not in p.parts]
        missed = [p for p in files if not any(p.match(g) for g in globs)]
        assert files and not missed, missed


@pytest.mark.slow
def test_pip_install_then_run_gym_and_demo_from_another_folder(tmp_path: Path) -> None:
    site = tmp_path / "site"
    built = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-v",
         "--no-build-isolation", "--target", str(site), str(ROOT)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    # a clean install: the project's own metadata draws no warning from setuptools
    for warning in ("SetuptoolsDeprecationWarning", "BuildBackendWarning", "License classifiers"):
        assert warning not in built.stdout + built.stderr, warning
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site), "MPLBACKEND": "Agg"}
    env.pop("LDMSIM_DATA", None)

    def py(*args: str) -> str:
        done = subprocess.run(
            [sys.executable, *args], cwd=elsewhere, env=env, capture_output=True, text=True
        )
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout

    out = py(
        "-c",
        "import sim, gymnasium as gym\n"
        "print(sim.__file__)\n"
        "env = gym.make('sim.ecosystem.gym_env:ldmsim/SCurve-v0')\n"
        "obs, _ = env.reset(seed=0)\n"
        "obs, r, term, trunc, _ = env.step(env.action_space.sample() * 0)\n"
        "print(obs.shape, term)\n",
    )
    assert str(site) in out.splitlines()[0]  # the installed copy, not this checkout
    for d in DATA:  # every shipped map and scenario file is in the installed copy
        shipped = {
            p.relative_to(ROOT / d)
            for p in (ROOT / d).rglob("*")
            if p.is_file() and "__pycache__" not in p.parts
        }
        there = site / "ldmsim_data" / d
        installed = {p.relative_to(there) for p in there.rglob("*") if p.is_file()}
        assert shipped <= installed, sorted(map(str, shipped - installed))[:5]
    assert "(18,) False" in out
    scenario = site / "ldmsim_data" / "scenarios" / "smoke" / "s_curve_ldm_pure_pursuit.toml"
    py("-m", "sim.cli", "run", str(scenario), "-o", "run")
    assert (elsewhere / "run" / "metrics.json").is_file()
    # the demo's steps, on the installed Main Road 62
    py(
        "-m",
        "sim.cli",
        "map",
        "show",
        str(site / "ldmsim_data/maps/m62/m62.net.xml"),
        "-o",
        "m.png",
    )
    py("-m", "sim.cli", "drivers", "generate", "--count", "2", "-o", "drivers")
    py("-m", "sim.cli", "evaluate", "--drivers", "drivers", "-o", "paper", "--workers", "1")
    assert (elsewhere / "paper" / "report.html").is_file()

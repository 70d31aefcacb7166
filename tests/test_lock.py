"""requirements.lock: exact versions that satisfy pyproject.toml's ranges, closed under
their own requirements, and the ones this environment runs (``make test`` installs them).

``make test-latest`` runs the tests on the newest releases instead, with
``LDMSIM_UNLOCKED=1``: there only the lock's own checks hold.
"""

from __future__ import annotations

import os
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"


def locked() -> dict[str, Version]:
    """The lock's pins, by canonical name; every line a comment or ``name==version``."""
    pins: dict[str, Version] = {}
    for n, line in enumerate(LOCK.read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        name, sep, version = line.partition("==")
        assert sep and version, f"{LOCK.name}:{n}: {line!r} is not name==version"
        pins[canonicalize_name(name)] = Version(version)
    return pins


def declared() -> list[Requirement]:
    """pyproject.toml's runtime and dev requirements."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    texts = project["dependencies"] + project["optional-dependencies"]["dev"]
    return [Requirement(r) for r in texts]


def test_the_lock_pins_every_declared_requirement_within_its_range() -> None:
    pins = locked()
    for req in declared():
        if req.marker is not None and not req.marker.evaluate():
            continue
        name = canonicalize_name(req.name)
        assert name in pins, f"{req} is not in {LOCK.name}: run make lock"
        assert req.specifier.contains(pins[name], prereleases=True), (
            f"{LOCK.name} pins {name}=={pins[name]}, outside pyproject's {req}: run make lock"
        )


def test_the_lock_is_closed_under_its_packages_requirements() -> None:
    """Every requirement of a locked package (as installed here at the locked version) is
    locked too, at a version it accepts: the lock alone fixes the whole environment."""
    pins = locked()
    checked = 0
    for name, version in pins.items():
        try:
            dist = metadata.distribution(name)
        except metadata.PackageNotFoundError:
            continue
        if Version(dist.version) != version:
            continue  # make test-latest: a newer release may need other things
        checked += 1
        for text in dist.requires or []:
            req = Requirement(text)
            if req.marker is not None and not req.marker.evaluate({"extra": ""}):
                continue
            dep = canonicalize_name(req.name)
            assert dep in pins, f"{name}=={version} needs {req}, which {LOCK.name} lacks"
            assert req.specifier.contains(pins[dep], prereleases=True), (
                f"{name}=={version} needs {req}; {LOCK.name} pins {dep}=={pins[dep]}"
            )
    assert checked >= len(declared())


@pytest.mark.skipif(os.environ.get("LDMSIM_UNLOCKED") == "1", reason="make test-latest")
def test_this_environment_runs_the_locked_versions() -> None:
    """A venv that drifted from the lock (a package upgraded by hand) is named, not tested
    as if it were what CI installs."""
    drift = []
    for name, version in locked().items():
        try:
            have = Version(metadata.version(name))
        except metadata.PackageNotFoundError:
            continue  # another platform's package, or one pip would not install here
        if have != version:
            drift.append(f"{name} {have} (locked {version})")
    assert not drift, f"installed beside {LOCK.name}: {', '.join(drift)}; run make test"

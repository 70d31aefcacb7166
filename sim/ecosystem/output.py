"""Writing an export or an import all at once: into a hidden folder beside the target,
moved into place when everything is written, removed when anything fails. A target that
exists already is refused unless ``force`` (then replaced). So an interrupted or failed
export leaves nothing half-written, and an old result is never mixed with a new one."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sim.config.errors import UserError


def check_target(target: Path, force: bool, what: str = "-o") -> None:
    """Refuse an existing ``target`` without ``force`` (before any work is done)."""
    if target.exists() and not force:
        kind = "folder" if target.is_dir() else "file"
        raise UserError(f"{target}: the {kind} exists ({what}); give --force to replace it")
    target.parent.mkdir(parents=True, exist_ok=True)


@contextmanager
def staged_folder(target: Path, force: bool) -> Iterator[Path]:
    """A fresh folder to write the result into; on success it becomes ``target``."""
    check_target(target, force)
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    _usual_mode(stage)
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    _replace(stage, target)


@contextmanager
def staged_file(target: Path, force: bool) -> Iterator[Path]:
    """A path to write one file to (in a hidden folder beside ``target``); on success the
    file becomes ``target``."""
    check_target(target, force)
    if target.is_dir():
        raise UserError(f"{target}: is a folder; -o names the file to write here")
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        yield stage / target.name
        os.replace(stage / target.name, target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _usual_mode(folder: Path) -> None:
    """A folder's mode as ``mkdir`` would give it (``mkdtemp`` makes it private)."""
    mask = os.umask(0)
    os.umask(mask)
    folder.chmod(0o777 & ~mask)


def _replace(stage: Path, target: Path) -> None:
    if target.is_dir():
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old.", dir=target.parent))
        os.replace(target, old / target.name)
        os.replace(stage, target)
        shutil.rmtree(old, ignore_errors=True)
    else:
        if target.exists():
            target.unlink()
        os.replace(stage, target)

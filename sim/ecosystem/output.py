"""Writing an export or an import all at once: into a hidden folder beside the target,
moved into place when everything is written, removed when anything fails. So an
interrupted or failed export leaves nothing half-written (folders it had to create for
``-o`` included), and an old result is never mixed with a new one.

A target that exists is refused unless ``force``. Even then, ``force`` replaces only what
an earlier run of the same command wrote: a folder is replaced whole only if it holds
nothing but such files (``ours``); a folder that also holds anything else (the source, a
run, a user's notes) is refused, and so are the current folder and the source itself.
An import into an existing folder (``merge``) replaces just its own files there.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from sim.config.errors import UserError

Ours = Callable[[Path], bool]  # whether a file in a target folder is one the command writes


def _within(a: Path, b: Path) -> bool:
    """Whether ``a`` is ``b`` or inside it."""
    a, b = a.resolve(), b.resolve()
    return a == b or b in a.parents


MARKER = ".ldmsim-export"  # in a folder an export wrote: --force may replace it whole


def written_by(target: Path, mark: str) -> bool:
    """Whether the file ``target`` carries ``mark`` in its first 4 kB (the exports' own:
    CommonRoad's ``source="ldmsim export commonroad ...``)."""
    try:
        with target.open("rb") as f:
            return mark.encode() in f.read(4096)
    except OSError:
        return False


def _marked(target: Path, mark: str | Ours) -> bool:
    return written_by(target, mark) if isinstance(mark, str) else mark(target)


def refuse_inputs(target: Path, inputs: Sequence[Path]) -> None:
    """Refuse ``target`` where it is, holds or lies in one of the source's own files (its
    net, its map files, the scenario): ``--force`` never replaces what the export reads.
    Paths are compared resolved (a symlinked folder is the folder it names)."""
    for p in inputs:
        if p.exists() and (_within(p, target) or _within(target, p)):
            raise UserError(
                f"{target}: -o is, holds or lies in {p}, a file the source uses; write elsewhere"
            )


def check_target(
    target: Path, force: bool, source: Path | None = None, ours: Ours | None = None,
    mark: str | Ours | None = None,
) -> None:  # fmt: skip
    """Refuse ``target`` before any work is done (the module docstring). ``mark``: what an
    earlier export of this kind wrote into its file, or a test of such a file (--force
    replaces only such a file); ``ours``: for a folder, the files it may hold (and the
    folder must hold ``MARKER``)."""
    if source is not None and (_within(source, target) or _within(target, source)):
        raise UserError(f"{target}: -o is, holds or lies in the source {source}; write elsewhere")
    if _within(Path.cwd(), target):
        raise UserError(f"{target}: -o is the current folder (or holds it); write elsewhere")
    if not target.exists():
        return
    kind = "folder" if target.is_dir() else "file"
    if not force:
        raise UserError(f"{target}: the {kind} exists (-o); give --force to replace it")
    if ours is None and mark is None:  # nothing to know an earlier export by: keep it
        raise UserError(f"{target}: the {kind} exists, and --force replaces only an earlier "
                        "export it can tell; write elsewhere")  # fmt: skip
    foreign = mark is not None and not _marked(target, mark)
    if not target.is_dir() and (ours is not None or foreign):
        what = "a folder an earlier export wrote" if ours is not None else "an earlier export"
        raise UserError(
            f"{target}: --force replaces {what}, and this file is not one; write elsewhere"
        )
    if target.is_dir() and ours is not None:
        other = sorted(p.name for p in target.iterdir() if not ours(p) and p.name != MARKER)
        if other:
            raise UserError(
                f"{target}: --force replaces an earlier export, but the folder also holds "
                f"{', '.join(other[:3])}{' ...' if len(other) > 3 else ''}; write elsewhere"
            )
        if any(target.iterdir()) and not (target / MARKER).is_file():
            raise UserError(
                f"{target}: --force replaces a folder an earlier export wrote (it holds "
                f"{MARKER}), and this one is not; write elsewhere"
            )


def _make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; the ones created, deepest first."""
    made = []
    p = folder
    while not p.exists():
        made.append(p)
        p = p.parent
    folder.mkdir(parents=True, exist_ok=True)
    return made


def _remove_made(made: list[Path]) -> None:
    for p in made:  # deepest first; only if still empty
        try:
            p.rmdir()
        except OSError:
            break


@contextmanager
def staged_folder(
    target: Path,
    force: bool,
    source: Path | None = None,
    ours: Ours | None = None,
    merge: bool = False,
) -> Iterator[Path]:
    """A fresh folder to write the result into; on success it becomes ``target`` (with
    ``merge``, its files are moved into ``target``, replacing only those)."""
    if not merge:
        check_target(target, force, source, ours)
    made = _make_parents(target.parent)
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    _usual_mode(stage)
    try:
        yield stage
        if merge and target.is_dir():
            existing = [target / p.name for p in stage.iterdir() if (target / p.name).exists()]
            if existing and not force:
                raise UserError(
                    f"{target}: already holds {existing[0].name}; give --force to replace it"
                )
            for p in sorted(stage.iterdir()):
                os.replace(p, target / p.name)
        else:
            _replace(stage, target)
    except BaseException:
        _remove_made(made)
        raise
    finally:
        shutil.rmtree(stage, ignore_errors=True)


@contextmanager
def staged_file(
    target: Path, force: bool, source: Path | None = None, mark: str | Ours | None = None
) -> Iterator[Path]:
    """A path to write one file to (in a hidden folder beside ``target``); on success the
    file becomes ``target``; ``mark``: what an earlier export of it holds (``--force``
    replaces only such a file)."""
    if target.is_dir():
        raise UserError(f"{target}: is a folder; -o names the file to write here")
    check_target(target, force, source, mark=mark)
    made = _make_parents(target.parent)
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        yield stage / target.name
        os.replace(stage / target.name, target)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        _remove_made(made)
        raise
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _usual_mode(folder: Path) -> None:
    """A folder's mode as ``mkdir`` would give it (``mkdtemp`` makes it private)."""
    mask = os.umask(0)
    os.umask(mask)
    folder.chmod(0o777 & ~mask)


def _replace(stage: Path, target: Path) -> None:
    if not target.is_dir():
        if target.exists():
            target.unlink()
        os.replace(stage, target)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old.", dir=target.parent))
    try:
        os.replace(target, old / target.name)
    except BaseException:
        old.rmdir()
        raise
    try:
        os.replace(stage, target)
    except BaseException:
        os.replace(old / target.name, target)  # the earlier export back where it was
        shutil.rmtree(old, ignore_errors=True)
        raise
    shutil.rmtree(old, ignore_errors=True)


def schema_errors(path: Path, xsd: Path) -> list[str]:
    """What ``xsd`` (lxml) finds wrong with the XML file ``path`` (empty: valid)."""
    from lxml import etree

    schema = etree.XMLSchema(etree.parse(str(xsd)))
    if schema.validate(etree.parse(str(path))):
        return []
    return [f"line {e.line}: {e.message}" for e in schema.error_log]

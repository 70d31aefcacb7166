"""netconvert, bounded: where its binary is, a run of it with a wall-time and a memory
limit, its own error line, and the import of an OpenDRIVE or OpenStreetMap file
(``ldmsim map import``) that runs it."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from sim.config.errors import MapError
from sim.mapbuild.opendrive_checks import check_xodr


def netconvert_binary() -> str:
    """Path of netconvert: from the eclipse-sumo package, else SUMO_HOME, else PATH."""
    try:
        import sumo

        candidate = Path(sumo.SUMO_HOME) / "bin" / "netconvert"
        if candidate.exists():
            return str(candidate)
    except ImportError:
        pass
    home = os.environ.get("SUMO_HOME")
    if home and (Path(home) / "bin" / "netconvert").exists():
        return str(Path(home) / "bin" / "netconvert")
    found = shutil.which("netconvert")
    if not found:
        raise MapError("netconvert not found: install eclipse-sumo (pip) or set SUMO_HOME")
    return found


NETCONVERT_TIMEOUT = 120.0  # [s] a rural road takes seconds; a broken file can take minutes
NETCONVERT_MEMORY = 4 << 30  # [bytes] of address space (a NaN geometry took 12.6 GB)


def _limit_memory() -> None:  # in the child, before netconvert starts
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (NETCONVERT_MEMORY, NETCONVERT_MEMORY))


def run_netconvert(cmd: list[str], source: Path) -> subprocess.CompletedProcess[str]:
    """netconvert on ``source``, bounded: ``NETCONVERT_TIMEOUT`` of wall time and
    ``NETCONVERT_MEMORY`` of address space (a ``MapError`` naming the file beyond either)."""
    import sys

    limit = _limit_memory if sys.platform.startswith("linux") else None
    try:
        proc = subprocess.run(
            cmd, capture_output=True, text=True, check=False, timeout=NETCONVERT_TIMEOUT,
            preexec_fn=limit,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        raise MapError(
            f"netconvert on {source} ran past {NETCONVERT_TIMEOUT:g} s and was stopped: "
            "check the file's geometry (a NaN or a huge value)"
        ) from None
    if proc.returncode != 0 and "bad_alloc" in (proc.stdout + proc.stderr):
        raise MapError(
            f"netconvert on {source} ran out of its {NETCONVERT_MEMORY >> 30} GiB: check the "
            "file's geometry (a NaN or a huge value)"
        )
    return proc


def netconvert_error(proc: subprocess.CompletedProcess[str]) -> str:
    """netconvert's own error line (its first ``Error:``), not its closing Quitting line."""
    lines = [ln.strip() for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("Error:")]
    if errors:
        return errors[0]
    useful = [ln for ln in lines if not ln.startswith("Quitting")]
    return useful[-1] if useful else (lines[-1] if lines else "no output")


IMPORT_OPTIONS = {
    # OpenDRIVE: the driving lanes, curves sampled every metre
    ".xodr": ["--opendrive.curve-resolution", "1.0"],
    # OpenStreetMap: roads for cars only, joined junctions, no U-turns
    ".osm": [
        "--keep-edges.by-vclass",
        "passenger",
        "--junctions.join",
        "true",
        "--geometry.remove",
        "true",
        "--roundabouts.guess",
        "true",
        "--ramps.guess",
        "true",
    ],
}


def import_net(
    source: str | Path, folder: str | Path, notes: list[str] | None = None, force: bool = False
) -> Path:
    """Convert an OpenDRIVE (``.xodr``) or OpenStreetMap (``.osm``) file to a SUMO net in
    ``folder`` with netconvert; returns the net. No metadata is needed to drive it. What
    the conversion will leave out that the user may expect (a driving lane too narrow for
    a car) is appended to ``notes``. A net of that name in ``folder`` is replaced only with
    ``force``, and only by a whole one (netconvert writes beside it, then it is moved)."""
    src = Path(source)
    if not src.is_file():
        raise MapError(f"{src}: file not found")
    kind = src.suffix.lower()
    if kind not in IMPORT_OPTIONS:
        raise MapError(
            f"{src}: map import reads OpenDRIVE (.xodr), OpenStreetMap (.osm) and CommonRoad "
            f"scenarios (.xml whose root is <commonRoad>); the suffix says {kind or 'nothing'}"
            + (
                " (a SUMO net needs no import: name it in route.map)"
                if src.name.endswith(".net.xml")
                else ""
            )
        )
    if kind == ".xodr":
        said = check_xodr(src)
        if notes is not None:
            notes += said
    root = Path(folder)
    if root.exists() and not root.is_dir():
        raise MapError(f"-o {root}: is a file; -o names the folder for the net")
    net = root / f"{src.stem}.net.xml"
    if net.exists() and not force:
        raise MapError(f"-o {root}: already holds {net.name}; give --force to replace it")
    root.mkdir(parents=True, exist_ok=True)
    part = root / f".{net.name}.{os.getpid()}.part"
    flag = "--opendrive-files" if kind == ".xodr" else "--osm-files"
    cmd = [netconvert_binary(), flag, str(src), "--output-file", str(part), *IMPORT_OPTIONS[kind]]
    cmd += ["--no-turnarounds", "true", "--precision", "6"]
    try:
        proc = run_netconvert(cmd, src)
        if proc.returncode != 0 or not part.is_file():
            raise MapError(f"netconvert could not read {src}: {netconvert_error(proc)}")
        os.replace(part, net)
    finally:
        part.unlink(missing_ok=True)
    return net

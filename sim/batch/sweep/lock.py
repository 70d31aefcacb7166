"""A batch folder's lock (``<out>/.sweep.lock``): one sweep or search writes into a folder
at a time; a lock whose process is gone is taken over."""

from __future__ import annotations

import contextlib
import json
import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path

from sim.config.errors import SweepError


@contextlib.contextmanager
def folder_lock(out_dir: Path, what: str = "sweep") -> Iterator[None]:
    """``<out>/.sweep.lock`` while a sweep (or a search) runs: a second one into the folder
    says who holds it; a lock whose process is gone is taken over."""
    lock = out_dir / ".sweep.lock"
    me = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.time()}
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                holder = json.loads(lock.read_text())
            except (OSError, ValueError):
                holder = {}
            pid, host = holder.get("pid"), holder.get("host")
            alive = host == me["host"] and isinstance(pid, int) and _alive(pid, PATIENCE)
            if alive or (host and host != me["host"]):
                since = time.strftime("%H:%M:%S", time.localtime(holder.get("since", 0)))
                raise SweepError(
                    f"{out_dir}: another {what} (pid {pid} on {host}, since {since}) is writing "
                    "here; wait for it or use another -o"
                ) from None
            lock.unlink(missing_ok=True)  # its process is gone
            continue
        with os.fdopen(fd, "w") as f:
            json.dump(me, f)
        break
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)


#: [s] how long a lock's process may take to end (one killed a moment ago) before the
#: folder is taken for someone else's: a ``kill -9`` of an ldmsim command ends its worker
#: (sim.config.supervise) a little after the process the shell waited for
PATIENCE = 2.0


def _alive(pid: int, patience: float = 0.0) -> bool:
    """Whether process ``pid`` still runs (a zombie, ended but not yet reaped, does not),
    asked again for up to ``patience`` seconds while it does."""
    deadline = time.monotonic() + patience
    while _running(pid):
        if time.monotonic() >= deadline:
            return True
        time.sleep(0.05)
    return False


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # Linux: the state after the command's name; Z (zombie) or X (dead) ended
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rpartition(")")[2].split()[:1] not in (["Z"], ["X"])

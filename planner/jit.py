"""ldmsim's kernels in two tiers: compiled by numba, or their Python source run as it is.

Every kernel is a plain Python function numba can compile (the functions other kernels
call are ``register_jitable``, the ones Python calls are wrapped by :func:`kernel`).
Compiling them is what a machine's first run pays (seconds per kernel, about 10 s for a
run of the paper's LDM); run as Python, the same functions give the same numbers to the
bit (``tests/test_jit.py`` runs every shipped smoke scenario in both tiers and compares
every recorded value), slower per step but with nothing to compile. Two roundings differ
between CPython and numba, and kernels avoid both (a test reads their source):
``math.hypot`` (:func:`planner.kernels.hypot`) and ``**`` with an integer exponent
(:func:`planner.kernels.square`). The tiers agree on values that stay finite; a kernel
that divides by zero or makes an int of NaN raises compiled (``ZeroDivisionError``, or an
index of no meaning) where interpreted carries inf or NaN on (numpy's scalars).

The tier (``LDMSIM_JIT``):

- ``auto`` (the default): compiled where this source's kernels are compiled on this
  machine (:func:`planner.numba_cache.kernel_folder` holds :data:`READY`). Where they are
  not, the run is interpreted, and a process in the background compiles them into that
  folder (``python -m sim.run.warmup``, its log ``compile.log`` beside them; one at a
  time, under ``compiling.lock``); each later run, in this process too (a batch), checks
  again, so a batch goes compiled the moment they are ready. A background compile that
  failed (:data:`FAILED`), one that cannot be started, or :data:`MAX_ATTEMPTS` that died
  without a word leave the runs to compile in the foreground, as numba does.
- ``compiled``: always compiled; what is not cached compiles in the foreground on first
  use (``ldmsim compile``, the benchmarks and the tests run so, and a sweep, a search
  and ``evaluate`` where ``LDMSIM_JIT`` is unset: ``sim.cli.common.compile_notice``).
- ``interpreted``: never compiled.

A short run gains most: the smoke S-curve, 1,960 steps, runs interpreted in the time a
compiled one takes to load its cached kernels (``bench/startup.py``: a first run 0.1-0.3 s
beyond a warm one). A 40 km run interpreted takes some 6 s against 0.64 s compiled (the
whole process); the background compile (15-30 s) is ready long before a batch is done.
"""

from __future__ import annotations

import fcntl
import functools
import importlib.abc
import importlib.util
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

import numba

from planner.errors import JitModeError
from planner.numba_cache import kernel_folder, steer

steer()  # numba's cache keyed by the kernels' sources, before any kernel is made

F = TypeVar("F", bound=Callable[..., Any])
MODES = ("auto", "compiled", "interpreted")
READY = "READY"  # written by the compile of the kernels the shipped scenarios use
FAILED = "FAILED"  # written by a background compile that failed (its traceback)
LOCK = "compiling.lock"
LOG = "compile.log"
#: the background compile (a module of ``sim``: this package starts it, never imports it)
WARMUP = ("-m", "sim.run.warmup")


class Kernel:
    """A kernel callable from Python: ``fn`` compiled (``compiled``, numba's dispatcher,
    cached on disk) or ``fn`` itself (``py_func``), as the tier says (:func:`use`).

    Each kernel is an instance of a class of its own whose ``__call__`` is the tier's
    function itself (:meth:`call_with`): a call costs no Python frame of ours (a wrapper
    method's cost 0.3 us a call of the loop's kernel, 32 arguments)."""

    py_func: Callable[..., Any]
    compiled: Callable[..., Any]

    def __new__(cls, fn: Callable[..., Any], py_func: Callable[..., Any] | None = None) -> Kernel:
        own = type(f"Kernel_{fn.__name__}", (cls,), {"__call__": staticmethod(fn)})
        return object.__new__(own)

    def __init__(self, fn: Callable[..., Any], py_func: Callable[..., Any] | None = None) -> None:
        """``py_func``: the interpreted tier's function, where it is not ``fn`` (a kernel
        whose calls differ: :func:`sim.run.replans.replan_kernel`)."""
        self.py_func = fn if py_func is None else py_func
        self.compiled = numba.njit(cache=True)(fn)
        functools.update_wrapper(self, fn)
        decided = _state["tier"]
        self.call_with(
            self._first
            if decided is None
            else self.compiled if decided == "compiled" else self.py_func
        )
        _KERNELS.append(self)

    def call_with(self, f: Callable[..., Any]) -> None:
        """Calls of this kernel go to ``f`` from now on."""
        type(self).__call__ = staticmethod(f)  # type: ignore[method-assign]

    @property
    def call(self) -> Callable[..., Any]:
        """The function a call of this kernel goes to."""
        return type(self).__dict__["__call__"].__func__  # type: ignore[no-any-return]

    def _first(self, *args: Any) -> Any:
        refresh()  # the first call of any kernel decides the tier, and sets every kernel's
        return self.call(*args)

    def __call__(self, *args: Any) -> Any:  # replaced in each kernel's own class
        return self.call(*args)

    #: how a copy is made in another process: this kernel again from its function (set
    #: otherwise where the function is not importable by name: sim.run.held.held_kernel)
    rebuild: tuple[Callable[..., Any], tuple[Any, ...]] | None = None

    def __reduce__(self) -> tuple[Callable[..., Any], tuple[Any, ...]]:
        if self.rebuild is not None:
            return self.rebuild
        module = sys.modules.get(self.py_func.__module__)
        name = next((n for n, v in vars(module).items() if v is self), None) if module else None
        if name is None:  # not a module's attribute: a new kernel of the same function
            return kernel, (self.py_func,)
        return _attribute, (self.py_func.__module__, name)

    def __copy__(self) -> Kernel:
        return self  # a function: nothing of it to copy

    def __deepcopy__(self, memo: dict[int, Any]) -> Kernel:
        return self


def _attribute(module: str, name: str) -> Any:
    """``module.name``: a kernel where another process unpickles it."""
    import importlib

    return getattr(importlib.import_module(module), name)


_KERNELS: list[Kernel] = []
_state: dict[str, Any] = {"tier": None, "spawned": False}


def kernel(fn: F) -> F:
    """``fn`` as a kernel of two tiers (a :class:`Kernel`, typed as ``fn`` is)."""
    return cast(F, Kernel(fn))


def tier() -> str | None:
    """The tier the kernels run in now (None: not decided yet)."""
    return _state["tier"]  # type: ignore[no-any-return]


def use(which: str) -> None:
    """Run every kernel ``compiled`` or ``interpreted`` from now on."""
    compiled = which == "compiled"
    if compiled:
        load_target()
    for k in _KERNELS:
        k.call_with(k.compiled if compiled else k.py_func)
    _state["tier"] = which


def mode() -> str:
    """``LDMSIM_JIT``, checked (:class:`JitModeError` names what is allowed)."""
    value = os.environ.get("LDMSIM_JIT", "auto").strip() or "auto"
    if value not in MODES:
        raise JitModeError(
            f"LDMSIM_JIT={value!r}: expected one of {', '.join(MODES)} (default auto)"
        )
    return value


def refresh() -> str:
    """Decide the tier and run the kernels in it (at each run's start; see the module's
    docstring). Returns it."""
    want = mode()
    if want == "auto":
        want = _auto()
    if tier() != want:
        use(want)
    return want


#: what numba imports to learn whether BLAS is there (numba.np.arraymath._check_blas)
BLAS = ("scipy.linalg", "scipy.linalg.cython_blas")


class _DeferBlas(importlib.abc.MetaPathFinder):
    """An import finder that fails :data:`BLAS` in the thread that made it (other threads
    import them as ever)."""

    def __init__(self) -> None:
        self.thread = threading.get_ident()

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> None:
        if name in BLAS and threading.get_ident() == self.thread:
            raise ModuleNotFoundError(f"{name}: deferred by planner.jit", name=name)
        return None


def load_target() -> None:
    """Load numba's CPU target, as the first compiled kernel's load does (0.2-0.3 s), but
    with scipy.linalg left unimported (0.13 s and 14 MB of a run's process).

    numba imports scipy.linalg there only to learn whether BLAS is there
    (``numba.np.arraymath._HAVE_BLAS``, which picks np.correlate's inner product), and
    no ldmsim kernel calls BLAS. The answer is then set as numba finds it (scipy.linalg
    can be imported), and a kernel that calls BLAS (np.dot) imports scipy.linalg when it
    compiles, as numba does. Nothing is done where numba's target is loaded already or
    scipy.linalg is imported."""
    if "numba.np.arraymath" in sys.modules or BLAS[0] in sys.modules:
        return
    from numba.core.registry import cpu_target

    defer = _DeferBlas()
    sys.meta_path.insert(0, defer)
    try:
        cpu_target.target_context.refresh()
    finally:
        sys.meta_path.remove(defer)
    from numba.np import arraymath

    arraymath._HAVE_BLAS = importlib.util.find_spec(BLAS[0]) is not None


#: background compiles started for a kernel folder without READY or FAILED after which
#: runs compile in the foreground (a child that died without a word: killed, or no Python)
MAX_ATTEMPTS = 3
ATTEMPTS = "attempts"


def _auto() -> str:
    child = _state.get("child")
    if child is not None and child.poll() is not None:  # done: reaped
        _state["child"] = None
    if tier() == "compiled":
        return "compiled"
    folder = kernel_folder()
    if (folder / READY).exists() or (folder / FAILED).exists() or not _writable(folder):
        return "compiled"
    if not _state["spawned"]:
        _state["spawned"] = True
        if compiling(folder):  # another process's compile: interpreted until it is done
            return "interpreted"
        if _attempts(folder) >= MAX_ATTEMPTS or start_background(folder) is None:
            return "compiled"  # the ones before died without a word, or it cannot start
    return "interpreted"


def _attempts(folder: Path) -> int:
    try:
        return len((folder / ATTEMPTS).read_text().splitlines())
    except OSError:
        return 0


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(folder, os.W_OK)


def compiling(folder: Path) -> bool:
    """Whether a compile holds ``folder``'s lock now."""
    try:
        with open(folder / LOCK, "a") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                return True
            fcntl.flock(f, fcntl.LOCK_UN)
    except OSError:
        return False
    return False


def kernels_cached() -> bool:
    """Whether this source's kernel folder holds compiled kernels (a numba cache index);
    if not, a compiled run compiles those it uses first (seconds, once)."""
    return any(kernel_folder().rglob("*.nbi"))


def log_path() -> Path:
    """The background compile's log (in this source's kernel folder)."""
    return kernel_folder() / LOG


def start_background(folder: Path) -> Path | None:
    """Start the background compile into ``folder``; its log, or None where it cannot be
    started (the caller compiles in the foreground)."""
    root = str(Path(__file__).resolve().parents[1])  # the package, installed or not
    path = os.pathsep.join(filter(None, (root, os.environ.get("PYTHONPATH"))))
    env = {**os.environ, "LDMSIM_JIT": "compiled", "PYTHONPATH": path}
    log = folder / LOG
    try:
        with open(folder / ATTEMPTS, "a") as attempts:
            attempts.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} pid {os.getpid()}\n")
        with open(log, "ab") as out:
            child = subprocess.Popen(
                [sys.executable, *WARMUP, "--background"], cwd=root,
                stdin=subprocess.DEVNULL, stdout=out, stderr=out, env=env,
                start_new_session=True, close_fds=True,
            )  # fmt: skip
    except OSError:
        return None
    _state["child"] = child  # kept: polled (reaped) at exit by subprocess's own hook
    return log

"""The errors a user's input can cause, in one light module.

Each names the file (and the key, column or row) and what is allowed. The command line
catches :class:`UserError` (and :class:`planner.errors.PlannerError`) and prints the
message on one line; anything else is an internal error.
"""

from __future__ import annotations


class UserError(ValueError):
    """Input that cannot be used; the message names the file and what is wrong."""


class NothingSelectedError(UserError):
    """A selection (``check -k``) that matches no scenario: exit 5, as pytest's."""


class ScenarioError(UserError):
    """A scenario file that cannot be run; the message names the file and the key."""


class SweepError(UserError):
    """A sweep file that cannot be expanded; the message names the file and the key."""


class ParamsError(UserError):
    """A parameter file that cannot be used; the message names the file and the key."""


class DriveError(UserError):
    """A drive file that cannot be used; the message names the file and the column."""


class AlignmentError(UserError):
    """An alignment file or chain that is invalid; the message names the file and element."""


class DesignError(UserError):
    """The PIs and radii cannot form a valid alignment; the message says which curve."""


class MapError(UserError):
    """A map folder, config or net that cannot be used; the message names the file."""


class RoadError(UserError):
    """A net or map that cannot give a road; the message names the file."""


class TrafficError(UserError):
    """SUMO could not be started or stepped on the net; the message says what it said."""


class RunTimeoutError(UserError):
    """A run that went past its deadline (``--timeout`` or a sweep's ``timeout``)."""


class PluginError(ScenarioError):
    """A plugin (a planner, controller or vehicle model of your own) that cannot be
    imported, lacks its protocol's methods, or has options it refuses; the message names
    the scenario file, the key and the plugin's entry."""


class PluginRunError(Exception):
    """A plugin raised, or returned what cannot be used, during a run: not the user's
    input file and not an ldmsim bug. The message names the plugin, the step and the
    time; ``frames`` is the plugin's own part of the traceback (the command line prints
    it and exits with :data:`PLUGIN_EXIT`)."""

    def __init__(self, message: str, frames: str = "") -> None:
        super().__init__(message)
        self.frames = frames


PLUGIN_EXIT = 4  # the exit code of a run a plugin broke (2: the input, 3: an ldmsim bug)


def failed_end_reason(exc: BaseException) -> str:
    """How a run that raised ended (``end_reason`` of sweep rows and check results):
    ``timeout``, ``planner_error`` (a plugin broke), or ``error``."""
    if isinstance(exc, RunTimeoutError):
        return "timeout"
    return "planner_error" if isinstance(exc, PluginRunError) else "error"


# -- whose exit it is: a Ctrl-C is the user's, every other way out of a plugin its error ----

_WATCH: dict[str, float] = {"on": False, "pressed": False, "at": 0.0}
#: [s] a SIGINT this soon after the one that interrupted is the same Ctrl-C again: a CI
#: runner's cancel (a signal to the whole process group) reaches the command's worker
#: directly and passed on by its parent (sim.config.supervise); a second interrupt would
#: cut short the first one's clean-up (a run's staging folder left behind)
SAME_INTERRUPT = 1.0


def watch_interrupts() -> None:
    """Tell the user's Ctrl-C apart from a ``KeyboardInterrupt`` some code raises: the
    command line installs a SIGINT handler that notes the key was pressed, then interrupts
    as Python's own does, once per Ctrl-C (:data:`SAME_INTERRUPT`). Without it (ldmsim as
    a library) every KeyboardInterrupt is taken for the user's."""
    import signal
    import threading
    import time

    if threading.current_thread() is not threading.main_thread():
        return

    def pressed(signum: int, frame: object) -> None:
        now = time.monotonic()
        if _WATCH["pressed"] and now - _WATCH["at"] < SAME_INTERRUPT:
            return  # the interrupt under way: its clean-up goes on
        _WATCH["pressed"], _WATCH["at"] = True, now
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, pressed)
    _WATCH["on"], _WATCH["pressed"] = True, False


def user_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is the user's Ctrl-C (to pass through a plugin's guard), not a
    ``KeyboardInterrupt`` the plugin raised itself."""
    if not isinstance(exc, KeyboardInterrupt):
        return False
    return not _WATCH["on"] or bool(_WATCH["pressed"])


def plugins_exit(exc: BaseException) -> bool:
    """Whether ``exc``, raised by a plugin's code, is the plugin's failure: any exception,
    and ``SystemExit``, ``GeneratorExit`` or a ``KeyboardInterrupt`` it raised itself (a
    plugin never ends ldmsim's process); not the user's Ctrl-C."""
    return not user_interrupt(exc)

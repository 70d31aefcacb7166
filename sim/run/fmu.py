"""An FMI 2.0 co-simulation FMU as the lateral controller (fmpy steps it).

::

    [controller]
    kind = "fmu"
    fmu = "lkas.fmu"                       # relative to the scenario file
    [controller.fmu_inputs]                # FMU variable = ldmsim signal (where names differ)
    e_y = "lateral_error"
    [controller.fmu_outputs]               # FMU variable = steer | steer_rate
    delta_cmd = "steer"
    [controller.parameters]                # FMU parameters set before initialisation
    k = 0.2

An FMU variable named like one of ldmsim's signals is connected to it without a table.
The signals a controller reads (SI units, signs of :mod:`planner.types`):

| signal | unit | what |
|---|---|---|
| ``lateral_error`` | m | the rear axle's offset from the planned path, left positive |
| ``heading_error`` | rad | the car's heading minus the path's, counter-clockwise positive |
| ``path_curvature`` | 1/m | the path's curvature at the point nearest the rear axle |
| ``preview_offset_<D>`` | m | the lateral position (vehicle frame, left +) of the path |
| | | point ``D`` m ahead along the path, e.g. ``preview_offset_20`` |
| ``preview_curvature_<D>`` | 1/m | the path's curvature ``D`` m ahead along the path |
| ``speed`` | m/s | the car's speed |
| ``yaw_rate`` | rad/s | its yaw rate |
| ``steer_angle`` | rad | the present road-wheel angle |
| ``time`` | s | the loop's time, ``k dt`` |

and it writes one of ``steer`` [rad] (the road-wheel angle command, left positive) or
``steer_rate`` [rad/s] (integrated over the step from the present angle).

The FMU is stepped at the loop's ``dt``, or every ``n`` loop steps where its default
experiment asks for a step size ``n dt`` (its output held between). An FMU runs the
per-step Python path; what it costs a step is in ``bench/plugins.py``.
"""

from __future__ import annotations

import math
import re
import shutil
import weakref
from pathlib import Path
from typing import Any

from planner.types import PlannedPath, VehicleState
from sim.config.errors import PluginError

SIGNALS = (
    "lateral_error",
    "heading_error",
    "path_curvature",
    "speed",
    "yaw_rate",
    "steer_angle",
    "time",
)
PREVIEW = re.compile(r"^preview_(offset|curvature)_(\d+(?:\.\d+)?)$")
OUTPUTS = ("steer", "steer_rate")


def _signal_ok(name: str) -> bool:
    return name in SIGNALS or PREVIEW.match(name) is not None


class FMUController:
    """The controller of an FMU (module docstring)."""

    def __init__(
        self,
        path: Path,
        dt: float,
        inputs: dict[str, str],
        outputs: dict[str, str],
        parameters: dict[str, float],
        where: str,
    ) -> None:
        from fmpy import read_model_description

        if not path.is_file():
            raise PluginError(f"{where}: key 'controller.fmu' = {str(path)!r}: no such file")
        try:
            md = read_model_description(str(path))
        except Exception as exc:
            raise PluginError(
                f"{where}: key 'controller.fmu' = {str(path)!r}: not an FMU that fmpy can read "
                f"({type(exc).__name__}: {exc})"
            ) from None
        if md.fmiVersion != "2.0" or md.coSimulation is None:
            raise PluginError(
                f"{where}: {path.name} is FMI {md.fmiVersion} "
                f"{'co-simulation' if md.coSimulation else 'model exchange'}; an FMI 2.0 "
                "co-simulation FMU is needed"
            )
        variables = {v.name: v for v in md.modelVariables}
        self.name = path.name
        self._in: list[tuple[int, str]] = []
        self._out: tuple[int, str] | None = None
        for var, v in variables.items():
            if v.causality == "input":
                if var in inputs:
                    signal = inputs[var]
                    if not _signal_ok(signal):
                        raise PluginError(
                            f"{where}: key 'controller.fmu_inputs.{var}' = {signal!r}: not an "
                            f"ldmsim signal; allowed: {list(SIGNALS)} or preview_offset_<m>, "
                            "preview_curvature_<m>"
                        )
                elif _signal_ok(var):
                    signal = var
                else:
                    continue  # an input ldmsim does not know: left at its start value
                self._in.append((v.valueReference, signal))
            elif v.causality == "output":
                role = outputs.get(var, var if var in OUTPUTS else None)
                if role is not None:
                    if role not in OUTPUTS:
                        raise PluginError(
                            f"{where}: key 'controller.fmu_outputs.{var}' = {role!r}: "
                            f"allowed {list(OUTPUTS)}"
                        )
                    if self._out is not None:
                        raise PluginError(f"{where}: {path.name}: more than one steering output")
                    self._out = (v.valueReference, role)
        unknown = sorted((set(inputs) | set(outputs) | set(parameters)) - set(variables))
        if unknown:
            raise PluginError(
                f"{where}: {path.name} has no variable(s) {unknown}; it has {sorted(variables)}"
            )
        if self._out is None:
            outs = sorted(n for n, v in variables.items() if v.causality == "output")
            raise PluginError(
                f"{where}: {path.name}: no output writes the steering; name one 'steer' or "
                f"'steer_rate', or map one in [controller.fmu_outputs] (outputs: {outs})"
            )
        self._params = [(variables[n].valueReference, float(x)) for n, x in parameters.items()]
        size = md.defaultExperiment.stepSize if md.defaultExperiment is not None else None
        self.every = max(1, round(float(size) / dt)) if size else 1
        self.dt = dt
        self._previews = [
            (i, m.group(1), float(m.group(2)))
            for i, (_, s) in enumerate(self._in)
            if (m := PREVIEW.match(s))
        ]
        self._fmu, folder = _instantiate(path, md, f"{where}: key 'controller.fmu' = {path.name!r}")
        self._started = False
        # freed when the run ends (close), not at the interpreter's exit: fmpy's library
        # and the FMU's own runtime go in their order while both are still whole
        self._free = weakref.finalize(self, _free, self._fmu, folder)
        self._k = 0
        self._hint = 0
        self._command = 0.0

    def close(self) -> None:
        """Terminate and free the FMU instance and remove its extracted files (once)."""
        self._free()

    def reset(self) -> None:
        """A fresh start of the FMU and of the step count."""
        fmu = self._fmu
        if self._started:
            fmu.reset()
        fmu.setupExperiment(startTime=0.0)
        if self._params:
            fmu.setReal([r for r, _ in self._params], [x for _, x in self._params])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        self._started = True
        self._k, self._hint, self._command = 0, 0, 0.0

    def _signals(self, state: VehicleState, path: PlannedPath, replanned: bool) -> list[float]:
        i, t, d = path.locate(state.x, state.y, 0 if replanned else self._hint)
        self._hint = i
        h0, h1 = float(path.heading[i]), float(path.heading[i + 1])
        heading = h0 + t * math.remainder(h1 - h0, 2.0 * math.pi)
        kappa = float(path.curvature[i]) + t * float(path.curvature[i + 1] - path.curvature[i])
        at = {
            "lateral_error": d,
            "heading_error": math.remainder(state.yaw - heading, 2.0 * math.pi),
            "path_curvature": kappa,
            "speed": state.v,
            "yaw_rate": state.yaw_rate,
            "steer_angle": state.steer,
            "time": self._k * self.dt,
        }
        values = [at.get(s, 0.0) for _, s in self._in]
        if self._previews:
            s0 = float(path.s[i]) + t * float(path.s[i + 1] - path.s[i])
            c, sn = math.cos(state.yaw), math.sin(state.yaw)
            for j, kind, ahead in self._previews:
                sa = min(s0 + ahead, float(path.s[-1]))
                if kind == "curvature":
                    values[j] = float(_interp(sa, path.s, path.curvature))
                else:
                    px, py = _interp(sa, path.s, path.x), _interp(sa, path.s, path.y)
                    values[j] = c * (py - state.y) - sn * (px - state.x)
        return values

    def steer(self, state: VehicleState, path: PlannedPath, replanned: bool) -> float:
        """The FMU's steering command [rad] (stepped every ``every`` loop steps)."""
        k = self._k
        if k % self.every == 0:
            fmu = self._fmu
            if self._in:
                fmu.setReal([r for r, _ in self._in], self._signals(state, path, replanned))
            fmu.doStep(
                currentCommunicationPoint=k * self.dt,
                communicationStepSize=self.every * self.dt,
            )
            assert self._out is not None
            ref, role = self._out
            value = float(fmu.getReal([ref])[0])
            self._command = value if role == "steer" else state.steer + value * self.dt
        self._k = k + 1
        return self._command


GUID = re.compile(rb"[0-9a-fA-F]{8}-(?:[0-9a-fA-F]{4}-){3}[0-9a-fA-F]{12}")


def _instantiate(path: Path, md: Any, what: str) -> tuple[Any, str]:
    """The FMU extracted, checked (:func:`_check_unpacked`) and instantiated: the slave
    and its folder. A broken FMU leaves no extracted copy in TMPDIR."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    folder = extract(str(path))
    try:
        _check_unpacked(Path(folder), md, what)
        try:
            fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=folder,
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="ldmsim",
            )
            fmu.instantiate()
        except Exception as exc:
            raise PluginError(
                f"{what}: the FMU cannot be instantiated ({type(exc).__name__}: {exc})"
            ) from None
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    return fmu, folder


def _check_unpacked(folder: Path, md: Any, what: str) -> None:
    """What an FMU needs before fmpy loads its library (a library that is missing, is not
    one, or belongs to another FMU crashes or fails inside fmpy without saying which):

    - ``binaries/<platform>/<modelIdentifier>.<ext>`` exists and is a shared library of
      this platform (fmpy's ``platform``: ``linux64`` here);
    - the GUID in ``modelDescription.xml`` is one the library was built with, where the
      library holds GUIDs at all (a C FMU compiles its GUID in as a string and checks it
      in ``fmi2Instantiate``, as FMI 2.0 asks, or fails there; a PythonFMU library is
      generic and holds none: its GUID cannot be checked);
    - a PythonFMU FMU has its ``resources/`` (its Python code: without it the library
      dereferences nothing and the process ends on a segfault).
    """
    from fmpy import platform, sharedLibraryExtension

    ident = md.coSimulation.modelIdentifier
    library = folder / "binaries" / platform / f"{ident}{sharedLibraryExtension}"
    if not library.is_file():
        found = (
            sorted(
                str(p.relative_to(folder)) for p in (folder / "binaries").rglob("*") if p.is_file()
            )
            if (folder / "binaries").is_dir()
            else []
        )
        raise PluginError(
            f"{what}: no library for this platform: it needs "
            f"binaries/{platform}/{ident}{sharedLibraryExtension} (modelIdentifier "
            f"{ident!r}); the FMU has {found or 'no binaries/ folder'}"
        )
    data = library.read_bytes()
    if sharedLibraryExtension == ".so" and not data.startswith(b"\x7fELF"):
        raise PluginError(f"{what}: binaries/{platform}/{library.name} is not a shared library")
    held = {g.decode().lower() for g in GUID.findall(data)}
    guid = str(md.guid).strip("{}").lower()
    if held and guid not in held:
        raise PluginError(
            f"{what}: modelDescription.xml's guid {md.guid!r} is not the one its library "
            f"was built with ({', '.join(sorted(held)[:3])}): the FMU was changed after it "
            "was built"
        )
    tool = str(md.generationTool or "")
    if tool.startswith("PythonFMU") and not (folder / "resources" / "slavemodule.txt").is_file():
        raise PluginError(
            f"{what}: a {tool} FMU without its resources/ (its Python code): rebuild it"
        )


def _interp(s: float, grid: Any, values: Any) -> float:
    import numpy as np

    return float(np.interp(s, grid, values))


def _free(fmu: Any, folder: str) -> None:
    try:
        fmu.terminate()
        fmu.freeInstance()
    except Exception:  # an FMU that broke may refuse to terminate: its files still go
        pass
    shutil.rmtree(folder, ignore_errors=True)

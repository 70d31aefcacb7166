"""Each controller brings the car onto a straight from a 1 m offset; LQR design checks."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import control
import numpy as np
import pytest

from controllers.lqr import LQR, LQRParams, error_model, lqr_design
from controllers.pure_pursuit import PurePursuit
from controllers.stanley import Stanley
from planner.types import PlannedPath
from sim.config.world import VehicleParams
from sim.world.vehicle import DYNAMIC, KINEMATIC

P = VehicleParams()
DT = 0.05


def _straight() -> PlannedPath:
    x = np.arange(0.0, 2000.0, 1.0)
    z = np.zeros_like(x)
    return PlannedPath.from_points(x, z, z, z)


def _circle(radius: float) -> PlannedPath:
    th = np.arange(0.0, 2.0 * math.pi, 1.0 / radius)
    x, y = radius * np.sin(th), radius * (1.0 - np.cos(th))
    return PlannedPath.from_points(x, y, th, np.full_like(th, 1.0 / radius))


def _follow(controller, path, model, state, seconds, ahead=0.0, p=P):  # type: ignore[no-untyped-def]
    """Offsets from the path of the point ``ahead`` metres in front of the rear axle."""
    step, read = model.stepper(p), model.reader(p)
    controller.reset()
    offsets = []
    for k in range(int(seconds / DT)):
        vs = read(state)
        _, _, d = path.locate(vs.x + ahead * math.cos(vs.yaw), vs.y + ahead * math.sin(vs.yaw), 0)
        offsets.append(d)
        state = step(state, (controller.steer(vs, path, k == 0), 0.0), DT)
    return np.array(offsets)


CONTROLLERS: dict[str, object] = {
    "pure_pursuit": lambda: PurePursuit(wheelbase=P.wheelbase),
    "stanley": lambda: Stanley(wheelbase=P.wheelbase),
    "lqr": lambda: LQR(LQRParams(), P, "kinematic", 25.0, DT),
}


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_converges_from_a_1m_offset_on_a_straight(name: str) -> None:
    d = _follow(CONTROLLERS[name](), _straight(), KINEMATIC, (0.0, -1.0, 0.0, 25.0, 0.0), 20.0)
    assert d[0] == pytest.approx(-1.0)
    assert abs(d[-1]) < 0.01  # on the path after 20 s (500 m)
    assert np.abs(d[len(d) // 2 :]).max() < 0.02
    assert d.max() < 0.25  # overshoot past the path stays small


def test_lqr_dynamic_converges_and_closed_loop_is_stable() -> None:
    lqr = LQR(LQRParams(), P, "dynamic", 25.0, DT)
    state = (0.0, -1.0, 0.0, 25.0, 0.0, 0.0, 0.0)
    d = _follow(lqr, _straight(), DYNAMIC, state, 20.0)
    assert abs(d[-1]) < 0.01
    for name in ("kinematic", "dynamic"):
        A, B, _ = error_model(P, name, 25.0)
        K, _ = lqr_design(LQRParams(), P, name, 25.0, DT)
        sys_d = control.sample_system(control.ss(A, B, np.eye(len(A)), 0), DT)
        assert np.abs(np.linalg.eigvals(sys_d.A - sys_d.B @ K)).max() < 1.0


@pytest.mark.parametrize(
    ("model_name", "tyre", "tolerance"),
    [("kinematic", "fiala", 1e-3), ("dynamic", "linear", 1e-3), ("dynamic", "fiala", 0.02)],
)
def test_lqr_feed_forward_leaves_no_steady_error_on_a_circle(
    model_name: str, tyre: str, tolerance: float
) -> None:
    """1 m chords of the path: 0.4 mm sagitta. The LQR's error model and feed-forward have
    linear tyres: on Fiala tyres (at 2.1 m/s^2, 7 % less force than linear at the same
    slip) it leaves a steady error of about 1.4 cm."""
    p = VehicleParams(tyre=tyre)
    radius = 300.0
    model = KINEMATIC if model_name == "kinematic" else DYNAMIC
    steer0 = math.atan(P.wheelbase / radius)
    state = (
        (0.0, 0.0, 0.0, 25.0, steer0)
        if model is KINEMATIC
        else (0.0, 0.0, 0.0, 25.0, 0.0, 25.0 / radius, steer0)
    )
    lqr = LQR(LQRParams(), p, model_name, 25.0, DT)
    # each error model regulates its own point: the rear axle or the centre of gravity
    # (on a circle of 300 m the two are 1.2 cm apart, from the car's sideslip)
    ahead = 0.0 if model is KINEMATIC else P.lr
    d = _follow(lqr, _circle(radius), model, state, 30.0, ahead, p)
    assert np.abs(d[-100:]).max() < tolerance


def test_an_lqr_design_kept_on_disk_reads_back_to_the_bit_without_python_control(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The second process to design the same LQR reads its gains from $LDMSIM_CACHE/lqr:
    the same K and g_ff to the bit, and python-control is never imported; a corrupt file
    is designed afresh."""
    import subprocess
    import sys

    import controllers.lqr as lqr

    monkeypatch.setenv("LDMSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(lqr, "_DESIGNS", {})
    K, g_ff = lqr_design(LQRParams(), VehicleParams(), "dynamic", 22.0, DT)
    (kept,) = (tmp_path / "lqr").glob("*.json")
    code = (
        "import sys; from controllers.lqr import LQRParams, lqr_design;"
        "from sim.config.world import VehicleParams;"
        f"K, g = lqr_design(LQRParams(), VehicleParams(), 'dynamic', 22.0, {DT!r});"
        "print(repr(K.tolist()), repr(g), 'control' in sys.modules)"
    )
    env = {**os.environ, "LDMSIM_CACHE": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, env=env)  # fmt: skip
    assert done.stdout.split()[-1] == "False"
    assert done.stdout.strip() == f"{K.tolist()!r} {g_ff!r} False"
    kept.write_text("{not json")
    monkeypatch.setattr(lqr, "_DESIGNS", {})
    again, g_again = lqr_design(LQRParams(), VehicleParams(), "dynamic", 22.0, DT)
    assert np.array_equal(again, K) and g_again == g_ff
    assert json.loads(kept.read_text())["K"] == K.tolist()

"""The car's path behind ``map from-drive`` (sim/mapbuild/from_drive.py): dead reckoning of
speed and yaw rate, placed on the GPS track."""

from __future__ import annotations

import numpy as np
import pytest

from sim.config.errors import MapError
from sim.mapbuild.from_drive import car_path


def _arc(n: int = 2000, v: float = 20.0, radius: float = 400.0) -> tuple[np.ndarray, ...]:
    t = np.arange(n) * 0.05
    psi = v / radius * t
    x, y = radius * np.sin(psi), radius * (1.0 - np.cos(psi))
    return t, x, y, np.full(n, v), np.full(n, v / radius)


def test_a_circle_driven_and_seen_by_gps_is_rebuilt_on_it() -> None:
    t, x, y, v, r = _arc()
    rng = np.random.default_rng(0)
    gx, gy = x + rng.normal(0.0, 1.5, x.size), y + rng.normal(0.0, 1.5, y.size)  # GPS noise
    heading = 30.0 * np.pi / 180.0  # the recording's frame turned against the map's
    c, s = np.cos(heading), np.sin(heading)
    px, py, psi = car_path(t, c * gx - s * gy + 100.0, s * gx + c * gy - 50.0, v, r)
    truth_x, truth_y = c * x - s * y + 100.0, s * x + c * y - 50.0
    err = np.hypot(px - truth_x, py - truth_y)
    assert np.median(err) < 0.5  # far inside the 1.5 m GPS noise
    np.testing.assert_allclose(psi, heading + r * t, atol=0.01)


def test_a_yaw_rate_of_the_wrong_sign_is_refused() -> None:
    t, x, y, v, r = _arc()
    with pytest.raises(MapError, match="mirror image"):
        car_path(t, x, y, v, -r)

"""A two-point visual steering driver (Salvucci & Gray 2004), driving the road in closed loop.

Salvucci, D. D., & Gray, R. (2004). A two-point visual control model of steering.
*Perception*, 33(10), 1233-1248. The driver looks at a **near point** (the lane ahead at
``near_distance``, where it wants to be: the lane centre plus its ``side_bias``) and a
**far point** (the same line ``far_time`` seconds ahead), and changes the road-wheel angle
by

    d(delta) = k_far d(theta_far) + k_near d(theta_near) + k_int theta_near dt

with ``theta`` the visual angle of each point from the car's heading, seen ``delay``
seconds late and with Gaussian noise of ``angle_noise`` rad (both from the injected
generator). The paper's gains are for the steering wheel (k_far 20, k_near 9, k_int 10),
fitted to their simulator; with a 0.1-0.2 s delay on this car at 25 m/s they are unstable, so
the population uses about a quarter of them (k_far 5, k_near 2, k_int 1.5, each varied by
+-20 % per driver), divided by a steering ratio of 15 for the road-wheel angle. The car is a
kinematic bicycle in the road's Frenet frame (``ds/dt = v cos(psi) / (1 - kappa d)``,
``dd/dt = v sin(psi)``, ``dpsi/dt = v tan(delta) / L - kappa ds/dt``), Euler at 20 Hz.

What this family is not: it has no curvature-to-offset map at all. Curve cutting emerges
from looking ahead and from the lag of a rate controller, so the LDM (offsets linear in
curvature) does not share its hypothesis class.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import NDArray

from sim.world.road import Road

FloatArray = NDArray[np.float64]
STEERING_RATIO = 15.0  # road-wheel angle per steering-wheel angle
WHEELBASE = 2.686  # [m]


def two_point_offsets(
    road: Road,
    rng: np.random.Generator,
    *,
    speed: float,
    near_distance: float,
    far_time: float,
    k_far: float,
    k_near: float,
    k_int: float,
    delay: float,
    angle_noise: float,
    side_bias: float,
    body_limit: float,
    dt: float = 0.05,
) -> tuple[FloatArray, FloatArray]:
    """Stations [m] and lateral offsets [m, left +] of the driver's path over the road."""
    far = max(far_time * speed, near_distance + 5.0)
    end = road.length - far - 1.0
    lag = max(0, round(delay / dt))
    seen: deque[tuple[float, float]] = deque(maxlen=lag + 1)
    s, d, psi, delta = 0.0, side_bias, 0.0, math.atan(WHEELBASE * float(road.curvature_at(0.0)))
    prev: tuple[float, float] | None = None
    out_s, out_d = [s], [d]
    gains = (k_far / STEERING_RATIO, k_near / STEERING_RATIO, k_int / STEERING_RATIO)
    while s < end:
        # the visual angles of the two points from the car's heading, this step
        x, y = road.to_xy(s, d)
        heading = float(road.heading_at(s)) + psi
        angles = []
        for ahead in (near_distance, far):
            px, py = road.to_xy(s + ahead, side_bias)
            a = math.atan2(float(py - y), float(px - x)) - heading
            angles.append(math.remainder(a, 2.0 * math.pi) + float(rng.normal(0.0, angle_noise)))
        seen.append((angles[0], angles[1]))
        near, far_angle = seen[0]  # what the driver sees now is `delay` old
        if prev is not None:
            delta += (
                gains[0] * (far_angle - prev[1])
                + gains[1] * (near - prev[0])
                + gains[2] * near * dt
            )
            delta = min(max(delta, -0.5), 0.5)
        prev = (near, far_angle)
        kappa = float(road.curvature_at(s))
        ds = speed * math.cos(psi) / (1.0 - kappa * d) * dt
        d += speed * math.sin(psi) * dt
        psi += speed * math.tan(delta) / WHEELBASE * dt - kappa * ds
        s += ds
        out_s.append(s)
        out_d.append(d)
    s_arr, d_arr = np.array(out_s), np.array(out_d)
    return s_arr, np.clip(d_arr, -body_limit, body_limit)

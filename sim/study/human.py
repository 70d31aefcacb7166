"""Synthetic human drivers: reference paths over a road for one driver.

Not the LDM (fitting the LDM to its own output would prove nothing): a preview,
optimal-control driver. Over the lane's station ``s`` (grid ``ds``) the driver chooses a
lateral offset ``d(s)`` (left +) that trades the curvature of the path against the
distance from a preferred lateral position:

    minimise  sum_s  L^4 (kappa_a(s) + d''(s))^2  +  (d(s) - b(s))^2

``kappa_a(s) = kappa_road(s + anticipation)`` is the road curvature the driver reacts to,
seen ``anticipation`` metres early (cutting starts before the curve); ``kappa + d''`` is
the curvature of the driven path (small angles), and ``L`` the length over which the
driver smooths it. The preferred position ``b(s) = side_bias + g * kappa_a(s)`` moves to
the inside of a curve in proportion to its curvature: ``g`` is the *curve-cutting
strength* [m per 1/m], with its own value in left curves (``cut_left``, toward the centre
line in right-hand traffic) and right curves (``cut_right``, toward the road edge), the
left/right asymmetry; ``side_bias`` is the straight-road side preference.

The normal equations are a banded (pentadiagonal) system, solved with
``scipy.linalg.solveh_banded``; where the solution would bring the body within
``margin`` of a lane border, that sample is pulled to the bound by a stiff penalty and the
system solved again (a few active-set passes). **Lane wandering** is an Ornstein-Uhlenbeck
offset in time (stationary deviation ``wander_sigma``, time constant ``wander_tau``, from
the injected generator) added to the preferred position, so the driver steers smoothly
toward a wandering target; the body is kept in the lane
(``|d| <= lane_width / 2 - body_half_width``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solveh_banded

from sim.world.road import Road

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DriverTraits:
    """One driver's parameters."""

    name: str
    cut_left: float = 120.0  # [m per 1/m] inward offset per curvature in left curves
    cut_right: float = 120.0  # [m per 1/m] ... in right curves
    smoothing_length: float = 25.0  # [m] L: spreads curvature changes over about L
    anticipation: float = 15.0  # [m] reacts to curvature this far ahead
    side_bias: float = 0.0  # [m] preferred offset on straights, left +
    wander_sigma: float = 0.05  # [m] lane wandering, stationary standard deviation
    wander_tau: float = 4.0  # [s] lane wandering time constant
    margin: float = 0.1  # [m] kept between the body and a border by the plan
    speed: float = 25.0  # [m/s]
    # which model of a human drives: "optimal_control" (this module), "min_curvature" (the
    # same solver with no curve-cutting preference: it only straightens the path within
    # its smoothing length), "two_point" (sim.study.two_point, Salvucci & Gray 2004)
    family: str = "optimal_control"
    near_distance: float = 10.0  # [m] two_point: the near point
    far_time: float = 2.0  # [s] two_point: the far point, this long ahead
    k_far: float = 5.0  # two_point gains (steering wheel, per rad and per rad s)
    k_near: float = 2.0
    k_int: float = 1.5
    delay: float = 0.15  # [s] two_point: perception delay
    angle_noise: float = 0.0005  # [rad] two_point: noise on the visual angles

    def as_dict(self) -> dict[str, float | str]:
        """The traits as a plain dict (for files)."""
        return asdict(self)


@dataclass(frozen=True)
class HumanPath:
    """A driver's chosen path as offsets over the road's stations."""

    s: FloatArray  # [m]
    d: FloatArray  # [m] left +
    d_plan: FloatArray  # [m] the optimal-control part, without wandering
    traits: DriverTraits


def plan_offsets(
    road: Road,
    traits: DriverTraits,
    ds: float = 2.0,
    body_width: float = 1.814,
    wander: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """The optimal-control offsets ``d(s)`` on a grid of ``ds``.

    ``wander`` (one value per grid point) is added to the preferred position: the driver
    steers smoothly toward a position that wanders.
    """
    s = np.arange(0.0, road.length, ds)
    n = s.size
    kappa_a = road.curvature_at(np.minimum(s + traits.anticipation, road.length))
    cut = np.where(kappa_a > 0.0, traits.cut_left, traits.cut_right)
    preferred = traits.side_bias + cut * kappa_a
    if wander is not None:
        preferred = preferred + wander
    w = np.full(n, traits.smoothing_length**4)
    limit = 0.5 * road.lane_width - 0.5 * body_width - traits.margin
    # second differences D2 (rows 1..n-2), d'' = D2 d / ds^2
    inv = 1.0 / ds**2
    rows = np.arange(1, n - 1)
    wr = w[rows] * inv * inv
    # A = D2^T W D2 + I (+ penalty); b = -D2^T W kappa_a / ds^2 ... in banded storage
    diag0 = np.ones(n)
    diag1 = np.zeros(n - 1)
    diag2 = np.zeros(n - 2)
    coef = np.array([1.0, -2.0, 1.0])
    for a in range(3):
        np.add.at(diag0, rows - 1 + a, wr * coef[a] * coef[a])
    for a in range(2):
        np.add.at(diag1, rows - 1 + a, wr * coef[a] * coef[a + 1])
    np.add.at(diag2, rows - 1, wr * coef[0] * coef[2])
    rhs = preferred.copy()
    force = -w[rows] * kappa_a[rows] * inv
    for a in range(3):
        np.add.at(rhs, rows - 1 + a, force * coef[a])
    penalty = np.zeros(n)
    target = np.zeros(n)
    d = np.zeros(n)
    for _ in range(8):
        ab = np.zeros((3, n))
        ab[2] = diag0 + penalty
        ab[1, 1:] = diag1
        ab[0, 2:] = diag2
        d = solveh_banded(ab, rhs + penalty * target, lower=False)
        over = np.abs(d) > limit + 1e-4
        if not over.any():
            break
        stiff = 1e6
        penalty = np.where(over | (penalty > 0.0), stiff, 0.0)
        target = np.where(penalty > 0.0, np.clip(d, -limit, limit), 0.0)
    return s, d


def ornstein_uhlenbeck(
    n: int, dt: float, sigma: float, tau: float, rng: np.random.Generator
) -> FloatArray:
    """An exact-discretisation OU sample path with stationary std ``sigma``."""
    a = np.exp(-dt / tau)
    noise = rng.standard_normal(n) * sigma * np.sqrt(1.0 - a * a)
    out = np.empty(n)
    out[0] = sigma * rng.standard_normal()
    for i in range(1, n):
        out[i] = a * out[i - 1] + noise[i]
    return out


FAMILIES = ("optimal_control", "min_curvature", "two_point")


def human_path(
    road: Road,
    traits: DriverTraits,
    rng: np.random.Generator,
    ds: float = 2.0,
    body_width: float = 1.814,
) -> HumanPath:
    """The driver's path over the whole road (its family's model; see ``DriverTraits``)."""
    body_limit = 0.5 * road.lane_width - 0.5 * body_width - 0.01
    if traits.family == "two_point":
        from sim.study.two_point import two_point_offsets

        s_t, d_t = two_point_offsets(
            road,
            rng,
            speed=traits.speed,
            near_distance=traits.near_distance,
            far_time=traits.far_time,
            k_far=traits.k_far,
            k_near=traits.k_near,
            k_int=traits.k_int,
            delay=traits.delay,
            angle_noise=traits.angle_noise,
            side_bias=traits.side_bias,
            body_limit=body_limit,
        )
        s = np.arange(0.0, road.length, ds)
        d = np.interp(s, s_t, d_t)
        return HumanPath(s, d, d, traits)
    if traits.family == "min_curvature":
        traits = replace(traits, cut_left=0.0, cut_right=0.0)
    elif traits.family != "optimal_control":
        raise ValueError(f"driver family {traits.family!r} is not one of {list(FAMILIES)}")
    s, d_plan = plan_offsets(road, traits, ds, body_width)
    wander = ornstein_uhlenbeck(
        s.size, ds / traits.speed, traits.wander_sigma, traits.wander_tau, rng
    )
    _, d = plan_offsets(road, traits, ds, body_width, wander)
    return HumanPath(s, np.clip(d, -body_limit, body_limit), d_plan, traits)

"""Least-squares calibration: known answers and data that cannot determine P."""

from __future__ import annotations

import numpy as np
import pytest

from planner.calibration import CalibrationError, eldm_inputs, fit_eldm, fit_ldm


def _data(n: int = 3, m: int = 400, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    U = rng.normal(0.0, 2e-3, (n, m))
    P = rng.normal(0.0, 300.0, (n, n))
    return U, P, P @ U


def test_fit_returns_the_generating_matrix() -> None:
    U, P, D = _data()
    fit = fit_ldm(U, D)
    np.testing.assert_allclose(fit.P, P, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fit.quality.r2, 1.0)
    assert fit.quality.residual_std.max() < 1e-12


def test_residuals_and_standard_errors_with_noise() -> None:
    U, P, D = _data(m=2000)
    rng = np.random.default_rng(1)
    errors = []
    for _ in range(200):
        fit = fit_ldm(U, D + rng.normal(0.0, 0.05, D.shape))
        errors.append(fit.P - P)
    np.testing.assert_allclose(fit.quality.residual_std, 0.05, rtol=0.1)
    # the reported standard errors are the spread of the estimates over noise draws
    spread = np.std(np.array(errors), axis=0)
    np.testing.assert_allclose(fit.quality.std_error, spread, rtol=0.25)
    r2_true = 1.0 - 0.05**2 / np.var(D, axis=1)
    np.testing.assert_allclose(fit.quality.r2, r2_true, atol=0.01)


def test_eldm_returns_its_matrices() -> None:
    rng = np.random.default_rng(3)
    U = rng.normal(0.0, 2e-3, (3, 600))
    Pl, Pr, c = rng.normal(0, 200, (3, 3)), rng.normal(0, 200, (3, 3)), np.array([0.1, -0.2, 0])
    D = Pl @ np.maximum(U, 0) + Pr @ np.minimum(U, 0) + c[:, None]
    fit = fit_eldm(U, D)
    np.testing.assert_allclose(fit.P_left, Pl, atol=1e-8)
    np.testing.assert_allclose(fit.P_right, Pr, atol=1e-8)
    np.testing.assert_allclose(fit.straight, c, atol=1e-10)
    assert eldm_inputs(U).shape == (7, 600)


def test_data_that_cannot_determine_p_is_an_error() -> None:
    U, _, D = _data()
    with pytest.raises(CalibrationError, match="all zero"):
        fit_ldm(np.zeros_like(U), D)
    dependent = U.copy()
    dependent[2] = 2.0 * dependent[1]
    with pytest.raises(CalibrationError, match="linearly dependent"):
        fit_ldm(dependent, D)
    with pytest.raises(CalibrationError, match="2 samples cannot determine 3"):
        fit_ldm(U[:, :2], D[:, :2])
    with pytest.raises(CalibrationError, match="no right curves"):
        fit_eldm(np.abs(U), D)
    with pytest.raises(CalibrationError, match="same M"):
        fit_ldm(U, D[:, :-1])


def test_curves_only_drops_straight_samples() -> None:
    U, P, D = _data()
    U[:, :100] = 1e-5  # nearly straight samples with garbage offsets
    D[:, :100] = 5.0
    fit = fit_ldm(U, D, curves_only=True)
    assert fit.quality.samples < 400
    np.testing.assert_allclose(fit.P, P, rtol=1e-6, atol=1e-6)


@pytest.fixture(scope="module")
def m62_inputs() -> dict[str, np.ndarray]:
    """The LDM's inputs at the planning cycles of a synthetic drive on the M62, from the
    camera's cubic and from the road's exact curvature (curve samples only)."""
    from sim.config.drive_file import Drive
    from sim.study.calibrate import planning_samples
    from sim.study.drivers import draw_population, drive_columns
    from sim.world.road import Road
    from tests.conftest import M62_NET

    road = Road.from_net(M62_NET)
    cols = drive_columns(road, draw_population(1, 0)[0], np.random.default_rng(0), None)
    drive = Drive(cols["x"], cols["y"], "synthetic", columns={"t": cols["t"]})
    out = {}
    for source in ("cubic", "road"):
        U = planning_samples(road, drive, (10.0, 39.0, 137.0), curvature_source=source).U
        out[source] = U[:, np.abs(U.mean(axis=0)) > 2.5e-4]
    return out


def test_a_known_p_comes_back_from_well_conditioned_inputs(
    m62_inputs: dict[str, np.ndarray],
) -> None:
    """Driver 8's matrix, 5 cm of offset noise, 100 seeds: with the road's curvature the
    median error is under 10 %; with the camera's cubic (two degrees of freedom in three
    inputs) it is about 40 % and the condition number about 630."""
    from planner.ldm import DRIVER8_P, to_internal

    P = to_internal(DRIVER8_P, "1e-3/m")
    median = {}
    for source, U in m62_inputs.items():
        errs = []
        for seed in range(100):
            D = P @ U + np.random.default_rng(seed).normal(0.0, 0.05, U.shape)
            errs.append(np.linalg.norm(fit_ldm(U, D).P - P) / np.linalg.norm(P))
        median[source] = float(np.median(errs))
    assert median["road"] < 0.10
    assert median["cubic"] > 0.25  # the ill-conditioning is real, and measured
    assert fit_ldm(m62_inputs["road"], P @ m62_inputs["road"]).quality.condition < 150
    assert fit_ldm(m62_inputs["cubic"], P @ m62_inputs["cubic"]).quality.condition > 400

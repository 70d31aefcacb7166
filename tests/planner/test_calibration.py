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


def test_r2_and_residuals_with_noise() -> None:
    U, P, D = _data(m=2000)
    noisy = D + np.random.default_rng(1).normal(0.0, 0.05, D.shape)
    fit = fit_ldm(U, noisy)
    np.testing.assert_allclose(fit.quality.residual_std, 0.05, rtol=0.1)
    assert np.all(fit.quality.r2 < 1.0)
    assert np.linalg.norm(fit.P - P) / np.linalg.norm(P) < 0.05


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

"""Calibrating the offset models: least squares of node offsets on curvature inputs.

Data: ``U`` (``N x M``), the subsection curvatures [1/m] of ``M`` planning cycles, and
``D`` (``N x M``), the offsets [m] a human chose at the ``N`` node points in those cycles.
LDM (the paper's Eq. 9-10) solves ``D = P U`` for ``P`` (``N x N``); the paper writes
``P = D U^T (U U^T)^-1``, computed here as the least-squares solution of
``U^T P^T = D^T`` (``numpy.linalg.lstsq``, SVD-based), which is the same matrix when
``U`` has full rank and never forms the normal equations. ELDM fits
``D = [P_left P_right straight] [max(U, 0); min(U, 0); 1]``.

A caution the data teach: curvature inputs computed from a cubic lane model are nearly
collinear. The cubic's curvature is close to linear in x, so the N subsection means carry
about two degrees of freedom (curvature and its rate); on the M62 the scaled inputs have a
condition number near 630. A fit then predicts the offsets well, but the matrix is loosely
determined along the weak direction and comes out with large cancelling entries (the
authors' driver-8 matrix, 2.751 / -2.949 / 0.327 in its first row, looks like it). The fit
reports the condition number in ``FitQuality.condition``.

Data that cannot determine the matrix is an error, not a garbage matrix: too few
samples, no curvature (a straight road), or inputs that are (nearly) linearly dependent
(relative singular value of the inputs, each scaled to unit RMS, below
``RANK_TOLERANCE``), and for ELDM no left or no right curves.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from planner.errors import CalibrationError

FloatArray = NDArray[np.float64]
RANK_TOLERANCE = 1e-6  # smallest singular value of the inputs / largest
CURVE_THRESHOLD = 2.5e-4  # [1/m] the authors' |mean curvature| for a "curve" sample


@dataclass(frozen=True)
class FitQuality:
    """Per-node quality of a fit."""

    r2: FloatArray  # coefficient of determination per node
    residual_std: FloatArray  # [m] per node
    samples: int
    condition: float  # of the inputs scaled to unit RMS: how well the data pins the matrix
    std_error: FloatArray  # standard errors of the fitted coefficients (same shape as them)


@dataclass(frozen=True)
class LDMFit:
    """A fitted LDM matrix, metres per (1/m), rows = nodes."""

    P: FloatArray
    quality: FitQuality


@dataclass(frozen=True)
class ELDMFit:
    """A fitted ELDM: left- and right-curve matrices and the straight-road offsets."""

    P_left: FloatArray
    P_right: FloatArray
    straight: FloatArray
    quality: FitQuality


def curve_samples(U: FloatArray, threshold: float = CURVE_THRESHOLD) -> NDArray[np.bool_]:
    """Columns of ``U`` whose mean curvature magnitude exceeds ``threshold`` [1/m]."""
    return np.asarray(np.abs(U.mean(axis=0)) > threshold)


def _check(U: FloatArray, D: FloatArray) -> None:
    if U.ndim != 2 or D.ndim != 2 or U.shape[1] != D.shape[1]:
        raise CalibrationError(f"U {U.shape} and D {D.shape} must be N x M with the same M")
    if not (np.all(np.isfinite(U)) and np.all(np.isfinite(D))):
        raise CalibrationError("U and D must be finite")


def _solve(X: FloatArray, D: FloatArray, what: str) -> tuple[FloatArray, FitQuality]:
    n_in, m = X.shape
    if m < n_in:
        raise CalibrationError(
            f"{what}: {m} samples cannot determine {n_in} inputs per node; drive more curves"
        )
    if np.abs(X).max() <= 1e-12:
        raise CalibrationError(f"{what}: the curvature inputs are all zero (a straight road?)")
    # rank is judged on inputs scaled to unit RMS: a constant row and curvatures of
    # 1e-3 1/m are then comparable
    scale = np.sqrt(np.mean(X * X, axis=1))
    if np.any(scale <= 1e-12):
        raise CalibrationError(f"{what}: an input is zero in every sample; it cannot be fitted")
    Xs = X / scale[:, None]
    sv = np.linalg.svd(Xs, compute_uv=False)
    if sv[-1] / sv[0] < RANK_TOLERANCE:
        raise CalibrationError(
            f"{what}: the curvature inputs are linearly dependent (rank "
            f"{int(np.sum(sv / sv[0] >= RANK_TOLERANCE))} < {n_in}; relative singular value "
            f"{sv[-1] / sv[0]:.1e}); the drive cannot determine the matrix"
        )
    Pt, *_ = np.linalg.lstsq(Xs.T, D.T, rcond=None)
    P = np.asarray(Pt.T, dtype=float) / scale[None, :]
    resid = D - P @ X
    # ordinary least squares: cov = s^2 (X X^T)^-1 per row, on the scaled inputs
    dof = max(m - n_in, 1)
    s2 = np.sum(resid**2, axis=1) / dof
    inv = np.linalg.pinv(Xs @ Xs.T)
    std_error = np.sqrt(np.outer(s2, np.diag(inv))) / scale[None, :]
    ss_res = np.sum(resid**2, axis=1)
    ss_tot = np.sum((D - D.mean(axis=1, keepdims=True)) ** 2, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = np.where(ss_tot > 0.0, 1.0 - ss_res / ss_tot, np.nan)
    quality = FitQuality(
        r2=r2,
        residual_std=resid.std(axis=1),
        samples=m,
        condition=float(sv[0] / sv[-1]),
        std_error=std_error,
    )
    return P, quality


def fit_ldm(
    U: FloatArray,
    D: FloatArray,
    curves_only: bool = False,
    threshold: float = CURVE_THRESHOLD,
    intercept: bool = False,
) -> LDMFit:
    """Least-squares ``P`` of ``D = P U`` (Eq. 10), optionally on curve samples only.

    With ``intercept`` the regression is ``D = P U + c`` and ``c`` is then dropped: the LDM
    cannot express a constant side preference, and without the intercept a driver's
    preference leaks into ``P`` (the paper's Fig. 10 finding) and distorts it in curves.
    """
    U, D = np.asarray(U, float), np.asarray(D, float)
    _check(U, D)
    if curves_only:
        keep = curve_samples(U, threshold)
        U, D = U[:, keep], D[:, keep]
    if not intercept:
        P, q = _solve(U, D, "LDM")
        return LDMFit(P, q)
    W, q = _solve(np.vstack((U, np.ones((1, U.shape[1])))), D, "LDM")
    return LDMFit(W[:, :-1], replace(q, std_error=q.std_error[:, :-1]))


def eldm_inputs(U: FloatArray) -> FloatArray:
    """``[max(U, 0); min(U, 0); 1]``: the ELDM regressors (``2N + 1`` x ``M``)."""
    return np.vstack((np.maximum(U, 0.0), np.minimum(U, 0.0), np.ones((1, U.shape[1]))))


def fit_eldm(U: FloatArray, D: FloatArray) -> ELDMFit:
    """Least-squares ELDM: left and right matrices and the straight-road offsets."""
    U, D = np.asarray(U, float), np.asarray(D, float)
    _check(U, D)
    n = U.shape[0]
    for side, sel in (("left", U > 0.0), ("right", U < 0.0)):
        if not np.any(np.abs(U[sel]) > CURVE_THRESHOLD):
            raise CalibrationError(f"ELDM: the drive has no {side} curves to fit its matrix")
    W, q = _solve(eldm_inputs(U), D, "ELDM")
    return ELDMFit(W[:, :n], W[:, n : 2 * n], W[:, 2 * n], q)

"""Estimators of a linear regression ``y = Ψ·θ``: batch least squares, recursive least squares
with forgetting, and the paper's normalized gradient (DESIGN §5, paper eq. (11)).

Each recursive estimator is a compiled step kernel with explicit state plus a batch driver that
loops over samples inside numba; the tests check step kernel against batch driver and RLS (λ = 1,
large P0) against batch least squares.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class LSFit:
    """Batch least-squares fit of one regression.

    theta : ndarray (p,) — estimate
    se : ndarray (p,) — standard errors, inflated by √(noise correlation length)
    cond : float — condition number of the column-normalized regressor
    rms_residual, rms_y : float — fit residual and left-hand side RMS (unit of y)
    """

    theta: np.ndarray
    se: np.ndarray
    cond: float
    rms_residual: float
    rms_y: float


def least_squares(psi: np.ndarray, y: np.ndarray, corr_samples: float = 1.0) -> LSFit:
    """Batch least squares ``θ = argmin |y − Ψθ|²`` on column-normalized regressors.

    Solved from the normal equations of the RMS-normalized columns (one pass over the data; with
    unit-RMS columns the Gram matrix's condition number is the square of the regressor's, well
    within double precision for any identifiable run — runs that are not are rejected by the
    caller on their standard errors).

    Parameters
    ----------
    psi : ndarray, shape (n, p); y : ndarray, shape (n,)
    corr_samples : float
        Correlation length of the (filtered) equation error in samples; the standard errors are
        the white-noise ones times √corr_samples (filtered noise has fewer independent samples).
    """
    n, p = psi.shape
    G = psi.T @ psi / n  # (p, p)
    scale = np.sqrt(np.diag(G))
    scale = np.where(scale > 0, scale, 1.0)
    Gs = G / np.outer(scale, scale)
    bs = (psi.T @ y) / n / scale
    yy = float(y @ y) / n
    ev = np.linalg.eigvalsh(Gs)
    cond = float(np.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else np.inf
    try:
        theta_s = np.linalg.solve(Gs, bs)
        Ginv = np.linalg.inv(Gs)
    except np.linalg.LinAlgError:
        theta_s, *_ = np.linalg.lstsq(Gs, bs, rcond=None)
        Ginv = np.full((p, p), np.inf)
    res = y - psi @ (theta_s / scale)
    ss = float(res @ res)
    s2 = ss / max(n - p, 1)
    se_s = np.sqrt(np.clip(np.diag(Ginv), 0.0, None) * s2 * corr_samples / n)
    if not np.isfinite(cond):
        se_s = np.full(p, np.inf)
    return LSFit(theta=theta_s / scale, se=se_s / scale, cond=cond,
                 rms_residual=float(np.sqrt(ss / n)), rms_y=float(np.sqrt(yy)))


# ----------------------------------------------------------------------------------------------
# recursive least squares with exponential forgetting


@njit(cache=True)
def rls_step(theta: np.ndarray, P: np.ndarray, psi: np.ndarray, y: float,
             lam: float) -> tuple[np.ndarray, np.ndarray]:
    """One RLS update with forgetting factor λ (0 < λ ≤ 1).

        ε = y − ψ·θ ;  k = P·ψᵀ / (λ + ψ·P·ψᵀ) ;  θ ← θ + k·ε ;  P ← (P − k·ψ·P) / λ

    theta (p,), P (p, p) symmetric, psi (p,). Returns new (theta, P).
    """
    Pp = P @ psi
    k = Pp / (lam + psi @ Pp)
    eps = y - psi @ theta
    theta_new = theta + k * eps
    P_new = (P - np.outer(k, Pp)) / lam
    P_new = 0.5 * (P_new + P_new.T)  # keep symmetric against round-off
    return theta_new, P_new


@njit(cache=True)
def rls_batch(psi: np.ndarray, y: np.ndarray, theta0: np.ndarray, P0: np.ndarray,
              lam: float) -> tuple[np.ndarray, np.ndarray]:
    """RLS over all samples: psi (n, p), y (n,). Returns (trajectory (n, p), final P (p, p))."""
    n, p = psi.shape
    out = np.empty((n, p))
    theta = theta0.copy()
    P = P0.copy()
    for k in range(n):
        theta, P = rls_step(theta, P, psi[k], y[k], lam)
        out[k] = theta
    return out, P


# ----------------------------------------------------------------------------------------------
# normalized gradient, paper eq. (11)


@njit(cache=True)
def gradient_step(theta: np.ndarray, psi: np.ndarray, y: float, Te: float,
                  Lam: np.ndarray) -> np.ndarray:
    """One normalized-gradient update (paper eq. (11)):

        ε_k = Υ_k − Ψ_k·Θ̂_{k−1} ;  Θ̂_k = Θ̂_{k−1} + Te·Λ·Ψ_kᵀ·ε_k / (1 + Ψ_k·Λ·Ψ_kᵀ)

    theta (p,), psi (p,), Te sample period [s], Lam (p, p) adaptation gain [1/s per unit ψ²].
    """
    Lp = Lam @ psi
    eps = y - psi @ theta
    return theta + Te * Lp * eps / (1.0 + psi @ Lp)


@njit(cache=True)
def gradient_batch(psi: np.ndarray, y: np.ndarray, theta0: np.ndarray, Te: float,
                   Lam: np.ndarray, passes: int) -> np.ndarray:
    """Normalized gradient over all samples, ``passes`` times over the data.

    Returns the trajectory of the last pass, shape (n, p).
    """
    n, p = psi.shape
    out = np.empty((n, p))
    theta = theta0.copy()
    for _ in range(passes):
        for k in range(n):
            theta = gradient_step(theta, psi[k], y[k], Te, Lam)
            out[k] = theta
    return out


def forgetting_factor(dt: float, memory_s: float) -> float:
    """λ = exp(−dt/T): RLS forgetting with memory time constant T [s]."""
    return float(np.exp(-dt / memory_s))


def gradient_gain(psi: np.ndarray, gamma: float) -> np.ndarray:
    """Adaptation gain Λ = γ·(ΨᵀΨ/n)⁻¹, shape (p, p).

    Scaled to the regressors' magnitudes *and* correlations, so that in whitened coordinates the
    gradient has unit gain in every direction; with γ ≫ 1 the mean update per sample is
    Te/(p + 1/γ) of the error in every direction, i.e. a time constant of about p/Te samples
    (p = number of parameters) independent of the regressors' units and conditioning.
    """
    R = psi.T @ psi / psi.shape[0]
    return gamma * np.linalg.pinv(R)

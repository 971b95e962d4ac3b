"""Super-twisting observers of the lumped unknown input of each ARR (Davila, Fridman, Levant 2005).

Second order (ARR2: x1 = θe; ARR3: x1 = θs), with e = x1 − x̂1:

    x̂1' = x̂2 + λ·|e|^½·sign(e)
    x̂2' = a(t) + c·x̂2 + α·sign(e)          a(t), c: the known (nominal) part of the dynamics

where for ARR2 a = (ke·i − K·Δθ)/Je, c = −fe/Je and for ARR3 a = (N·K·Δθ − ρ·Fx)/Js, c = −fs/Js.
On the sliding surface (e = ė = 0) the equivalent value of α·sign(e) equals the unknown input
d/J, so the unknown input [N·m] is recovered as d̂ = J·LPF(α·sign(e)) (first-order low-pass of
time constant τ).

First order (ARR1: x = i), the same algorithm on a first-order system:

    x̂' = a(t) + c·x̂ + λ·|e|^½·sign(e) + z,   z' = α·sign(e),   a = (u − ke·θ̇e)/L, c = −R/L

and d̂1 = L·LPF(z) [V].

Gains (Levant's rule for a bound F on |d/J| or |d/L| [unit of x1/s²]): α = 1.1·F, λ = 1.5·√F.
The kernels integrate with explicit Euler on ``substeps`` sub-steps per sample period, the
measurement linearly interpolated between consecutive samples and the known input held.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def sto_gains(F: float) -> tuple[float, float]:
    """(λ, α) for a bound F on the unknown input (Levant 1998 / Davila et al. 2005)."""
    F = max(float(F), 1e-12)
    return 1.5 * np.sqrt(F), 1.1 * F


@njit(cache=True)
def sto2_step(state: np.ndarray, x1_prev: float, x1: float, a: float, c: float, lam: float,
              alpha: float, h: float, beta: float, substeps: int) -> np.ndarray:
    """:func:`_sto2_update` on a copy of ``state``; returns the new state."""
    st = state.copy()
    _sto2_update(st, x1_prev, x1, a, c, lam, alpha, h, beta, substeps)
    return st


@njit(cache=True)
def _sto2_update(state: np.ndarray, x1_prev: float, x1: float, a: float, c: float, lam: float,
                 alpha: float, h: float, beta: float, substeps: int) -> None:
    """One sample period of the second-order observer, from the previous measurement ``x1_prev``
    to ``x1`` (linearly interpolated over the sub-steps). state = [x̂1, x̂2, d̃] (d̃: low-passed
    injection α·sign(e), unit of x1/s²); h sample period [s]; beta = h/τ low-pass coefficient."""
    x1h, x2h, d = state[0], state[1], state[2]
    hs = h / substeps
    inj_sum = 0.0
    for m in range(substeps):
        e = x1_prev + (x1 - x1_prev) * (m + 1) / substeps - x1h
        s = 1.0 if e > 0 else (-1.0 if e < 0 else 0.0)
        inj = alpha * s
        x1h += hs * (x2h + lam * np.sqrt(abs(e)) * s)
        x2h += hs * (a + c * x2h + inj)
        inj_sum += inj
    d += min(beta, 1.0) * (inj_sum / substeps - d)
    state[0], state[1], state[2] = x1h, x2h, d


@njit(cache=True, nogil=True)
def sto2_batch(x1: np.ndarray, a: np.ndarray, c: float, lam: float, alpha: float, h: float,
               tau: float, substeps: int, state0: np.ndarray) -> np.ndarray:
    """Second-order observer over a run: x1, a shape (n,). Returns states, shape (n, 3)."""
    n = x1.shape[0]
    out = np.empty((n, 3))
    st = state0.copy()
    beta = h / tau
    for k in range(n):
        _sto2_update(st, x1[k - 1] if k > 0 else x1[0], x1[k], a[k], c, lam, alpha, h, beta,
                     substeps)
        out[k] = st
    return out


@njit(cache=True)
def sto1_step(state: np.ndarray, x_prev: float, x: float, a: float, c: float, lam: float,
              alpha: float, h: float, beta: float, substeps: int) -> np.ndarray:
    """:func:`_sto1_update` on a copy of ``state``; returns the new state."""
    st = state.copy()
    _sto1_update(st, x_prev, x, a, c, lam, alpha, h, beta, substeps)
    return st


@njit(cache=True)
def _sto1_update(state: np.ndarray, x_prev: float, x: float, a: float, c: float, lam: float,
                 alpha: float, h: float, beta: float, substeps: int) -> None:
    """One sample period of the first-order observer (measurement interpolated from ``x_prev``
    to ``x``). state = [x̂, z, z̃] (z̃ low-passed z)."""
    xh, z, d = state[0], state[1], state[2]
    hs = h / substeps
    for m in range(substeps):
        e = x_prev + (x - x_prev) * (m + 1) / substeps - xh
        s = 1.0 if e > 0 else (-1.0 if e < 0 else 0.0)
        xh += hs * (a + c * xh + lam * np.sqrt(abs(e)) * s + z)
        z += hs * alpha * s
    d += min(beta, 1.0) * (z - d)
    state[0], state[1], state[2] = xh, z, d


@njit(cache=True, nogil=True)
def sto1_batch(x: np.ndarray, a: np.ndarray, c: float, lam: float, alpha: float, h: float,
               tau: float, substeps: int, state0: np.ndarray) -> np.ndarray:
    """First-order observer over a run: x, a shape (n,). Returns states, shape (n, 3)."""
    n = x.shape[0]
    out = np.empty((n, 3))
    st = state0.copy()
    beta = h / tau
    for k in range(n):
        _sto1_update(st, x[k - 1] if k > 0 else x[0], x[k], a[k], c, lam, alpha, h, beta, substeps)
        out[k] = st
    return out

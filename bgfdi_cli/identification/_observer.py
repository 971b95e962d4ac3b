"""Super-twisting observers of the lumped unknown input of each ARR (Davila, Fridman, Levant 2005).

Second order (ARR2: x1 = θe; ARR3: x1 = θs), with e = x1 − x̂1:

    x̂1' = x̂2 + λ·|e|^½·sign(e)
    x̂2' = a(t) + c·x̂2 + α·sign(e)          a(t), c: the known (nominal) part of the dynamics

with a(t) = Σ known/J and c = −(damping)/J from the ARR's observer form (:data:`bgfdi_cli.model.OBSERVERS`,
``J·x⁽ᵒ⁾ = Σ known − c·x⁽ᵒ⁻¹⁾ + d``): for ARR2 a = (ke·i − K·Δθ)/Je, c = −fe/Je and for ARR3
a = (N·K·Δθ − ρ·Fx)/Js, c = −fs/Js.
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


@njit(cache=True, nogil=True)
def _three_observers(x: tuple, v: tuple, a: tuple, c: np.ndarray, J: np.ndarray, seg: np.ndarray,
                     gains: np.ndarray, h: float, tau: float, substeps: int, d: np.ndarray, j: int,
                     fresh: np.ndarray, state: np.ndarray) -> None:
    """One first-order and two second-order observers of one wheel over every segment
    [seg[q, 0], seg[q, 1]) of kept samples (restarting at each), writing d̂ = J·d̃ into d[:, :, j]
    (d shape (n, 3, 4)): the operations of :func:`_sto1_update` / :func:`_sto2_update` with the
    state in registers, the three observers' sub-steps interleaved so that their dependency chains
    overlap.

    x : the measured signals tracked (n,) each — the first absolute (the current), the others
    angles, shifted to 0 at each segment's start (only their rate enters); v : the filtered rates
    of the two angles (n,), their observers' initial x̂2; a : the known inputs a_k (n,);
    c (3,) : −damping/J; J (3,) : inertias; gains[k] = (λ, α) of observer k.

    In blocks: ``fresh[q]`` False continues segment q from ``state`` (11,) — the observers' nine
    states and the two angles at the segment's start — instead of starting it, its first sample's
    previous one at index seg[q, 0] − 1; the state after the last segment is written back to
    ``state``. The same operations as over the whole run in one call (fresh all True)."""
    beta = h / tau
    bl = min(beta, 1.0)
    c1, c2, c3 = c[0], c[1], c[2]
    J1, J2, J3 = J[0], J[1], J[2]
    xa, xb, xc = x[0], x[1], x[2]
    vb, vc = v[0], v[1]
    aa, ab, ac = a[0], a[1], a[2]
    lam1, al1 = gains[0, 0], gains[0, 1]
    lam2, al2 = gains[1, 0], gains[1, 1]
    lam3, al3 = gains[2, 0], gains[2, 1]
    hs = h / substeps
    # x / substeps is x · (1 / substeps) exactly when substeps is a power of 2 (no division)
    pow2 = substeps > 0 and (substeps & (substeps - 1)) == 0
    inv = 1.0 / substeps
    for q in range(seg.shape[0]):
        b0, b1 = seg[q, 0], seg[q, 1]
        if fresh[q]:
            xh, z, d1 = xa[b0], 0.0, 0.0
            y1, y2, d2 = 0.0, vb[b0], 0.0
            w1, w2, d3 = 0.0, vc[b0], 0.0
            xb0, xc0 = xb[b0], xc[b0]
            first = b0
        else:  # continued from the previous block
            xh, z, d1, y1, y2, d2 = state[0], state[1], state[2], state[3], state[4], state[5]
            w1, w2, d3, xb0, xc0 = state[6], state[7], state[8], state[9], state[10]
            first = b0 - 1
        for k in range(b0, b1):
            kp = k - 1 if k > first else b0
            a1, a2, a3 = aa[k], ab[k], ac[k]
            xp, xk = xa[kp], xa[k]
            ep, ek = xb[kp] - xb0, xb[k] - xb0
            sp, sk = xc[kp] - xc0, xc[k] - xc0
            inj2 = 0.0
            inj3 = 0.0
            for m in range(substeps):
                if pow2:
                    ea = xp + (xk - xp) * (m + 1) * inv - xh
                    eb = ep + (ek - ep) * (m + 1) * inv - y1
                    ec = sp + (sk - sp) * (m + 1) * inv - w1
                else:
                    ea = xp + (xk - xp) * (m + 1) / substeps - xh
                    eb = ep + (ek - ep) * (m + 1) / substeps - y1
                    ec = sp + (sk - sp) * (m + 1) / substeps - w1
                sa = 1.0 if ea > 0 else (-1.0 if ea < 0 else 0.0)
                sb = 1.0 if eb > 0 else (-1.0 if eb < 0 else 0.0)
                sc = 1.0 if ec > 0 else (-1.0 if ec < 0 else 0.0)
                # first order: x̂' = a + c·x̂ + λ·|e|^½·sign(e) + z,  z' = α·sign(e)
                xh += hs * (a1 + c1 * xh + lam1 * np.sqrt(abs(ea)) * sa + z)
                z += hs * al1 * sa
                # second order: x̂1' = x̂2 + λ·|e|^½·sign(e),  x̂2' = a + c·x̂2 + α·sign(e)
                ib = al2 * sb
                y1 += hs * (y2 + lam2 * np.sqrt(abs(eb)) * sb)
                y2 += hs * (a2 + c2 * y2 + ib)
                inj2 += ib
                ic = al3 * sc
                w1 += hs * (w2 + lam3 * np.sqrt(abs(ec)) * sc)
                w2 += hs * (a3 + c3 * w2 + ic)
                inj3 += ic
            d1 += bl * (z - d1)
            if pow2:
                d2 += bl * (inj2 * inv - d2)
                d3 += bl * (inj3 * inv - d3)
            else:
                d2 += bl * (inj2 / substeps - d2)
                d3 += bl * (inj3 / substeps - d3)
            d[k, 0, j] = J1 * d1
            d[k, 1, j] = J2 * d2
            d[k, 2, j] = J3 * d3
        state[0], state[1], state[2], state[3], state[4], state[5] = xh, z, d1, y1, y2, d2
        state[6], state[7], state[8], state[9], state[10] = w1, w2, d3, xb0, xc0

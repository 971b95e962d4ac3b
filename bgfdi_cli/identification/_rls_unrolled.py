"""RLS with forgetting unrolled for the model's regression sizes p = 4 and p = 3 (regressor
columns + intercept): the state (θ, the upper triangle of the symmetric P) in registers, Ψ read
straight from its columns divided by their RMS normalizers, the trajectory written
parameter-major. Every operation as in :func:`._estimators._rls_update`, so the trajectories are
bit for bit those of ``rls_batch(psi / s, …)[0].T``; ``benchmarks/bench_estimators.py`` measures
them at 2.4x (p = 4) and 3.5x (p = 3) faster than that on a wheel of a 10-minute, 500 Hz lift log,
which is why they stay beside the general kernel.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def rls4_columns(c0: np.ndarray, c1: np.ndarray, c2: np.ndarray, c3: np.ndarray, s: np.ndarray,
                 y: np.ndarray, theta0: np.ndarray, P0: np.ndarray, lam: float, out: np.ndarray) -> None:
    """:func:`._estimators.rls_batch` for p = 4 on the columns c0..c3 (m,) of Ψ divided by s (p,),
    the state in registers; every operation as in :func:`_rls_update` (P kept symmetric
    there, so its upper triangle is all the state). Trajectory into out (4, m)."""
    t0, t1, t2, t3 = theta0[0], theta0[1], theta0[2], theta0[3]
    P00 = P0[0, 0]
    P01 = P0[0, 1]
    P02 = P0[0, 2]
    P03 = P0[0, 3]
    P11 = P0[1, 1]
    P12 = P0[1, 2]
    P13 = P0[1, 3]
    P22 = P0[2, 2]
    P23 = P0[2, 3]
    P33 = P0[3, 3]
    s0, s1, s2, s3 = s[0], s[1], s[2], s[3]
    for k in range(y.shape[0]):
        x0 = c0[k] / s0
        x1 = c1[k] / s1
        x2 = c2[k] / s2
        x3 = c3[k] / s3
        den = lam
        eps = y[k]
        q0 = 0.0 + P00 * x0 + P01 * x1 + P02 * x2 + P03 * x3
        den += x0 * q0
        eps -= x0 * t0
        q1 = 0.0 + P01 * x0 + P11 * x1 + P12 * x2 + P13 * x3
        den += x1 * q1
        eps -= x1 * t1
        q2 = 0.0 + P02 * x0 + P12 * x1 + P22 * x2 + P23 * x3
        den += x2 * q2
        eps -= x2 * t2
        q3 = 0.0 + P03 * x0 + P13 * x1 + P23 * x2 + P33 * x3
        den += x3 * q3
        eps -= x3 * t3
        t0 += q0 / den * eps
        t1 += q1 / den * eps
        t2 += q2 / den * eps
        t3 += q3 / den * eps
        k0 = q0 / den
        k1 = q1 / den
        k2 = q2 / den
        k3 = q3 / den
        P00 = (P00 - k0 * q0) / lam
        P01 = 0.5 * ((P01 - k0 * q1) / lam + (P01 - k1 * q0) / lam)
        P02 = 0.5 * ((P02 - k0 * q2) / lam + (P02 - k2 * q0) / lam)
        P03 = 0.5 * ((P03 - k0 * q3) / lam + (P03 - k3 * q0) / lam)
        P11 = (P11 - k1 * q1) / lam
        P12 = 0.5 * ((P12 - k1 * q2) / lam + (P12 - k2 * q1) / lam)
        P13 = 0.5 * ((P13 - k1 * q3) / lam + (P13 - k3 * q1) / lam)
        P22 = (P22 - k2 * q2) / lam
        P23 = 0.5 * ((P23 - k2 * q3) / lam + (P23 - k3 * q2) / lam)
        P33 = (P33 - k3 * q3) / lam
        out[0, k] = t0
        out[1, k] = t1
        out[2, k] = t2
        out[3, k] = t3


@njit(cache=True, nogil=True)
def rls3_columns(c0: np.ndarray, c1: np.ndarray, c2: np.ndarray, s: np.ndarray, y: np.ndarray,
                 theta0: np.ndarray, P0: np.ndarray, lam: float, out: np.ndarray) -> None:
    """:func:`._estimators.rls_batch` for p = 3 on the columns c0..c2 (m,) of Ψ divided by s (p,),
    the state in registers; every operation as in :func:`_rls_update` (P kept symmetric
    there, so its upper triangle is all the state). Trajectory into out (3, m)."""
    t0, t1, t2 = theta0[0], theta0[1], theta0[2]
    P00 = P0[0, 0]
    P01 = P0[0, 1]
    P02 = P0[0, 2]
    P11 = P0[1, 1]
    P12 = P0[1, 2]
    P22 = P0[2, 2]
    s0, s1, s2 = s[0], s[1], s[2]
    for k in range(y.shape[0]):
        x0 = c0[k] / s0
        x1 = c1[k] / s1
        x2 = c2[k] / s2
        den = lam
        eps = y[k]
        q0 = 0.0 + P00 * x0 + P01 * x1 + P02 * x2
        den += x0 * q0
        eps -= x0 * t0
        q1 = 0.0 + P01 * x0 + P11 * x1 + P12 * x2
        den += x1 * q1
        eps -= x1 * t1
        q2 = 0.0 + P02 * x0 + P12 * x1 + P22 * x2
        den += x2 * q2
        eps -= x2 * t2
        t0 += q0 / den * eps
        t1 += q1 / den * eps
        t2 += q2 / den * eps
        k0 = q0 / den
        k1 = q1 / den
        k2 = q2 / den
        P00 = (P00 - k0 * q0) / lam
        P01 = 0.5 * ((P01 - k0 * q1) / lam + (P01 - k1 * q0) / lam)
        P02 = 0.5 * ((P02 - k0 * q2) / lam + (P02 - k2 * q0) / lam)
        P11 = (P11 - k1 * q1) / lam
        P12 = 0.5 * ((P12 - k1 * q2) / lam + (P12 - k2 * q1) / lam)
        P22 = (P22 - k2 * q2) / lam
        out[0, k] = t0
        out[1, k] = t1
        out[2, k] = t2

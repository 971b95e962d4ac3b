"""Burckhardt tire–road force (DESIGN §2), vectorized over samples and wheels.

    Fx = Fz·μ(λ),   μ(λ) = sign(λ)·(c1·(1 − exp(−c2·|λ|)) − c3·|λ|)
    λ  = (ρ·θ̇s − vw) / max(|ρ·θ̇s|, |vw|, v_eps)
    vw = speed ∓ (track/2)·yaw_rate   (left wheels −, right wheels +)
"""

from __future__ import annotations

import numpy as np
from numba import njit

from bgfdi_cli.config import TireParams

#: sign of the yaw-rate term in vw for each wheel, order fl fr rl rr (left −, right +).
WHEEL_SIDE = np.array([-1.0, 1.0, -1.0, 1.0])


def wheel_ground_speed(speed: np.ndarray, yaw_rate: np.ndarray | None, track: float) -> np.ndarray:
    """Ground speed at each wheel's contact point, vw [m/s], shape (n, 4).

    speed : shape (n,) [m/s]; yaw_rate : shape (n,) [rad/s] or None (taken as 0); track [m].
    """
    v = np.asarray(speed, dtype=float)[:, None]
    if yaw_rate is None:
        return np.repeat(v, 4, axis=1)
    return v + WHEEL_SIDE * (0.5 * track) * np.asarray(yaw_rate, dtype=float)[:, None]


def slip(rho_omega: np.ndarray, vw: np.ndarray, v_eps: float) -> np.ndarray:
    """Longitudinal slip λ = (ρθ̇s − vw)/max(|ρθ̇s|, |vw|, v_eps) [1]; broadcasts."""
    den = np.maximum(np.maximum(np.abs(rho_omega), np.abs(vw)), v_eps)
    return (rho_omega - vw) / den


def friction(lam: np.ndarray, tire: TireParams) -> np.ndarray:
    """Burckhardt friction coefficient μ(λ) [1]; odd in λ."""
    a = np.abs(lam)
    return np.sign(lam) * (tire.c1 * (1.0 - np.exp(-tire.c2 * a)) - tire.c3 * a)


def tire_force(
    omega: np.ndarray, vw: np.ndarray, rho: np.ndarray | float, Fz: float, tire: TireParams
) -> np.ndarray:
    """Longitudinal tire force Fx [N] = Fz·μ(λ(ρ·θ̇s, vw)).

    omega : wheel angular speed θ̇s [rad/s], shape (n, 4); vw : ground speed [m/s], shape (n, 4);
    rho : wheel radius [m], scalar or shape (4,); Fz : normal load per wheel [N].
    """
    return Fz * friction(slip(rho * omega, vw, tire.v_eps), tire)


@njit(cache=True, nogil=True)
def _mu1(lam: float, c1: float, c2: float, c3: float) -> float:
    a = abs(lam)
    m = c1 * (1.0 - np.exp(-c2 * a)) - c3 * a
    return m if lam >= 0.0 else -m


@njit(cache=True, nogil=True)
def _torque_terms(omega, vw, rho, d_rho, dv, Fz, c1, c2, c3, v_eps):  # pragma: no cover - compiled
    n, m = omega.shape
    rhoF = np.empty((n, m))
    dev = np.empty((n, m))
    for t in range(n):
        for j in range(m):
            w = omega[t, j]
            v = vw[t, j]
            r = rho[j]
            ro = r * w
            lam = (ro - v) / max(abs(ro), abs(v), v_eps)
            f = r * Fz * _mu1(lam, c1, c2, c3)
            rhoF[t, j] = f
            best = 0.0
            for sr in (-1.0, 1.0):
                rc = r * (1.0 + sr * d_rho[j])
                roc = rc * w
                for sv in (-1.0, 1.0):
                    vc = v + sv * dv
                    lc = (roc - vc) / max(abs(roc), abs(vc), v_eps)
                    e = abs(rc * Fz * _mu1(lc, c1, c2, c3) - f)
                    if e > best:
                        best = e
            dev[t, j] = best
    return rhoF, dev


def torque_terms(
    omega: np.ndarray, vw: np.ndarray, rho: np.ndarray, d_rho: np.ndarray, dv: float, Fz: float,
    tire: TireParams,
) -> tuple[np.ndarray, np.ndarray]:
    """Wheel torque of the tire force and its interval bound, sample by sample (compiled).

    omega : θ̇s [rad/s], shape (n, 4); vw : ground speed at the wheel [m/s], shape (n, 4);
    rho : ρn [m], shape (4,); d_rho : δ̄ρ, shape (4,); dv : δv [m/s]; Fz [N].

    Returns ``ρn·Fx(ρn, vw)`` [N·m] and ``D = max over (ρ, v) ∈ {ρn(1 ± δ̄ρ)} × {vw ± δv} of
    |ρ·Fx(ρ, v) − ρn·Fx(ρn, vw)|`` [N·m], each shape (n, 4).
    """
    return _torque_terms(np.ascontiguousarray(omega, dtype=float), np.ascontiguousarray(vw, dtype=float),
                         np.ascontiguousarray(rho, dtype=float), np.ascontiguousarray(d_rho, dtype=float),
                         float(dv), float(Fz), tire.c1, tire.c2, tire.c3, tire.v_eps)

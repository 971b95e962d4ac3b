"""Burckhardt tire–road force (DESIGN §2), vectorized over samples and wheels.

    Fx = Fz·μ(λ),   μ(λ) = sign(λ)·(c1·(1 − exp(−c2·|λ|)) − c3·|λ|)
    λ  = (ρ·θ̇s − vw) / max(|ρ·θ̇s|, |vw|, v_eps)
    vw = speed ∓ (track/2)·yaw_rate   (left wheels −, right wheels +)
"""

from __future__ import annotations

import numpy as np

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

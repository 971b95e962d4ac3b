"""Burckhardt tire–road force (docs/design.md §2): the one implementation of μ(λ).

    Fx = Fz·μ(λ),   μ(λ) = sign(λ)·(c1·(1 − exp(−c2·|λ|)) − c3·|λ|)
    λ  = (ρ·θ̇s − vw) / max(|ρ·θ̇s|, |vw|, v_eps)
    vw = speed ∓ (track/2)·yaw_rate   (left wheels −, right wheels +)

:func:`mu` is a compiled scalar function: the simulator's right-hand side, the residual engine's
interval kernel and the vectorized :func:`friction` all call it, so the three agree to the bit.
``tire`` arguments are any object with the attributes ``c1, c2, c3, v_eps``
(:class:`bgfdi_cli.config.TireParams`).

:data:`SURFACES` holds the published Burckhardt coefficient sets of the usual road surfaces
(Burckhardt 1993; tabled in Kiencke & Nielsen, *Automotive Control Systems*, 2000, §7.2; see
docs/design.md §2); :func:`surface` looks one up by name and refuses an unknown one, listing the
known names.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Burckhardt coefficients (c1, c2, c3) of the published road surfaces, dry asphalt first.
SURFACES: dict[str, tuple[float, float, float]] = {
    "dry": (1.2801, 23.99, 0.52),          # asphalt, dry
    "wet": (0.857, 33.822, 0.347),         # asphalt, wet
    "snow": (0.1946, 94.129, 0.0646),
    "ice": (0.05, 306.39, 0.0),
    "concrete": (1.1973, 25.168, 0.5373),  # concrete, dry
    "cobblestone": (1.3713, 6.4565, 0.6691),  # cobblestone, dry
    "wet_cobblestone": (0.4004, 33.708, 0.1204),
}


def surface(name: str) -> tuple[float, float, float]:
    """(c1, c2, c3) of the named road surface; ValueError naming the known surfaces otherwise."""
    try:
        return SURFACES[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown road surface {name!r} (known: {', '.join(SURFACES)})") from None


def peak(c1: float, c2: float, c3: float) -> tuple[float, float]:
    """The friction peak (λ*, μ*) of a Burckhardt set: μ′(λ*) = 0, λ* = ln(c1·c2/c3)/c2 [1].

    Without a descending branch (c3 = 0, or c1·c2 ≤ c3) μ rises monotonically: λ* = 1 (the largest
    slip magnitude), μ* = μ(1)."""
    if c3 > 0.0 and c1 * c2 > c3:
        lam = float(np.log(c1 * c2 / c3) / c2)
        if lam < 1.0:
            return lam, float(c1 * (1.0 - np.exp(-c2 * lam)) - c3 * lam)
    return 1.0, float(c1 * (1.0 - np.exp(-c2)) - c3)


#: sign of the yaw-rate term in vw for each wheel, order fl fr rl rr (left −, right +).
WHEEL_SIDE = np.array([-1.0, 1.0, -1.0, 1.0])


@njit(cache=True, nogil=True)
def mu(lam: float, c1: float, c2: float, c3: float) -> float:
    """Burckhardt friction coefficient μ(λ) [1] of one slip value; odd in λ."""
    a = abs(lam)
    m = c1 * (1.0 - np.exp(-c2 * a)) - c3 * a
    return m if lam >= 0.0 else -m


@njit(cache=True, nogil=True)
def _friction_flat(lam: np.ndarray, c1: float, c2: float, c3: float, out: np.ndarray) -> None:
    for k in range(lam.shape[0]):
        out[k] = mu(lam[k], c1, c2, c3)


def friction(lam: np.ndarray, tire: object) -> np.ndarray:
    """μ(λ) [1] of an array of slips (any shape), through :func:`mu`."""
    x = np.asarray(lam, dtype=float)
    flat = np.ascontiguousarray(x).reshape(-1)
    out = np.empty_like(flat)
    _friction_flat(flat, float(tire.c1), float(tire.c2), float(tire.c3), out)  # type: ignore[attr-defined]
    return out.reshape(x.shape)


def slip(rho_omega: np.ndarray, vw: np.ndarray, v_eps: float) -> np.ndarray:
    """Longitudinal slip λ = (ρθ̇s − vw)/max(|ρθ̇s|, |vw|, v_eps) [1]; broadcasts."""
    den = np.maximum(np.maximum(np.abs(rho_omega), np.abs(vw)), v_eps)
    return (rho_omega - vw) / den


def wheel_ground_speed(speed: np.ndarray, yaw_rate: np.ndarray | None, track: float) -> np.ndarray:
    """Ground speed at each wheel's contact point, vw [m/s], shape (n, 4).

    speed : shape (n,) [m/s]; yaw_rate : shape (n,) [rad/s] or None (taken as 0); track [m].
    """
    v = np.asarray(speed, dtype=float)[:, None]
    if yaw_rate is None:
        return np.repeat(v, 4, axis=1)
    return v + WHEEL_SIDE * (0.5 * track) * np.asarray(yaw_rate, dtype=float)[:, None]


def tire_force(omega: np.ndarray, vw: np.ndarray, rho: np.ndarray | float, Fz: float, tire: object) -> np.ndarray:
    """Longitudinal tire force Fx [N] = Fz·μ(λ(ρ·θ̇s, vw)).

    omega : wheel angular speed θ̇s [rad/s], shape (n, 4); vw : ground speed [m/s], shape (n, 4);
    rho : wheel radius [m], scalar or shape (4,); Fz : normal load per wheel [N].
    """
    return Fz * friction(slip(rho * omega, vw, tire.v_eps), tire)  # type: ignore[attr-defined]

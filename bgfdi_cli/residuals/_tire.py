"""The tire term of ARR3 as the residual engine evaluates it: ρn·Fx and its interval bound.

The tire model itself — the slip λ, μ(λ), the ground speed at each wheel — is the model's
(:mod:`bgfdi_cli.model.tire`, docs/design.md §2):

    Fx = Fz·μ(λ),   λ = (ρ·θ̇s − vw) / max(|ρ·θ̇s|, |vw|, v_eps)

This module adds the interval term of the threshold, over the radius and ground-speed box
(docs/design.md §3):

    D = max over (ρ, v) ∈ {ρn(1 ± δ̄ρ)} × {vw ± δv} of |ρ·Fx(ρ, v) − ρn·Fx(ρn, vw)|

The radius enters the slip as well as the lever arm, and the slip stiffness (Fz·c1·c2 ≈ 26 kN per
unit slip) makes the slip part dominant: a 1 % radius error is a 0.01 slip, ≈ 260 N, ≈ 70 N·m.
Evaluating the four corners is exact where ρ·Fx is monotonic over the box (slips below the
friction peak λ* ≈ 0.17) and, unlike a linearization, stays honest where μ saturates.

The road surface is a declared uncertainty too (``uncertainty.road`` of the configuration,
default dry to snow; docs/design.md §3.4): the true force may follow any of the surfaces'
μs(λ), so D is the largest deviation over the surfaces as well,

    D = max over s, (ρ, v) of |ρ·Fz·μs(λ(ρ, v)) − ρn·Fx(ρn, vw)|

evaluated at the box's corners and, where a surface's friction peak ±λ*s lies inside the box's
slip interval, at the peak (with both radii) — μs is not monotonic there. A surface whose μ(λ)
lies between two listed ones (wet, between dry and snow) is covered by them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from bgfdi_cli.config import TireParams
from bgfdi_cli.model.tire import friction, mu, peak, slip, surface, tire_force, wheel_ground_speed

# the model's tire functions, re-exported for the packages that still import them from residuals
__all__ = ["friction", "road_sets", "slip", "tire_force", "torque_terms", "wheel_ground_speed"]


def road_sets(names: tuple[str, ...] | list[str]) -> np.ndarray:
    """The surfaces' Burckhardt sets and friction peaks, shape (k, 5): c1, c2, c3, λ*, μ*."""
    out = np.empty((len(names), 5))
    for q, name in enumerate(names):
        c = surface(name)
        out[q] = (*c, *peak(*c))
    return out


@njit(cache=True, nogil=True)
def _torque_terms(omega, vw, rho, d_rho, dv, Fz, c1, c2, c3, v_eps, roads):  # pragma: no cover - compiled
    n, m = omega.shape
    rcs = np.empty(4)
    lcs = np.empty(4)
    rhoF = np.empty((n, m))
    dev = np.empty((n, m))
    for t in range(n):
        for j in range(m):
            w = omega[t, j]
            v = vw[t, j]
            r = rho[j]
            ro = r * w
            lam = (ro - v) / max(abs(ro), abs(v), v_eps)  # λ(ρn, vw)
            f = r * Fz * mu(lam, c1, c2, c3)  # ρn·Fx(ρn, vw)
            rhoF[t, j] = f
            best = 0.0
            q = 0
            for sr in (-1.0, 1.0):  # the corners ρ = ρn(1 ± δ̄ρ), v = vw ± δv
                rc = r * (1.0 + sr * d_rho[j])
                roc = rc * w
                for sv in (-1.0, 1.0):
                    vc = v + sv * dv
                    lc = (roc - vc) / max(abs(roc), abs(vc), v_eps)
                    e = abs(rc * Fz * mu(lc, c1, c2, c3) - f)
                    if e > best:
                        best = e
                    rcs[q] = rc
                    lcs[q] = lc
                    q += 1
            lo = min(lcs[0], lcs[1], lcs[2], lcs[3])
            hi = max(lcs[0], lcs[1], lcs[2], lcs[3])
            for s in range(roads.shape[0]):  # the declared road surfaces (module docstring)
                for q in range(4):
                    e = abs(rcs[q] * Fz * mu(lcs[q], roads[s, 0], roads[s, 1], roads[s, 2]) - f)
                    if e > best:
                        best = e
                for sg in (-1.0, 1.0):  # a friction peak inside the slip interval
                    if lo <= sg * roads[s, 3] <= hi:
                        for q in (0, 2):
                            e = abs(rcs[q] * Fz * sg * roads[s, 4] - f)
                            if e > best:
                                best = e
            dev[t, j] = best
    return rhoF, dev


def torque_terms(
    omega: np.ndarray, vw: np.ndarray, rho: np.ndarray, d_rho: np.ndarray, dv: float, Fz: float,
    tire: TireParams, roads: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Wheel torque of the tire force and its interval bound, sample by sample (compiled).

    omega : θ̇s [rad/s], shape (n, m); vw : ground speed at the wheel [m/s], shape (n, m);
    rho : ρn [m], shape (m,); d_rho : δ̄ρ, shape (m,); dv : δv [m/s]; Fz : normal load [N];
    roads : the declared road surfaces, :func:`road_sets` (k, 5), or None (the nominal tire only).

    Returns ``ρn·Fx(ρn, vw)`` [N·m] and D (module docstring) [N·m], each shape (n, m).
    """
    return _torque_terms(np.ascontiguousarray(omega, dtype=float), np.ascontiguousarray(vw, dtype=float),
                         np.ascontiguousarray(rho, dtype=float), np.ascontiguousarray(d_rho, dtype=float),
                         float(dv), float(Fz), tire.c1, tire.c2, tire.c3, tire.v_eps,
                         np.zeros((0, 5)) if roads is None else np.ascontiguousarray(roads, dtype=float))

"""Latency of the vehicle-speed source from healthy road drives (docs/design.md §5.6).

The wheels' side of the vehicle speed comes from the encoders (no latency): the ground speed at
each wheel is ρw·θ̇s corrected for the slip the tire force needs (the force read off the identified
wheel-side ARR, the slip from the linear part of the Burckhardt curve, as the radius calibration
does), and the mean over the four wheels cancels the yaw-rate term:

    vwheels = ¼·Σ ρw·θ̇s·(1 − λ)   (λ ≥ 0),   ρw·θ̇s/(1 + λ)   (λ < 0),   λ = ρ·Fx/(ρw·Fz·(c1·c2 − c3))

The logged speed of a source late by L is v(t − L). The latency is the lag of the peak of the
normalized cross-correlation of the two accelerations (both Gaussian-differentiated with the same
σ = ``SIGMA_S``, so the filter adds no relative lag; DC and the radius scale drop out), over the
samples above 1 m/s, summed over the drives, and refined below one sample by a parabola through
the peak and its two neighbours. Lags are searched within ±``MAX_LAG_S``.

The compensation is the residual engine's (:func:`bgfdi_cli.residuals.compensate_latency`): the
speed and yaw rate at t are read at t + L, in ``diagnose`` and, once L is known, in the rest of
the road calibration.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from bgfdi_cli.errors import IdentificationError
from bgfdi_cli.filters import smooth_derivatives
from bgfdi_cli.identification._regressors import FilteredSignals, kept_samples
from bgfdi_cli.identification._road import tire_torque
from bgfdi_cli.logs import Log
from bgfdi_cli.params import ParameterSet

#: time scale of the accelerations' differentiator [s]
SIGMA_S = 0.02
#: lags searched [s], both signs
MAX_LAG_S = 0.25


def wheel_side_speed(f: FilteredSignals, ps: ParameterSet) -> np.ndarray:
    """Vehicle speed from the wheels (module docstring) [m/s], shape (n,)."""
    tire = ps.tire
    stiff = ps.vehicle.Fz * (tire.c1 * tire.c2 - tire.c3)  # N per unit slip, near λ = 0
    rho = ps.rho()
    lam = tire_torque(f, ps) / rho / stiff  # (n, 4)
    ro = rho * f("wheel_angle", 1).T  # ρw·θ̇s (n, 4)
    v = np.where(lam >= 0.0, ro * (1.0 - lam), ro / (1.0 + lam))
    return v.mean(axis=1)


def _correlation(x: np.ndarray, y: np.ndarray, keep: np.ndarray, K: int) -> tuple[np.ndarray, np.ndarray]:
    """Σ y[t]·x[t − k] and Σ x[t − k]² over the kept t, k = −K … K (index k + K). The kept samples
    lie at least K from both ends (the caller's margin)."""
    num = np.zeros(2 * K + 1)
    den = np.zeros(2 * K + 1)
    t = np.flatnonzero(keep)
    for k in range(-K, K + 1):
        xk = x[t - k]
        num[k + K] = float(y[t] @ xk)
        den[k + K] = float(xk @ xk)
    return num, den


def estimate_latency(logs: Sequence[Log], ps: ParameterSet,
                     filt: Mapping[int, FilteredSignals]) -> float | None:
    """The speed source's latency L [s] from road drives (module docstring); positive: late.

    ``filt`` maps ``id(log)`` to the log's filtered signals (:func:`~._regressors.filter_signals`).
    None when the drives hold no acceleration above 1 m/s to correlate (the caller says so).
    """
    dt = logs[0].dt
    K = int(round(MAX_LAG_S / dt))
    num = np.zeros(2 * K + 1)
    den = np.zeros(2 * K + 1)
    for log in logs:
        if log.speed is None:
            raise IdentificationError("road drive without a speed signal: cannot estimate the speed latency",
                                      log.provenance.path)
        vs = np.asarray(log.speed, dtype=float)
        finite = np.isfinite(vs)
        idx = np.arange(log.n)
        vs = np.interp(idx, idx[finite], vs[finite]) if finite.any() else np.zeros(log.n)
        vw = wheel_side_speed(filt[id(log)], ps)
        (ax,) = smooth_derivatives(vw, dt, SIGMA_S, (1,))
        (ay,) = smooth_derivatives(vs, dt, SIGMA_S, (1,))
        margin = int(np.ceil(5.0 * SIGMA_S / dt)) + K
        keep = kept_samples(np.asarray(log.valid, dtype=bool) & finite, margin) & (np.abs(vs) > 1.0)
        if not keep.any():
            continue
        n_k, d_k = _correlation(ax - ax[keep].mean(), ay - ay[keep].mean(), keep, K)
        num += n_k
        den += d_k
    if not np.all(den > 0.0):
        return None
    # normalized by the shifted signal's energy over the same samples: the window is fixed on the
    # logged speed, so the plain sum may peak off the true lag where an acceleration is cut by it
    total = num / np.sqrt(den)
    k = int(np.argmax(total))
    if total[k] <= 0.0:
        return None
    frac = 0.0
    if 0 < k < 2 * K:  # parabola through the peak and its neighbours
        a, b, c = total[k - 1], total[k], total[k + 1]
        den = a - 2.0 * b + c
        frac = 0.5 * (a - c) / den if den < 0.0 else 0.0
    return float((k - K + frac) * dt)

"""Filtered linear-in-parameter regressions of one lift run (DESIGN §5).

Every term of one equation sees the same Gaussian filter ``g`` (its derivatives for derivative
terms, :mod:`._filters`), so each equation holds exactly for the filtered signals (subscript f):

    eq1   u_f        = L·i'_f + R·i_f + ke·θ̇e_f + c1                  Θ1 = [L, R, ke], c1
    eq2   i_f        = (Je/ke)·θ̈e_f + (fe/ke)·θ̇e_f + (K/ke)·Δθ_f + c2  Θ2 = [Je, fe, K]/ke, c2
    eq3   N·Δθ_f     = (Js/K)·θ̈s_f + (fs/K)·θ̇s_f + c3                  Θ3 = [Js, fs]/K, c3

(eq2 is ``ke·i = Je·θ̈e + fe·θ̇e + K·Δθ`` divided by ke, eq3 is ``N·K·Δθ = Js·θ̈s + fs·θ̇s``
divided by K, Δθ = θe − N·θs.) The chain is solved in sequence: ke from eq1 scales eq2, K from eq2
scales eq3. The intercepts c1, c2, c3 absorb voltage- and current-sensor offsets and a twist
offset of the encoder zeros (an unknown pre-twist of the shaft at power-on); they are nuisance
parameters.
Keeping the noisy current on the left of eq2 and the fine wheel encoder on the right of eq3 keeps
errors-in-variables small: only quantization noise of θe (through θ̈e_f) and current noise in
eq1 (through i'_f) are in regressors.

Measured (exact synthetic lift runs, :mod:`.synthetic`; 2 × 30 s at 1 kHz, each wheel ±10 % off the
reference; 16384/65536 counts/rev, σ_i = σ_u = 0.05): noise-free, every parameter within 0.01 %
at σ = 1–10 ms; with noise and quantization at σ = 5 ms, L, R, ke, Je, K, Js within 0.1 % and
fe, fs within 0.3 % (σ = 1 ms: Je −20 %, K +12 %, fs +13 %, the θ̈e quantization noise; σ = 2 ms:
under 1 %). The same regressions with Savitzky–Golay smoothing/derivatives (cubic, 31 / 51
samples at 1 kHz, not consistent with each other) give Je +13 / +27 %, K and Js −12 / −25 %; scipy's
``gaussian_filter1d(order=2)`` kernel (not moment-exact) gives Je −99.9 % on unwrapped angles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bgfdi_cli.identification._filters import edge, smooth_derivatives
from bgfdi_cli.logs._types import Log

#: parameter names of each regression's columns (ratio parameterization, see module doc)
EQ_COLUMNS: tuple[tuple[str, ...], ...] = (
    ("L", "R", "ke", "c1"),
    ("Je/ke", "fe/ke", "K/ke", "c2"),
    ("Js/K", "fs/K", "c3"),
)


@dataclass(frozen=True)
class LiftRegressors:
    """The three filtered regressions of one run, all four wheels.

    Attributes
    ----------
    time : ndarray, shape (m,) — time of the kept samples [s]
    psi : tuple of 3 ndarrays, shapes (4, m, p_k) — regressors Ψ of eq1..eq3, wheel-major
    y : tuple of 3 ndarrays, shapes (4, m) — left-hand sides Υ (V, A, rad)
    dt : float — sample period [s]
    sigma_s : float — Gaussian filter standard deviation [s]
    corr_samples : float — correlation length of filtered noise [samples], 2√π·σ/dt
    """

    time: np.ndarray
    psi: tuple[np.ndarray, np.ndarray, np.ndarray]
    y: tuple[np.ndarray, np.ndarray, np.ndarray]
    dt: float
    sigma_s: float
    corr_samples: float

    @property
    def m(self) -> int:
        """Number of kept samples."""
        return int(self.time.shape[0])


def kept_samples(valid: np.ndarray, margin: int) -> np.ndarray:
    """Boolean mask, shape (n,): valid samples at least ``margin`` samples from any invalid sample
    and from both ends of the run."""
    n = valid.shape[0]
    bad = np.ones(n + 2 * margin, dtype=bool)
    bad[margin:margin + n] = ~valid
    # distance to the nearest bad sample ≤ margin ⇔ a bad sample inside the window [k−m, k+m]
    c = np.concatenate([[0], np.cumsum(bad)])
    w = 2 * margin + 1
    count = c[w:] - c[:-w]
    return count[:n] == 0


@dataclass(frozen=True)
class FilteredSignals:
    """Gaussian-filtered signals of one log and their derivatives, each shape (4, n) (wheel-major):
    u0 [V]; i0 [A], i1 [A/s]; e1, e2 (θ̇e, θ̈e); s1, s2 (θ̇s, θ̈s); tw0 the filtered twist
    Δθ = θe − N·θs [rad] (filtered as one signal: cheaper, and no cancellation of large angles)."""

    u0: np.ndarray
    i0: np.ndarray
    i1: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    s1: np.ndarray
    s2: np.ndarray
    tw0: np.ndarray
    sigma_s: float


def filter_signals(log: Log, sigma_s: float, N: float) -> FilteredSignals:
    """Filter every signal of ``log`` by the same Gaussian (σ = ``sigma_s`` [s]) once; N gear ratio."""
    dt = log.dt

    def wm(x: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.asarray(x, dtype=float).T)

    u0, = smooth_derivatives(wm(log.voltage), dt, sigma_s, (0,), axis=-1)
    i0, i1 = smooth_derivatives(wm(log.current), dt, sigma_s, (0, 1), axis=-1)
    te, ts = wm(log.motor_angle), wm(log.wheel_angle)
    e1, e2 = smooth_derivatives(te, dt, sigma_s, (1, 2), axis=-1)
    s1, s2 = smooth_derivatives(ts, dt, sigma_s, (1, 2), axis=-1)
    tw0, = smooth_derivatives(te - N * ts, dt, sigma_s, (0,), axis=-1)
    return FilteredSignals(u0, i0, i1, e1, e2, s1, s2, tw0, sigma_s)


def lift_regressors(log: Log, N: float, sigma_s: float,
                    filtered: FilteredSignals | None = None) -> LiftRegressors:
    """Build the filtered regressions of eq1..eq3 for all wheels of one lift run.

    Parameters
    ----------
    log : Log — signals shape (n, 4); samples with ``log.valid`` False are excluded with a margin
    N : float — gear ratio
    sigma_s : float — Gaussian filter standard deviation [s] (same for every term)
    filtered : FilteredSignals, optional — ``filter_signals(log, sigma_s)`` if already computed
    """
    dt = log.dt
    f = filtered if filtered is not None else filter_signals(log, sigma_s, N)
    keep = kept_samples(np.asarray(log.valid, dtype=bool), edge(dt, sigma_s))
    idx = np.flatnonzero(keep)
    sel: slice | np.ndarray = (slice(idx[0], idx[-1] + 1) if idx.size and idx[-1] - idx[0] + 1 == idx.size
                               else keep)  # a view when the kept samples are contiguous

    def T(x: np.ndarray) -> np.ndarray:  # (4, n) → (4, m)
        return x[:, sel]

    d0 = T(f.tw0)  # Δθ_f = g * (θe − N·θs)
    ones = np.ones_like(d0)
    psi1 = np.stack([T(f.i1), T(f.i0), T(f.e1), ones], axis=-1)
    psi2 = np.stack([T(f.e2), T(f.e1), d0, ones], axis=-1)
    psi3 = np.stack([T(f.s2), T(f.s1), ones], axis=-1)
    return LiftRegressors(
        time=log.time[keep],
        psi=(psi1, psi2, psi3),
        y=(T(f.u0), T(f.i0), N * d0),
        dt=dt,
        sigma_s=sigma_s,
        corr_samples=2.0 * np.sqrt(np.pi) * sigma_s / dt,
    )


def default_sigma(dt: float) -> float:
    """Default filter σ [s]: 5 ms, and never under 2.5 samples.

    5 ms passes the 20 Hz shaft resonance at 95 % (gain exp(−(2π·20·0.005)²/2)) while cutting
    quantization noise of θ̈e by (σ/1 ms)^2.5 ≈ 56 against 1 ms.
    """
    return max(5e-3, 2.5 * dt)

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

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from bgfdi_cli.identification._estimators import LSStats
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
    from concurrent.futures import ThreadPoolExecutor

    dt = log.dt

    def wm(x: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.asarray(x, dtype=float).T)

    def run(jobs: tuple[tuple[str, tuple[int, ...]], ...]) -> list[tuple[np.ndarray, ...]]:
        out = []
        for name, orders in jobs:
            if name == "twist":  # Δθ = θe − N·θs, wheel-major, in one compiled pass
                x = np.empty((log.motor_angle.shape[1], log.n))
                _twist_rows(np.asarray(log.motor_angle, dtype=float),
                            np.asarray(log.wheel_angle, dtype=float), float(N), x)
            else:
                x = wm(getattr(log, name))
            out.append(smooth_derivatives(x, dt, sigma_s, orders, axis=-1))
        return out

    # the compiled filters release the GIL: two threads of about equal work
    with ThreadPoolExecutor(2) as pool:
        fa = pool.submit(run, (("current", (0, 1)), ("voltage", (0,)), ("twist", (0,))))
        fb = pool.submit(run, (("motor_angle", (1, 2)), ("wheel_angle", (1, 2))))
        ((i0, i1), (u0,), (tw0,)), ((e1, e2), (s1, s2)) = fa.result(), fb.result()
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


@njit(cache=True, nogil=True)
def _twist_rows(te: np.ndarray, ts: np.ndarray, N: float, out: np.ndarray) -> None:
    """out[j, k] = te[k, j] − N·ts[k, j] (as ``te.T − N * ts.T``)."""
    for k in range(te.shape[0]):
        for j in range(te.shape[1]):
            out[j, k] = te[k, j] - N * ts[k, j]


@njit(cache=True, nogil=True)
def _window_grams(u0: np.ndarray, i0: np.ndarray, i1: np.ndarray, e1: np.ndarray, e2: np.ndarray,
                  s1: np.ndarray, s2: np.ndarray, tw: np.ndarray, N: float, idx: np.ndarray,
                  bounds: np.ndarray, G: np.ndarray, b: np.ndarray, yy: np.ndarray) -> None:
    """ΨᵀΨ, Ψᵀy, yᵀy of eq1..eq3 of one wheel over the windows [bounds[w], bounds[w+1]) of the
    kept samples idx, straight from the filtered columns (no stacked Ψ): G (nw + 1, 3, 4, 4),
    b (nw + 1, 3, 4), yy (nw + 1, 3); row nw holds eq3 over all kept samples in one sum (the
    wheel-side check). Every sum in the order of :func:`~._estimators._gram4` /
    :func:`~._estimators._gram3` on the stacked Ψ of :func:`lift_regressors` over the same
    samples, so the statistics are bit for bit theirs (the intercept column is exactly 1)."""
    nw = bounds.shape[0] - 1
    f00 = f01 = f11 = fb0 = fb1 = fb2 = fyy = f02 = f12 = f22 = 0.0
    for w in range(nw):
        # eq1: [i', i, θ̇e, 1] → u;  eq2: [θ̈e, θ̇e, Δθ, 1] → i;  eq3: [θ̈s, θ̇s, 1] → N·Δθ
        a00 = a01 = a02 = a03 = a11 = a12 = a13 = a22 = a23 = a33 = 0.0
        ab0 = ab1 = ab2 = ab3 = ayy = 0.0
        c00 = c01 = c02 = c03 = c11 = c12 = c13 = c22 = c23 = c33 = 0.0
        cb0 = cb1 = cb2 = cb3 = cyy = 0.0
        d00 = d01 = d02 = d11 = d12 = d22 = 0.0
        db0 = db1 = db2 = dyy = 0.0
        for q in range(bounds[w], bounds[w + 1]):
            k = idx[q]
            one = 1.0
            # eq1
            yk = u0[k]
            p0, p1, p2 = i1[k], i0[k], e1[k]
            ayy += yk * yk
            ab0 += p0 * yk
            ab1 += p1 * yk
            ab2 += p2 * yk
            ab3 += one * yk
            a00 += p0 * p0
            a01 += p0 * p1
            a02 += p0 * p2
            a03 += p0 * one
            a11 += p1 * p1
            a12 += p1 * p2
            a13 += p1 * one
            a22 += p2 * p2
            a23 += p2 * one
            a33 += one * one
            # eq2
            yk = i0[k]
            t = tw[k]
            p0, p1, p2 = e2[k], e1[k], t
            cyy += yk * yk
            cb0 += p0 * yk
            cb1 += p1 * yk
            cb2 += p2 * yk
            cb3 += one * yk
            c00 += p0 * p0
            c01 += p0 * p1
            c02 += p0 * p2
            c03 += p0 * one
            c11 += p1 * p1
            c12 += p1 * p2
            c13 += p1 * one
            c22 += p2 * p2
            c23 += p2 * one
            c33 += one * one
            # eq3 (window and whole run)
            yk = N * t
            p0, p1 = s2[k], s1[k]
            dyy += yk * yk
            db0 += p0 * yk
            db1 += p1 * yk
            db2 += one * yk
            d00 += p0 * p0
            d01 += p0 * p1
            d02 += p0 * one
            d11 += p1 * p1
            d12 += p1 * one
            d22 += one * one
            fyy += yk * yk
            fb0 += p0 * yk
            fb1 += p1 * yk
            fb2 += one * yk
            f00 += p0 * p0
            f01 += p0 * p1
            f02 += p0 * one
            f11 += p1 * p1
            f12 += p1 * one
            f22 += one * one
        _put4(G[w, 0], b[w, 0], a00, a01, a02, a03, a11, a12, a13, a22, a23, a33, ab0, ab1, ab2, ab3)
        _put4(G[w, 1], b[w, 1], c00, c01, c02, c03, c11, c12, c13, c22, c23, c33, cb0, cb1, cb2, cb3)
        _put3(G[w, 2], b[w, 2], d00, d01, d02, d11, d12, d22, db0, db1, db2)
        yy[w, 0], yy[w, 1], yy[w, 2] = ayy, cyy, dyy
    _put3(G[nw, 2], b[nw, 2], f00, f01, f02, f11, f12, f22, fb0, fb1, fb2)
    yy[nw, 2] = fyy


@njit(cache=True, nogil=True)
def _put4(G: np.ndarray, b: np.ndarray, g00: float, g01: float, g02: float, g03: float, g11: float,
          g12: float, g13: float, g22: float, g23: float, g33: float, b0: float, b1: float,
          b2: float, b3: float) -> None:
    G[0, 0], G[0, 1], G[0, 2], G[0, 3] = g00, g01, g02, g03
    G[1, 0], G[1, 1], G[1, 2], G[1, 3] = g01, g11, g12, g13
    G[2, 0], G[2, 1], G[2, 2], G[2, 3] = g02, g12, g22, g23
    G[3, 0], G[3, 1], G[3, 2], G[3, 3] = g03, g13, g23, g33
    b[0], b[1], b[2], b[3] = b0, b1, b2, b3


@njit(cache=True, nogil=True)
def _put3(G: np.ndarray, b: np.ndarray, g00: float, g01: float, g02: float, g11: float,
          g12: float, g22: float, b0: float, b1: float, b2: float) -> None:
    G[0, 0], G[0, 1], G[0, 2] = g00, g01, g02
    G[1, 0], G[1, 1], G[1, 2] = g01, g11, g12
    G[2, 0], G[2, 1], G[2, 2] = g02, g12, g22
    b[0], b[1], b[2] = b0, b1, b2


@dataclass(frozen=True)
class LiftRun:
    """What :func:`~._identify.identify` needs of one lift run, without the stacked Ψ of
    :class:`LiftRegressors`: the filtered signals, the kept samples and, per wheel, the
    sufficient statistics of eq1..eq3 over each window (``windows[j][w][eq]``, :class:`LSStats`)
    and of eq3 over the whole run (``eq3[j]``).

    ``column(eq, c, j)`` / ``lhs(eq, j)`` give a column of Ψ / Υ of wheel j over the kept samples
    (the values :func:`lift_regressors` stacks)."""

    time: np.ndarray
    f: FilteredSignals
    sel: slice | np.ndarray
    N: float
    dt: float
    sigma_s: float
    corr_samples: float
    windows: tuple[tuple[tuple[LSStats, LSStats, LSStats], ...], ...]
    eq3: tuple[LSStats, ...]

    @property
    def m(self) -> int:
        """Number of kept samples."""
        return int(self.time.shape[0])

    def column(self, eq: int, c: int, j: int) -> np.ndarray:
        """Column c of Ψ of eq (0-based) for wheel j, shape (m,) (a view when possible)."""
        f = self.f
        src = ((f.i1, f.i0, f.e1), (f.e2, f.e1, f.tw0), (f.s2, f.s1))[eq]
        if c == len(src):
            return np.ones(self.m)
        return src[c][j, self.sel]

    def lhs(self, eq: int, j: int) -> np.ndarray:
        """Υ of eq for wheel j, shape (m,)."""
        f = self.f
        if eq == 2:
            return self.N * f.tw0[j, self.sel]
        return (f.u0, f.i0)[eq][j, self.sel]

    def psi(self, eq: int, j: int, rows: slice | None = None) -> np.ndarray:
        """Ψ of eq for wheel j, shape (m, p) (rows: a slice of the kept samples)."""
        rs = slice(None) if rows is None else rows
        p = len(EQ_COLUMNS[eq])
        return np.stack([self.column(eq, c, j)[rs] for c in range(p)], axis=-1)


def lift_run_stats(log: Log, N: float, sigma_s: float, filtered: FilteredSignals,
                   n_windows: Callable[[int], int]) -> LiftRun:
    """:class:`LiftRun` of one lift run: kept samples as :func:`lift_regressors` keeps them, the
    window statistics (``n_windows(m)`` equal windows of the m kept samples, bounds
    ``linspace(0, m, nw + 1)``) from one compiled pass per wheel, the wheels on two threads."""
    from concurrent.futures import ThreadPoolExecutor

    dt = log.dt
    f = filtered
    keep = kept_samples(np.asarray(log.valid, dtype=bool), edge(dt, sigma_s))
    idx = np.flatnonzero(keep)
    contiguous = bool(idx.size and idx[-1] - idx[0] + 1 == idx.size)
    sel: slice | np.ndarray = slice(idx[0], idx[-1] + 1) if contiguous else keep
    m = int(idx.size)
    nw = n_windows(m)
    bounds = np.linspace(0, m, nw + 1).astype(np.int64)
    G = np.zeros((4, nw + 1, 3, 4, 4))
    b = np.zeros((4, nw + 1, 3, 4))
    yy = np.zeros((4, nw + 1, 3))

    def wheel(j: int) -> None:
        _window_grams(f.u0[j], f.i0[j], f.i1[j], f.e1[j], f.e2[j], f.s1[j], f.s2[j], f.tw0[j],
                      float(N), idx, bounds, G[j], b[j], yy[j])

    with ThreadPoolExecutor(2) as pool:
        list(pool.map(wheel, range(4)))
    sizes = np.diff(bounds)
    P = (4, 4, 3)

    def stats(j: int, w: int, eq: int, n: int) -> LSStats:
        p = P[eq]
        return LSStats(G[j, w, eq, :p, :p].copy(), b[j, w, eq, :p].copy(), float(yy[j, w, eq]), n)

    windows = tuple(tuple(tuple(stats(j, w, eq, int(sizes[w])) for eq in range(3)) for w in range(nw))
                    for j in range(4))
    eq3 = tuple(stats(j, nw, 2, m) for j in range(4))
    return LiftRun(time=log.time[keep], f=f, sel=sel, N=float(N), dt=dt, sigma_s=sigma_s,
                   corr_samples=2.0 * np.sqrt(np.pi) * sigma_s / dt, windows=windows, eq3=eq3)

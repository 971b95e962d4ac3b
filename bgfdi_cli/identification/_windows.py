"""One lift run as identification uses it (:class:`LiftRun`): the kept samples, the filtered
signals, and the sufficient statistics ΨᵀΨ, Ψᵀy, yᵀy of each lift regression
(:data:`bgfdi_cli.model.REGRESSIONS`) per window, summed straight from the filtered columns by
one compiled pass per wheel (no stacked Ψ), bit for bit those of the stacked regressors of
:func:`~._regressors.lift_regressors` (docs/design.md §5)."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numba import njit

from bgfdi_cli.identification._estimators import LSStats
from bgfdi_cli.identification._regressors import EQ_COLUMNS, FilteredSignals, kept_selection
from bgfdi_cli.logs import Log
from bgfdi_cli.model import ARRS, REGRESSIONS

#: the regressions' shape :func:`_window_grams` is written for: regressor columns (without the
#: intercept) of each regression, and the index of the one also summed over the whole run (the
#: ARR with the tire term, checked on the lift). A general kernel over the model's term lists
#: (columns and accumulators in arrays) measured 4.5× slower than this one (30.7 ms against 6.8 ms
#: per wheel of a 10-minute 500 Hz run, benchmarks/bench_estimators.py).
GRAM_SHAPE = ((3, 3, 2), 2)


def _check_gram_shape() -> int:
    """The index of the regression summed over the whole run, after checking that the model's
    regressions have the shape :func:`_window_grams` is written for (an AssertionError otherwise:
    a change of the model must change the kernel)."""
    shape = tuple(len(r.columns) for r in REGRESSIONS)
    whole = [k for k, a in enumerate(ARRS) if a.tire is not None]
    if (shape, whole) != (GRAM_SHAPE[0], [GRAM_SHAPE[1]]):
        raise AssertionError(f"_window_grams is written for regressions of {GRAM_SHAPE[0]} columns with the "
                             f"tire term in ARR {GRAM_SHAPE[1] + 1}; the model has {shape}, tire in {whole}")
    return GRAM_SHAPE[1]


@njit(cache=True, nogil=True)
def _window_grams(ys: tuple, gains: np.ndarray, x1: tuple, x2: tuple, x3: tuple, idx: np.ndarray,
                  bounds: np.ndarray, G: np.ndarray, b: np.ndarray, yy: np.ndarray) -> None:
    """ΨᵀΨ, Ψᵀy, yᵀy of the three regressions of one wheel over the windows [bounds[w], bounds[w+1])
    of the kept samples idx, straight from the filtered columns (no stacked Ψ).

    ys : the three left-hand sides' signals (n,), y = gains[e]·ys[e]; x1, x2, x3 : the regressor
    columns (n,) of each regression, in order (3, 3 and 2; an intercept column of ones follows
    each). G (nw + 1, 3, 4, 4), b (nw + 1, 3, 4), yy (nw + 1, 3); row nw holds the third regression
    over all kept samples in one sum (the wheel-side check). The sums continue from the values in
    G, b, yy (zeros for one pass over a whole run; a run in blocks carries them from block to
    block, the windows' bounds then local to the block: the same sums in the same order, the same
    bits). Every sum in the order of
    :func:`~._estimators._gram` on the stacked Ψ of :func:`lift_regressors` over the same samples,
    so the statistics are bit for bit its (the intercept column is exactly 1)."""
    nw = bounds.shape[0] - 1
    # the sums continue from G, b, yy (zeros for a whole run; a block's carries the sums so far)
    f00, f01, f02, f11, f12, f22 = G[nw, 2, 0, 0], G[nw, 2, 0, 1], G[nw, 2, 0, 2], G[nw, 2, 1, 1], \
        G[nw, 2, 1, 2], G[nw, 2, 2, 2]
    fb0, fb1, fb2, fyy = b[nw, 2, 0], b[nw, 2, 1], b[nw, 2, 2], yy[nw, 2]
    ya, yc, yd = ys[0], ys[1], ys[2]
    ga, gc, gd = gains[0], gains[1], gains[2]
    xa0, xa1, xa2 = x1[0], x1[1], x1[2]
    xc0, xc1, xc2 = x2[0], x2[1], x2[2]
    xd0, xd1 = x3[0], x3[1]
    for w in range(nw):
        if bounds[w + 1] <= bounds[w]:
            continue  # no sample of this window here: its sums as they are
        A, C, D = G[w, 0], G[w, 1], G[w, 2]
        a00, a01, a02, a03, a11, a12, a13, a22, a23, a33 = A[0, 0], A[0, 1], A[0, 2], A[0, 3], A[1, 1], \
            A[1, 2], A[1, 3], A[2, 2], A[2, 3], A[3, 3]
        ab0, ab1, ab2, ab3, ayy = b[w, 0, 0], b[w, 0, 1], b[w, 0, 2], b[w, 0, 3], yy[w, 0]
        c00, c01, c02, c03, c11, c12, c13, c22, c23, c33 = C[0, 0], C[0, 1], C[0, 2], C[0, 3], C[1, 1], \
            C[1, 2], C[1, 3], C[2, 2], C[2, 3], C[3, 3]
        cb0, cb1, cb2, cb3, cyy = b[w, 1, 0], b[w, 1, 1], b[w, 1, 2], b[w, 1, 3], yy[w, 1]
        d00, d01, d02, d11, d12, d22 = D[0, 0], D[0, 1], D[0, 2], D[1, 1], D[1, 2], D[2, 2]
        db0, db1, db2, dyy = b[w, 2, 0], b[w, 2, 1], b[w, 2, 2], yy[w, 2]
        for q in range(bounds[w], bounds[w + 1]):
            k = idx[q]
            one = 1.0
            # first regression: [x1, 1] → y1
            yk = ga * ya[k]
            p0, p1, p2 = xa0[k], xa1[k], xa2[k]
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
            # second regression: [x2, 1] → y2
            yk = gc * yc[k]
            p0, p1, p2 = xc0[k], xc1[k], xc2[k]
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
            # third regression: [x3, 1] → y3 (window and whole run)
            yk = gd * yd[k]
            p0, p1 = xd0[k], xd1[k]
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
    """What identification needs of one lift run, without the stacked Ψ of
    :class:`LiftRegressors`: the filtered signals, the kept samples and, per wheel, the
    sufficient statistics of each regression over each window (``windows[j][w][eq]``,
    :class:`LSStats`) and of the wheel-side regression over the whole run (``eq3[j]``).

    ``column(eq, c, j)`` / ``lhs(eq, j)`` give a column of Ψ / Υ of wheel j over the kept samples
    (the values :func:`lift_regressors` stacks). A run identified in blocks keeps only every
    ``step``-th kept sample of ``time`` and the filtered signals (the report's fit traces);
    ``motor_rms`` (4,) is each wheel's RMS filtered motor speed θ̇e over the kept samples [rad/s]."""

    time: np.ndarray
    f: FilteredSignals
    sel: slice | np.ndarray
    N: float
    dt: float
    sigma_s: float
    corr_samples: float
    windows: tuple[tuple[tuple[LSStats, ...], ...], ...]
    eq3: tuple[LSStats, ...]
    motor_rms: np.ndarray
    kept: int
    step: int = 1

    @property
    def m(self) -> int:
        """Number of kept samples."""
        return self.kept

    def trace_rows(self, points: int = 4000) -> slice:
        """The rows of ``time`` / ``column`` of the report's fit traces: every ⌊m / points⌋-th kept
        sample (a run in blocks holds just those)."""
        return slice(None, None, max(1, self.m // points) // self.step)

    def column(self, eq: int, c: int, j: int) -> np.ndarray:
        """Column c of Ψ of regression eq (0-based) for wheel j, shape (m,) (a view when possible;
        the last column is the intercept's ones)."""
        cols = REGRESSIONS[eq].columns
        if c == len(cols):
            return np.ones(self.time.shape[0])
        return self.f(cols[c].signal, cols[c].order)[j, self.sel]

    def lhs(self, eq: int, j: int) -> np.ndarray:
        """Υ of regression eq for wheel j, shape (m,): the left-hand side's signal, times N when
        its term is geared (eq3's N·Δθ)."""
        t = REGRESSIONS[eq].lhs
        y = self.f(t.signal, t.order)[j, self.sel]
        return self.N * y if t.geared else y

    def psi(self, eq: int, j: int, rows: slice | None = None) -> np.ndarray:
        """Ψ of regression eq for wheel j, shape (m, p) (rows: a slice of the kept samples)."""
        rs = slice(None) if rows is None else rows
        p = len(EQ_COLUMNS[eq])
        return np.stack([self.column(eq, c, j)[rs] for c in range(p)], axis=-1)


def lift_run_stats(log: Log, N: float, sigma_s: float, filtered: FilteredSignals,
                   n_windows: Callable[[int], int]) -> LiftRun:
    """:class:`LiftRun` of one lift run: kept samples as :func:`lift_regressors` keeps them, the
    window statistics (``n_windows(m)`` equal windows of the m kept samples, bounds
    ``linspace(0, m, nw + 1)``) from one compiled pass per wheel, the wheels on two threads."""
    f = filtered
    keep, idx, sel = kept_selection(log, sigma_s)
    m = int(idx.size)
    bounds = np.linspace(0, m, n_windows(m) + 1).astype(np.int64)
    sums = GramSums(len(bounds) - 1, N)
    sums.add(f, idx, bounds)
    e1 = f("motor_angle", 1)
    rms = np.array([np.sqrt(np.mean(e1[j, sel] * e1[j, sel])) for j in range(4)])
    return sums.run(log.time[keep], f, sel, N, log.dt, sigma_s, bounds, rms)


class GramSums:
    """The window statistics of one run's four wheels (:func:`_window_grams`), summed over the
    kept samples in one pass or block after block."""

    def __init__(self, nw: int, N: float) -> None:
        _check_gram_shape()
        self.G = np.zeros((4, nw + 1, 3, 4, 4))
        self.b = np.zeros((4, nw + 1, 3, 4))
        self.yy = np.zeros((4, nw + 1, 3))
        self.gains = np.array([float(N) if r.lhs.geared else 1.0 for r in REGRESSIONS])

    def add(self, f: FilteredSignals, idx: np.ndarray, bounds: np.ndarray) -> None:
        """Add the kept samples idx (indices into f's columns, in order) cut by bounds (nw + 1,)
        (positions in idx; a block's bounds are the run's less the kept samples before it,
        clipped to [0, idx.size]); the wheels on two threads."""
        def wheel(j: int) -> None:
            x = f.wheel(j)
            ys = tuple(x(r.lhs.signal, r.lhs.order) for r in REGRESSIONS)
            cols = [tuple(x(t.signal, t.order) for t in r.columns) for r in REGRESSIONS]
            _window_grams(ys, self.gains, *cols, idx, bounds, self.G[j], self.b[j], self.yy[j])

        with ThreadPoolExecutor(2) as pool:
            list(pool.map(wheel, range(4)))

    def run(self, time: np.ndarray, f: FilteredSignals, sel: slice | np.ndarray, N: float, dt: float,
            sigma_s: float, bounds: np.ndarray, motor_rms: np.ndarray, step: int = 1) -> LiftRun:
        """The :class:`LiftRun` of these sums (windows cut at ``bounds``)."""
        return _lift_run(self.G, self.b, self.yy, bounds, time, f, sel, N, dt, sigma_s, motor_rms, step)


def _lift_run(G: np.ndarray, b: np.ndarray, yy: np.ndarray, bounds: np.ndarray, time: np.ndarray,
              f: FilteredSignals, sel: slice | np.ndarray, N: float, dt: float, sigma_s: float,
              motor_rms: np.ndarray, step: int) -> LiftRun:
    whole = _check_gram_shape()
    nw = len(bounds) - 1
    m = int(bounds[-1])
    sizes = np.diff(bounds)
    P = tuple(len(r.columns) + 1 for r in REGRESSIONS)

    def stats(j: int, w: int, eq: int, n: int) -> LSStats:
        p = P[eq]
        return LSStats(G[j, w, eq, :p, :p].copy(), b[j, w, eq, :p].copy(), float(yy[j, w, eq]), n)

    windows = tuple(tuple(tuple(stats(j, w, eq, int(sizes[w])) for eq in range(len(P))) for w in range(nw))
                    for j in range(4))
    eq3 = tuple(stats(j, nw, whole, m) for j in range(4))
    return LiftRun(time=time, f=f, sel=sel, N=float(N), dt=dt, sigma_s=sigma_s,
                   corr_samples=2.0 * np.sqrt(np.pi) * sigma_s / dt, windows=windows, eq3=eq3,
                   motor_rms=motor_rms, kept=m, step=step)

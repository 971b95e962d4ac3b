"""The Gaussian smoothing and derivative filters with exact low-order moments: one kernel builder,
one FIR.

A signal and its first two derivatives through the same Gaussian g of standard deviation σ:
``g*x``, ``g'*x``, ``g''*x``, zero-phase and consistent (``(g*x)' = g'*x``), so every term of an
equation filtered this way sees the same filter and the same (zero) lag. The residual engine and
identification both filter through :func:`smooth_derivatives`.

The kernels are sampled on ±5σ and corrected so that each is exact on polynomials of degree ≤ 2.
In correlation form ``y[i] = Σ_n w[n]·x[i + n]`` (n = −M..M):

    order 0:  Σ w = 1
    order 1:  Σ w = 0,  Σ n·w = 1                (per sample; divided by dt)
    order 2:  Σ w = 0,  Σ n·w = 0,  Σ n²·w = 2   (per sample; divided by dt²)

Without that correction (``scipy.ndimage.gaussian_filter1d(order=k)``, truncated at 4σ) the
second-derivative kernel sums to −5.9e−5 instead of 0 and its second moment is 0.995 instead of 1:
an unwrapped encoder angle of 170 rad sampled at 1 kHz then gets a second-derivative error of
~1e4 rad/s², and a linear ARR evaluated on noise-free model data is far from zero. With it, it is
zero to rounding.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

#: Kernel half-width in standard deviations. At 4σ the second-derivative kernel departs from the
#: exact derivative of the smoothing kernel by 3e−4 at 7 Hz, at 5σ by < 1e−4.
TRUNCATE = 5.0


def gaussian_kernels(sigma_n: float, truncate: float = TRUNCATE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Moment-exact Gaussian kernels (w0, w1, w2), each shape (2M+1,), M = max(1, ⌈truncate·σn⌉).

    sigma_n : standard deviation [samples], ≥ 0.5. Correlation form ``y[i] = Σ_n w[n]·x[i + n]``,
    n = −M..M, in per-sample units (divide the output of w1 by dt and of w2 by dt²); w0 and w2 are
    symmetric, w1 antisymmetric, to the bit. ValueError below half a sample.
    """
    if not sigma_n >= 0.5:
        raise ValueError(f"filter sigma {sigma_n} samples is below half a sample")
    M = max(1, int(math.ceil(truncate * sigma_n)))
    # built in convolution form h[k] = w[−k] (k = −M..M), then reversed: the same numbers as the
    # residual engine has always used
    k = np.arange(-M, M + 1, dtype=float)
    phi = np.exp(-0.5 * (k / sigma_n) ** 2)
    h0 = phi / phi.sum()  # Σ h0 = 1
    h1 = -k * h0  # ∝ g'(k)
    h1 /= -(k * h1).sum()  # Σ k·h1 = −1, i.e. Σ n·w1 = 1: exact on ramps
    # g''(k) ∝ (k²/σ⁴ − 1/σ²)·g: fit h2 = a·k²·h0 − b·h0 with Σ h2 = 0 and Σ k²·h2 = 2
    e = k**2 * h0
    A, B, C, D = e.sum(), h0.sum(), (k**2 * e).sum(), e.sum()
    a, b = np.linalg.solve(np.array([[A, -B], [C, -D]]), np.array([0.0, 2.0]))
    h2 = a * e - b * h0
    return h0[::-1].copy(), h1[::-1].copy(), h2[::-1].copy()


def edge(dt: float, sigma_s: float, truncate: float = TRUNCATE) -> int:
    """Samples at each end (and around a masked sample) that the kernel's support reaches:
    ⌈truncate·σ/dt⌉."""
    return int(math.ceil(truncate * sigma_s / dt))


# The FIR. The interior of the signal goes in blocks of _B samples: the accumulator of a block stays
# in L1 cache and the loop over its samples vectorizes (one tap at a time, k = 1, …, R). Every output
# sums its taps in the same order k = 0, 1, …, R whatever the path (interior block or a block within
# R of an end). ``contract`` lets LLVM fuse each multiply-add (FMA where the CPU has it: ~1.5×
# faster; the last bit may differ from separate operations, results are the same for the same
# machine and inputs). Two hand-written variants were measured by benchmarks/bench_filters.py on
# the engine's workload (1M samples, two outputs of one signal, σ = 5 ms at 1 kHz: 25 taps a side,
# and 20 ms: 100 taps; same bits; three runs on a shared 2-core machine): the taps four at a time
# (one load and store of the accumulator per four taps) 1.06–1.07× at 5 ms, 1.17–1.25× at 20 ms —
# dropped; two kernels in one pass over x (:func:`_conv_pair`, its loads shared) 1.22–1.28× at
# 5 ms, 1.71–1.82× at 20 ms — kept for kernels of at least PAIR_MIN_TAPS taps a side (r1's 4σ
# filter at 1 kHz), where it is over 1.5×. The loop is bound by its two multiply-adds per tap.
_B = 1024
_FM = {"contract"}
#: half-width [taps] from which two orders of one signal go through one fused pass (≥ 1.5× there)
PAIR_MIN_TAPS = 100


@njit(cache=True, nogil=True, fastmath=_FM)
def _conv_sym(x: np.ndarray, h: np.ndarray, sign: float, scale: float, offset: float) -> np.ndarray:
    """``y[t] = scale·(h[0]·x[t] + Σ_{k=1..R} h[k]·(x[t − k] + sign·x[t + k])) + offset``.

    A symmetric (sign = +1) or antisymmetric (sign = −1) kernel of half-width R given for k = 0..R
    in convolution form, i.e. ``Σ_k h[k]·x[t − k]`` over k = −R..R; x is held at its end values
    beyond the edges (``mode="nearest"``). x : shape (n,), contiguous. Releases the GIL.
    """
    n = x.shape[0]
    R = h.shape[0] - 1
    y = np.empty(n)
    acc = np.empty(_B)
    for b0 in range(0, n, _B):
        b1 = min(b0 + _B, n)
        m = b1 - b0
        for t in range(m):
            acc[t] = h[0] * x[b0 + t]
        if b0 >= R and b1 <= n - R:
            for k in range(1, R + 1):
                hk = h[k]
                # views (not x[b0 + t − k]): unsigned offsets, so the loop vectorizes
                lo = x[b0 - k:b1 - k]
                hi = x[b0 + k:b1 + k]
                for t in range(m):
                    acc[t] += hk * (lo[t] + sign * hi[t])
        else:  # a block within R of an end: indices clamped to the end samples
            for k in range(1, R + 1):
                hk = h[k]
                for t in range(m):
                    tt = b0 + t
                    acc[t] += hk * (x[max(tt - k, 0)] + sign * x[min(tt + k, n - 1)])
        for t in range(m):
            y[b0 + t] = scale * acc[t] + offset
    return y


@njit(cache=True, nogil=True, fastmath=_FM)
def _conv_pair(x: np.ndarray, ha: np.ndarray, hb: np.ndarray, sa: float, sb: float,
               ca: float, cb: float, oa: float, ob: float) -> tuple[np.ndarray, np.ndarray]:
    """Two kernels of the same half-width on one signal in one pass, the loads of x shared:
    ``(ca·Σ ha… + oa, cb·Σ hb… + ob)`` as two calls of :func:`_conv_sym`, the same sums in the same
    order (the same bits), two taps at a time. Used for long kernels only (see above)."""
    n = x.shape[0]
    R = ha.shape[0] - 1
    ya = np.empty(n)
    yb = np.empty(n)
    acc_a = np.empty(_B)
    acc_b = np.empty(_B)
    for b0 in range(0, n, _B):
        b1 = min(b0 + _B, n)
        m = b1 - b0
        for t in range(m):
            acc_a[t] = ha[0] * x[b0 + t]
            acc_b[t] = hb[0] * x[b0 + t]
        if b0 >= R and b1 <= n - R:
            k = 1
            while k + 1 <= R:
                a1, a2, c1, c2 = ha[k], ha[k + 1], hb[k], hb[k + 1]
                l1 = x[b0 - k:b1 - k]
                u1 = x[b0 + k:b1 + k]
                l2 = x[b0 - k - 1:b1 - k - 1]
                u2 = x[b0 + k + 1:b1 + k + 1]
                for t in range(m):
                    lo1, hi1, lo2, hi2 = l1[t], u1[t], l2[t], u2[t]
                    s = acc_a[t]
                    q = acc_b[t]
                    s = s + a1 * (lo1 + sa * hi1)
                    q = q + c1 * (lo1 + sb * hi1)
                    s = s + a2 * (lo2 + sa * hi2)
                    q = q + c2 * (lo2 + sb * hi2)
                    acc_a[t] = s
                    acc_b[t] = q
                k += 2
            while k <= R:
                l1 = x[b0 - k:b1 - k]
                u1 = x[b0 + k:b1 + k]
                for t in range(m):
                    acc_a[t] += ha[k] * (l1[t] + sa * u1[t])
                    acc_b[t] += hb[k] * (l1[t] + sb * u1[t])
                k += 1
        else:
            for k in range(1, R + 1):
                for t in range(m):
                    tt = b0 + t
                    lo1 = x[max(tt - k, 0)]
                    hi1 = x[min(tt + k, n - 1)]
                    acc_a[t] += ha[k] * (lo1 + sa * hi1)
                    acc_b[t] += hb[k] * (lo1 + sb * hi1)
        for t in range(m):
            ya[b0 + t] = ca * acc_a[t] + oa
            yb[b0 + t] = cb * acc_b[t] + ob
    return ya, yb


def _filter_row(row: np.ndarray, halves: list[np.ndarray], dt: float, orders: tuple[int, ...],
                origin: float | None = None) -> list[np.ndarray]:
    """Every order of one contiguous row (shape (n,)) through :func:`_conv_sym`; ``origin``: the
    value subtracted first (default the row's first sample)."""
    x0 = float(row[0]) if origin is None else float(origin)
    if x0 != 0.0 or math.copysign(1.0, x0) < 0.0:  # x − (+0.0) is x, bit for bit
        # filter x − x[0] and add x[0] back to the smoothed signal (d/dt of a constant is 0): an
        # unwrapped angle of hundreds of rad keeps its derivatives' rounding at the signal's scale
        row = row - x0
    sign = (1.0, -1.0, 1.0)  # w0, w2 symmetric, w1 antisymmetric
    if len(orders) == 2 and halves[0].shape[0] - 1 >= PAIR_MIN_TAPS:
        ka, kb = orders
        return list(_conv_pair(row, halves[ka], halves[kb], sign[ka], sign[kb], 1.0 / dt**ka, 1.0 / dt**kb,
                               x0 if ka == 0 else 0.0, x0 if kb == 0 else 0.0))
    return [_conv_sym(row, halves[k], sign[k], 1.0 / dt**k, x0 if k == 0 else 0.0) for k in orders]


@functools.lru_cache(maxsize=64)
def _halves(sigma_n: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernels of :func:`gaussian_kernels` in convolution form, h[k] = w[−k], k = 0..M, made
    once per σ [samples]: the ranking filters hundreds of short stretches with the same few σ,
    where building the kernels cost as much as filtering. Read by the FIR kernels only (never
    written)."""
    w = gaussian_kernels(sigma_n)
    M = w[0].shape[0] // 2
    return w[0][M::-1].copy(), w[1][M::-1].copy(), w[2][M::-1].copy()


def smooth_derivatives(
    x: np.ndarray, dt: float, sigma_s: float, orders: tuple[int, ...] = (0, 1, 2), axis: int = 0,
    *, origin: float | np.ndarray | None = None,
) -> tuple[np.ndarray, ...]:
    """Gaussian-filtered signal(s) and consistent first and second derivatives.

    Parameters
    ----------
    x : ndarray, any shape with time along ``axis`` (default 0), n samples
        Uniformly sampled signal(s); every other axis is a separate signal.
    dt : float
        Sample period [s].
    sigma_s : float
        Gaussian standard deviation [s] (gain ``exp(−(2πfσ)²/2)``, −3 dB at f ≈ 0.1325/σ), at
        least half a sample.
    orders : tuple of int
        Derivative orders wanted, each 0, 1 or 2.
    origin : float or ndarray, optional
        The value subtracted before filtering and added back to the smoothed signal, default each
        signal's first sample: a float for one signal (x 1-D), else one value per signal (the shape
        of ``x`` without ``axis``). A block of a longer signal filtered with the whole signal's
        first samples gives the whole signal's outputs bit for bit at least :func:`edge` samples
        from the block's ends.

    Returns
    -------
    tuple of ndarray, one per order, each the shape of ``x`` (C-contiguous):
    ``dᵏ/dtᵏ (g * x)`` [unit of x / sᵏ]. The end samples are held beyond the edges
    (``mode="nearest"``): the first and last :func:`edge` samples see them and are not data.
    """
    x = np.asarray(x, dtype=float)
    if any(k not in (0, 1, 2) for k in orders):
        raise ValueError(f"derivative orders must be 0, 1 or 2, got {orders!r}")
    halves = list(_halves(sigma_s / dt))
    if x.ndim == 1:  # one signal: the kernel's outputs are the result (no copy)
        return tuple(_filter_row(np.ascontiguousarray(x), halves, dt, orders,
                                 None if origin is None else float(np.asarray(origin))))
    xt = np.moveaxis(x, axis, -1)
    rows = xt.reshape(-1, xt.shape[-1])
    org = None if origin is None else np.asarray(origin, dtype=float).reshape(-1)
    out = np.empty((len(orders), *rows.shape))
    for j in range(rows.shape[0]):
        for o, y in enumerate(_filter_row(np.ascontiguousarray(rows[j]), halves, dt, orders,
                                          None if org is None else org[j])):
            out[o, j] = y
    return tuple(np.ascontiguousarray(np.moveaxis(o.reshape(xt.shape), -1, axis)) for o in out)

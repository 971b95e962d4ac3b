"""Gaussian smoothing and derivative filters with exact low-order moments.

Every term of one regression equation is filtered by the same Gaussian ``g`` (its derivatives for
the derivative terms), so ``u_f = L·i'_f + R·i_f + ke·θ̇e_f`` holds exactly for the filtered signals
(DESIGN §5): ``(g * x)' = g' * x``. Zero phase, so no lag between terms.

Why not ``scipy.ndimage.gaussian_filter1d(order=k)`` (and ``bgfdi_cli.derivatives``, which wraps
it): its kernels truncated at 4σ are not moment-exact — the order-2 kernel sums to −5.9e−5 instead
of 0 and its second moment is 0.995 instead of 1 — so the second derivative of an unwrapped
encoder angle of 170 rad sampled at 1 kHz gets an error of ~1e4 rad/s². Here the sampled kernels
are corrected so that, in correlation form ``y[i] = Σ_n w[n]·x[i+n]``,

    order 0:  Σ w = 1
    order 1:  Σ w = 0,  Σ n·w = 1             (per sample; divided by dt)
    order 2:  Σ w = 0,  Σ n·w = 0,  Σ n²·w = 2  (divided by dt²)

i.e. each kernel is exact on polynomials of degree ≤ 2 (derivatives of any offset or ramp are
exact, whatever the angle's magnitude).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.ndimage import correlate1d

#: kernel half-width in standard deviations (at 4σ the second-derivative kernel departs from the
#: exact derivative of the smoothing kernel by 3e−4 at 7 Hz, at 5σ by < 1e−4)
TRUNCATE = 5.0
#: outputs per block of the compiled correlation
BLOCK = 256


def gaussian_kernels(sigma_n: float, truncate: float = TRUNCATE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Moment-exact Gaussian kernels (w0, w1, w2), each shape (2M+1,), M = ceil(truncate·σn).

    ``sigma_n`` is the standard deviation in samples (≥ 0.5). Correlation form (see module doc).
    """
    if sigma_n < 0.5:
        raise ValueError(f"filter sigma {sigma_n} samples is below half a sample")
    M = int(np.ceil(truncate * sigma_n))
    n = np.arange(-M, M + 1, dtype=float)
    g = np.exp(-0.5 * (n / sigma_n) ** 2)
    w0 = g / g.sum()
    w1 = n * g / np.sum(n * n * g)
    S0, S2, S4 = g.sum(), np.sum(n**2 * g), np.sum(n**4 * g)
    # w2 = a·n²·g + b·g with Σw2 = 0 and Σn²·w2 = 2
    a, b = np.linalg.solve(np.array([[S2, S0], [S4, S2]]), np.array([0.0, 2.0]))
    w2 = a * n * n * g + b * g
    return w0, w1, w2


def smooth_derivatives(
    x: np.ndarray, dt: float, sigma_s: float, orders: tuple[int, ...] = (0, 1, 2), axis: int = 0
) -> tuple[np.ndarray, ...]:
    """Gaussian-filtered signal and its consistent first/second derivatives.

    Parameters
    ----------
    x : ndarray, shape (n,) or (n, m)
        Uniformly sampled signal(s), time along ``axis`` (default 0).
    dt : float
        Sample period [s].
    sigma_s : float
        Gaussian standard deviation [s] (gain ``exp(−(2πfσ)²/2)``, −3 dB at f ≈ 0.1325/σ).
    orders : tuple of int
        Derivative orders wanted, each 0, 1 or 2.

    Returns
    -------
    tuple of ndarray, each the shape of ``x``: ``d^k/dt^k (g * x)`` [unit of x / s^k]. The first and
    last :func:`edge` samples see the reflected edge and must be discarded.
    """
    x = np.asarray(x, dtype=float)
    ks = gaussian_kernels(sigma_s / dt)
    if x.ndim and axis in (-1, x.ndim - 1) and x.flags.c_contiguous and x.shape[-1]:
        # time along contiguous rows: every order from one compiled pass over the data
        rows = x.reshape(-1, x.shape[-1])
        w = np.array([ks[k] for k in orders])
        out = np.empty((len(orders), *rows.shape))
        _correlate_rows(rows, w, np.array([k % 2 for k in orders], dtype=np.int64),
                        np.array([dt**k for k in orders]), out)
        return tuple(o.reshape(x.shape) for o in out)
    return tuple(correlate1d(x, ks[k], axis=axis, mode="nearest") / dt**k for k in orders)


@njit(cache=True, nogil=True)
def _correlate_rows(x: np.ndarray, w: np.ndarray, odd: np.ndarray, scale: np.ndarray,
                    out: np.ndarray) -> None:
    """out[o, r, i] = Σ_n w[o, M + n]·x[r, i + n] / scale[o], |n| ≤ M, along each row of x (R, n)
    with the end samples repeated (``mode="nearest"``), for symmetric (odd[o] = 0) and
    antisymmetric (odd[o] = 1) kernels w (O, 2M+1); the terms in the order of
    ``scipy.ndimage.correlate1d`` (w₀·x[i], then (x[i−n] ± x[i+n])·w₋ₙ for n = M … 1), so the
    results are identical to it."""
    R, n = x.shape
    M = (w.shape[1] - 1) // 2
    acc = np.empty(BLOCK)
    for o in range(w.shape[0]):
        odd_o = odd[o] != 0
        wo = w[o]
        sc = scale[o]
        for r in range(R):
            xr = x[r]
            orow = out[o, r]
            for i in range(n):
                if i >= M and i + M < n:
                    continue
                a = xr[i] * wo[M]
                for m in range(M, 0, -1):
                    lo_ = xr[max(i - m, 0)]
                    hi_ = xr[min(i + m, n - 1)]
                    a += ((lo_ - hi_) if odd_o else (lo_ + hi_)) * wo[M - m]
                orow[i] = a / sc
            # interior: blocks of consecutive outputs, each output's sum in the order above
            # (the loop over a block is elementwise: it vectorizes)
            c = wo[M]
            i0 = M
            while i0 < n - M:
                nb = min(BLOCK, n - M - i0)
                for t in range(nb):
                    acc[t] = xr[i0 + t] * c
                for m in range(M, 0, -1):
                    wm = wo[M - m]
                    lo = xr[i0 - m:i0 - m + nb]
                    hi = xr[i0 + m:i0 + m + nb]
                    if odd_o:
                        for t in range(nb):
                            acc[t] += (lo[t] - hi[t]) * wm
                    else:
                        for t in range(nb):
                            acc[t] += (lo[t] + hi[t]) * wm
                for t in range(nb):
                    orow[i0 + t] = acc[t] / sc
                i0 += nb


def edge(dt: float, sigma_s: float, truncate: float = TRUNCATE) -> int:
    """Samples at each end (and around a masked sample) affected by the kernel's support."""
    return int(np.ceil(truncate * sigma_s / dt))

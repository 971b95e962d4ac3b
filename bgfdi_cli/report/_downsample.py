"""Downsampling for plots: a min/max envelope per pixel column, so no spike is lost.

A 1,000,000-sample residual drawn on ~1500 pixel columns becomes, per column (bin of ``k``
consecutive samples), its minimum and maximum; drawn as an interleaved min/max polyline, every
local extremum (a one-sample spike included) is on screen. Vectorized: the samples are reshaped
to ``(n_bins, k)`` and each bin reduced pairwise (elementwise halves); no per-sample Python loop.
"""

from __future__ import annotations

import math

import numpy as np

#: default number of bins (pixel columns) per axis.
DEFAULT_BINS = 1200
_CHUNK_BYTES = 1 << 21  # bins reduced together in _reduce_bins


def _bins(n: int, n_bins: int) -> tuple[int, int]:
    """Samples per bin ``k`` and number of bins ``m = ceil(n / k)`` for ``n`` samples."""
    k = max(1, -(-n // max(1, n_bins)))
    return k, -(-n // k)


def _reduce_bins(y: np.ndarray, k: int, m: int, ufunc: np.ufunc) -> np.ndarray:
    """``ufunc.reduce`` over bins of ``k`` consecutive rows, shape (m, *y.shape[1:]); the last
    bin may be shorter.

    ``ufunc`` is associative and commutative (fmin, fmax, logical_or), so each bin is reduced
    as a pairwise tree: half of its rows against the other half, elementwise, until one row is
    left. Each step is one long vectorized operation, where ``ufunc.reduce(axis=1)`` over
    (bins, k, 12) would run one short inner loop per row (3× slower on 1M × 12). The full bins
    go by chunks of ~2 MB, so the halves stay in cache. One channel (1-D ``y``): a reduce along
    each bin's contiguous row, which is fast there.
    """
    n = y.shape[0]
    tail_shape = y.shape[1:]
    c = math.prod(tail_shape)
    flat = y.reshape(n, c)
    m_full = n // k
    if c == 1:  # one channel: reduce along the contiguous axis, the fast way for a single row
        head = ufunc.reduce(flat[: m_full * k, 0].reshape(m_full, k), axis=1)
        if m_full < m:
            head = np.append(head, ufunc.reduce(flat[m_full * k:, 0]))
        return head.reshape(m, *tail_shape)
    out = np.empty((m, c), dtype=ufunc(flat[:1], flat[:1]).dtype)
    step = max(1, _CHUNK_BYTES // max(1, k * c * flat.itemsize))
    for b0 in range(0, m_full, step):
        b1 = min(m_full, b0 + step)
        a = flat[b0 * k:b1 * k].reshape(b1 - b0, k, c)
        while a.shape[1] > 1:
            h = a.shape[1] // 2
            r = ufunc(a[:, :h], a[:, h:2 * h])
            if a.shape[1] % 2:  # the odd row folds into the first
                ufunc(r[:, 0], a[:, 2 * h], out=r[:, 0])
            a = r
        out[b0:b1] = a[:, 0]
    if m_full < m:
        out[m_full] = ufunc.reduce(flat[m_full * k:], axis=0)
    return out.reshape(m, *tail_shape)


def minmax_downsample(time: np.ndarray, y: np.ndarray, n_bins: int = DEFAULT_BINS
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-bin minimum and maximum of ``y`` over consecutive samples.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample time [s], increasing.
    y : ndarray, shape (n,) or (n, c)
        Samples (any unit); NaN samples are ignored (a bin of only NaN gives NaN).
    n_bins : int
        Target number of bins; the result has ``m ≤ n_bins`` bins of ``k = ceil(n / n_bins)``
        samples (the last one possibly shorter).

    Returns
    -------
    t_bin : ndarray, shape (m,)
        Time of the first sample of each bin [s].
    y_min, y_max : ndarray, shape (m,) or (m, c)
        Minimum and maximum of each bin. ``nanmin(y) == nanmin(y_min)`` and
        ``nanmax(y) == nanmax(y_max)`` exactly.
    """
    time = np.asarray(time, dtype=float)
    y = np.asarray(y, dtype=float)
    n = time.shape[0]
    if y.shape[0] != n:
        raise ValueError(f"time has {n} samples but y has {y.shape[0]}")
    if n == 0:
        empty = np.empty((0, *y.shape[1:]))
        return np.empty(0), empty, empty.copy()
    k, m = _bins(n, n_bins)
    t_bin = time[::k]
    if k == 1:
        return t_bin, y.copy(), y.copy()
    # fmin/fmax ignore NaN (a bin of only NaN stays NaN) and cost the same as min/max
    return t_bin, _reduce_bins(y, k, m, np.fmin), _reduce_bins(y, k, m, np.fmax)


def max_downsample(y: np.ndarray, n_bins: int = DEFAULT_BINS) -> np.ndarray:
    """Per-bin maximum only (NaN ignored), shape (n, ...) → (m, ...), bins as :func:`minmax_downsample`."""
    y = np.asarray(y, dtype=float)
    n = y.shape[0]
    if n == 0:
        return y.copy()
    k, m = _bins(n, n_bins)
    return y.copy() if k == 1 else _reduce_bins(y, k, m, np.fmax)


def any_downsample(mask: np.ndarray, n_bins: int = DEFAULT_BINS) -> np.ndarray:
    """Per-bin ``any`` of a boolean array, shape (n,) or (n, c) → (m,) or (m, c) (bins as above)."""
    mask = np.asarray(mask, dtype=bool)
    n = mask.shape[0]
    if n == 0:
        return mask.copy()
    k, m = _bins(n, n_bins)
    if k == 1:
        return mask.copy()
    return _reduce_bins(mask, k, m, np.logical_or)


def interleave(t_bin: np.ndarray, y_min: np.ndarray, y_max: np.ndarray, t_end: float | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Polyline through (min, max) of each bin: x shape (2m,), y shape (2m,) for 1-D input.

    The min of a bin is placed at the bin's first time and its max at the bin's centre; at pixel
    resolution the zig-zag fills exactly the band [min, max] of every column.
    """
    m = t_bin.shape[0]
    if m == 0:
        return np.empty(0), np.empty(0)
    if m > 1:
        t_next = np.append(t_bin[1:], t_bin[-1] + (t_bin[-1] - t_bin[-2]) if t_end is None else t_end)
    else:
        t_next = np.array([t_bin[0] if t_end is None else t_end])
    x = np.column_stack([t_bin, 0.5 * (t_bin + t_next)]).ravel()
    y = np.column_stack([y_min, y_max]).ravel()
    return x, y


def runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and stop indices (half-open) of the True runs of a 1-D boolean array."""
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return np.empty(0, dtype=np.intp), np.empty(0, dtype=np.intp)
    d = np.diff(np.concatenate([[False], m, [False]]).astype(np.int8))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def decimate_path(x: np.ndarray, y: np.ndarray, max_points: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """Every ``k``-th point of a path (plus the last), at most about ``max_points`` points."""
    n = x.shape[0]
    if n <= max_points:
        return x, y
    k = -(-n // max_points)
    idx = np.arange(0, n, k)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return x[idx], y[idx]

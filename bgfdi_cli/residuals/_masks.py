"""Boolean-mask helpers: dilation by a filter support and conversion to time intervals."""

from __future__ import annotations

import numpy as np


def dilate(mask: np.ndarray, k: int) -> np.ndarray:
    """True wherever a True sample lies within ``k`` samples, along axis 0 (any shape (n, ...))."""
    mask = np.asarray(mask, dtype=bool)
    if k <= 0 or not mask.any():
        return mask.copy()
    n = mask.shape[0]
    c = np.cumsum(mask, axis=0, dtype=np.int64)
    c = np.concatenate([np.zeros((1, *mask.shape[1:]), dtype=np.int64), c], axis=0)
    idx = np.arange(n)
    hi = np.minimum(idx + k + 1, n)
    lo = np.maximum(idx - k, 0)
    return (c[hi] - c[lo]) > 0


def edge_mask(n: int, k: int) -> np.ndarray:
    """True on the first and last ``k`` samples, shape (n,)."""
    m = np.zeros(n, dtype=bool)
    if k > 0:
        m[:k] = True
        m[max(n - k, 0):] = True
    return m


def runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start indices and exclusive end indices of the True runs of a 1-D boolean array."""
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    d = np.flatnonzero(m[1:] != m[:-1]) + 1  # first sample of each new value
    up = m[d]
    starts, ends = d[up], d[~up]
    if m[0]:
        starts = np.concatenate(([0], starts))
    if m[-1]:
        ends = np.concatenate((ends, [m.size]))
    return starts, ends


def intervals(time: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """The True runs of ``mask`` as ``(start_s, end_s)`` = times of their first and last samples."""
    s, e = runs(mask)
    return [(float(time[a]), float(time[b - 1])) for a, b in zip(s, e, strict=True)]

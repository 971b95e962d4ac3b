"""Sustained peaks: the largest level a signal holds for the alarm persistence time, of the
residual engine's excess |r| − a_structured and of the observers' estimates |d̂| — the candidates
of the unstructured bounds w̄ (docs/design.md §3, §5)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit

from bgfdi_cli.logs import Log
from bgfdi_cli.model import ARRS

#: the residual whose ARR has the tire term: on road drives its observer estimate counts beyond
#: the structured threshold only (the speed and radius part is that threshold's interval term)
TIRE_ARR: int = next(k for k, a in enumerate(ARRS) if a.tire is not None)


def sustained_peak(x: np.ndarray, window: int) -> np.ndarray:
    """The largest level x stays above for ``window`` consecutive samples: max over k of
    min(x[k : k + window]) along axis 0; shape ``x.shape[1:]``. ``-inf`` samples (masked) break
    a stretch; ``window = 1`` is the plain maximum.

    An alarm needs the residual outside its envelope for the persistence time (docs/design.md §3): an
    unstructured bound w̄ at least the sustained peak of the excess over the structured envelope
    raises no alarm on that data, while excursions shorter than the persistence (the voltage
    steps of a lift excitation, seen through the differentiator) do not inflate w̄.
    """
    if window <= 1:
        return np.max(x, axis=0)
    xc = np.ascontiguousarray(x, dtype=float).reshape(x.shape[0], -1)
    if np.isnan(xc).any():  # NaN ordering: as scipy's running minimum has it
        from scipy.ndimage import minimum_filter1d

        # centred windows; those reaching past either end see −inf: every full window counted once
        xt = np.ascontiguousarray(np.moveaxis(x, 0, -1))
        lo = minimum_filter1d(xt, size=window, axis=-1, mode="constant", cval=-np.inf)
        return np.max(lo, axis=-1)
    return _max_of_running_min(xc, int(window)).reshape(x.shape[1:])


@njit(cache=True, nogil=True)
def _max_of_running_min(x: np.ndarray, w: int) -> np.ndarray:
    """max over k ≤ n − w of min(x[k : k + w]) per column of x (n, C) (−inf when n < w), in one
    pass along time (van Herk / Gil–Werman: blocks of w samples; a window is the suffix minimum of
    its first sample's block and the prefix minimum of the next block)."""
    n, C = x.shape
    out = np.full(C, -np.inf)
    if n < w:
        return out
    suf = np.empty((w, C))  # suffix minima of the current block
    pre = np.empty(C)  # prefix minimum of the next block
    for s in range(0, n - w + 1, w):
        e = min(s + w, n)  # block [s, e)
        for c in range(C):
            suf[e - 1 - s, c] = x[e - 1, c]
        for k in range(e - 2, s - 1, -1):
            for c in range(C):
                v = x[k, c]
                u = suf[k + 1 - s, c]
                suf[k - s, c] = v if v < u else u
        # window [s, s + w) is the whole block
        for c in range(C):
            v = suf[0, c]
            if v > out[c]:
                out[c] = v
        for k in range(s + 1, min(e, n - w + 1)):
            r = k + w - 1  # in the next block
            for c in range(C):
                v = x[r, c]
                if r == s + w or v < pre[c]:
                    pre[c] = v
                u = suf[k - s, c]
                m = u if u < pre[c] else pre[c]
                if m > out[c]:
                    out[c] = m
    return out


class RunningPeak:
    """:func:`sustained_peak` of columns (m, C) fed block after block: the largest level a column
    holds for ``window`` consecutive samples. The last window − 1 samples are carried, so every
    window of the whole signal lies in one block with that tail: the same maxima and minima, the
    same value. −inf samples break a stretch; a NaN makes its column's peak NaN."""

    def __init__(self, columns: int, window: int) -> None:
        self.w = max(int(window), 1)
        self.tail = np.empty((0, columns))
        self.out = np.full(columns, -np.inf)

    def add(self, x: np.ndarray) -> None:
        """Feed the next samples x (m, C)."""
        buf = np.concatenate([self.tail, x]) if self.tail.shape[0] else np.asarray(x, dtype=float)
        for c in range(buf.shape[1]):
            col = np.ascontiguousarray(buf[:, c])
            v = np.nan if np.isnan(col).any() else _max_run_min_1d(col, self.w)
            if v > self.out[c] or v != v:
                self.out[c] = v
        self.tail = buf[max(buf.shape[0] - (self.w - 1), 0):].copy() if self.w > 1 else buf[:0]

    def peak(self) -> np.ndarray:
        """The peaks so far, shape (C,)."""
        return self.out.copy()


def _all_columns(r: np.ndarray) -> np.ndarray:
    """(residual, wheel) of every column of r (n, K, 4), shape (K·4, 2)."""
    return np.array([(k, j) for k in range(r.shape[1]) for j in range(r.shape[2])], dtype=np.int64)


def excess_peak(r: np.ndarray, a_s: np.ndarray, masked: np.ndarray, window: int) -> np.ndarray:
    """:func:`sustained_peak` of |r| − a_s (shape (3, 4)), masked or non-finite samples −inf;
    r, a_s, masked shape (n, 3, 4), any layout; no full-size temporaries, the twelve columns
    on two threads."""
    out = np.empty(r.shape[1:])
    cols = _all_columns(r)
    w = max(int(window), 1)
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(lambda h: _excess_peak_kernel(r, a_s, masked, w, cols[h::2], out), range(2)))
    return out


@njit(cache=True, nogil=True)
def _excess_peak_kernel(r: np.ndarray, a_s: np.ndarray, masked: np.ndarray, w: int,
                        cols: np.ndarray, out: np.ndarray) -> None:
    n = r.shape[0]
    buf = np.empty(n)
    for c in range(cols.shape[0]):
        k, j = cols[c, 0], cols[c, 1]
        for q in range(n):
            v = abs(r[q, k, j]) - a_s[q, k, j]
            if masked[q, k, j] or not np.isfinite(v):
                v = -np.inf
            buf[q] = v
        out[k, j] = _max_run_min_1d(buf, w)


def observer_peak(d: np.ndarray, keep: np.ndarray, a3: np.ndarray | None, m3: np.ndarray | None,
                  window: int) -> np.ndarray:
    """:func:`sustained_peak` (shape (3, 4)) of |d̂| (n, 3, 4) over the kept samples; on a road
    drive (a3, m3 (n, 4) given) that of the tire term's ARR (:data:`TIRE_ARR`, r3) is the one of
    (|d̂3| − a3)+ outside the mask m3 (there 0). Columns on two threads."""
    out = np.empty(d.shape[1:])
    road = a3 is not None and m3 is not None
    a3_ = np.asarray(a3, dtype=float) if road else np.zeros((1, 4))
    m3_ = np.asarray(m3, dtype=np.bool_) if road else np.zeros((1, 4), dtype=np.bool_)
    cols = _all_columns(d)
    w = max(int(window), 1)
    with ThreadPoolExecutor(2) as pool:
        nan = list(pool.map(lambda h: _observer_peak_kernel(d, keep, road, TIRE_ARR, a3_, m3_, w, cols[h::2],
                                                            out), range(2)))
    if any(nan):
        # a NaN estimate: NaN ordering as sustained_peak has it
        dd = np.abs(d)
        if road:
            t = TIRE_ARR
            dd[:, t, :] = np.where(m3_, 0.0, np.clip(dd[:, t, :] - a3_, 0.0, None))
        dd[~keep] = -np.inf
        return sustained_peak(dd, window)
    return out


@njit(cache=True, nogil=True)
def _observer_peak_kernel(d: np.ndarray, keep: np.ndarray, road: bool, tire: int, a3: np.ndarray,
                          m3: np.ndarray, w: int, cols: np.ndarray, out: np.ndarray) -> bool:
    """The peaks of :func:`observer_peak` of columns cols (c, 2) into out (residual ``tire``
    less a3 outside m3 when ``road``); True (out not valid) when a kept value is NaN."""
    n = d.shape[0]
    buf = np.empty(n)
    for c in range(cols.shape[0]):
        k, j = cols[c, 0], cols[c, 1]
        for q in range(n):
            v = abs(d[q, k, j])
            if road and k == tire:
                if m3[q, j]:
                    v = 0.0
                else:
                    v -= a3[q, j]
                    if not v > 0.0 and v == v:  # np.clip(v, 0, None), NaN kept
                        v = 0.0
            if not keep[q]:
                v = -np.inf
            elif v != v:
                return True
            buf[q] = v
        out[k, j] = _max_run_min_1d(buf, w)
    return False


@njit(cache=True, nogil=True)
def _max_run_min_1d(x: np.ndarray, w: int) -> float:
    """:func:`_max_of_running_min` of one column x (n,) (no NaN)."""
    n = x.shape[0]
    out = -np.inf
    if n < w:
        return out
    suf = np.empty(w)
    for s in range(0, n - w + 1, w):
        e = min(s + w, n)
        suf[e - 1 - s] = x[e - 1]
        for k in range(e - 2, s - 1, -1):
            v = x[k]
            u = suf[k + 1 - s]
            suf[k - s] = v if v < u else u
        if suf[0] > out:
            out = suf[0]
        pre = np.inf
        for k in range(s + 1, min(e, n - w + 1)):
            v = x[k + w - 1]
            if v < pre:
                pre = v
            u = suf[k - s]
            m = u if u < pre else pre
            if m > out:
                out = m
    return out


def window_samples(log: Log, persistence_s: float) -> int:
    """Samples spanning ``persistence_s`` (an alarm needs t[k] − t[s] ≥ persistence: k − s + 1)."""
    if persistence_s <= 0:
        return 1
    return int(np.ceil(persistence_s / log.dt - 1e-9)) + 1

"""The time plots' data binned once for every page, and time spans at pixel resolution."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from bgfdi_cli._spill import release
from bgfdi_cli.report._downsample import DEFAULT_BINS, _bins, _reduce_bins, runs

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import AlarmEpisode, Diagnosis


@dataclass(frozen=True)
class Binned:
    """The time plots' data, min/max-downsampled once for every page.

    t_bin : shape (m,) — first time of each bin [s]; t_end : last sample time [s]
    r_min, r_max : shape (m, 3, 4) — residual min/max per bin; a_max : shape (m, 3, 4) — threshold
    max per bin; masked : shape (m, 3, 4) bool — any masked sample in the bin.
    peak, peak_at : shape (3, 4) — max |r|/a over the unmasked samples and the first sample index
    where it is reached (:meth:`~bgfdi_cli.diagnosis.Diagnosis.peak_samples`; NaN and −1 when none).
    """

    t_bin: np.ndarray
    t_end: float
    r_min: np.ndarray
    r_max: np.ndarray
    a_max: np.ndarray
    masked: np.ndarray
    peak: np.ndarray
    peak_at: np.ndarray


#: rows read at a time by :func:`bin_diagnosis` (whole bins)
_CHUNK_ROWS = 1 << 18


def _per_bin(y: np.ndarray, n_bins: int, ufunc: np.ufunc, dtype: type) -> np.ndarray:
    """``ufunc`` over the bins of :func:`~._downsample.minmax_downsample` (the same bins, the same
    pairwise reduction of each), read a chunk of whole bins at a time: the arrays of a streamed
    diagnosis are memory maps, released after each chunk."""
    n = y.shape[0]
    if n == 0:
        return np.empty((0, *y.shape[1:]), dtype)
    k, m = _bins(n, n_bins)
    if k == 1:
        return np.array(y, dtype=dtype)
    per = max(1, _CHUNK_ROWS // k)  # bins per chunk
    out = np.empty((m, *y.shape[1:]), dtype)
    for b0 in range(0, m, per):
        b1 = min(m, b0 + per)
        rows = np.ascontiguousarray(y[b0 * k:min(n, b1 * k)], dtype=dtype)
        out[b0:b1] = _reduce_bins(rows, k, b1 - b0, ufunc)
        del rows
        release(y)
    return out


def bin_diagnosis(diag: Diagnosis, n_bins: int = DEFAULT_BINS) -> Binned:
    """Downsample residuals, thresholds and mask of ``diag`` to at most ``n_bins`` columns
    (min/max and any per bin: associative, so bins are reduced a chunk of rows at a time), and
    find each residual's peak |r|/a."""
    t = np.asarray(diag.time, dtype=float)
    k, _ = _bins(t.shape[0], n_bins)
    t_bin = t[::k] if t.size else np.empty(0)
    # fmin/fmax ignore NaN (a bin of only NaN stays NaN); a ≥ 0: the envelope is ±a
    r_min = _per_bin(diag.residuals, n_bins, np.fmin, float)
    r_max = _per_bin(diag.residuals, n_bins, np.fmax, float)
    a_max = _per_bin(diag.thresholds, n_bins, np.fmax, float)
    masked = _per_bin(diag.masked, n_bins, np.logical_or, bool)
    peak, peak_at = diag.peak_samples()
    return Binned(t_bin, float(t[-1]) if t.size else 0.0, r_min, r_max, a_max, masked, peak, peak_at)


def merge_spans(start: np.ndarray, end: np.ndarray, gap: float) -> list[tuple[float, float]]:
    """(start, width) of the union of intervals [start, end], merging those closer than ``gap``.

    At pixel resolution thousands of short alarm episodes become a few rectangles (vectorized).
    """
    start = np.asarray(start, dtype=float)
    end = np.maximum(np.asarray(end, dtype=float), start)
    if start.size == 0:
        return []
    order = np.argsort(start, kind="stable")
    s, e = start[order], end[order]
    reach = np.maximum.accumulate(e)  # furthest end so far
    new = np.concatenate([[True], s[1:] > reach[:-1] + gap])
    first = np.flatnonzero(new)
    s_out = s[first]
    e_out = np.maximum.reduceat(e, first)
    return [(float(a), float(b - a)) for a, b in zip(s_out, e_out, strict=True)]


def alarm_spans(alarms: Sequence[AlarmEpisode], t_end: float, gap: float = 0.0,
                *, from_onset: bool = False) -> list[tuple[float, float]]:
    """Alarm rectangles: [start_s, end_s] (or [onset_s, start_s] with ``from_onset``), merged."""
    if from_onset:
        lo = np.array([a.onset_s for a in alarms], dtype=float)
        hi = np.array([a.start_s for a in alarms], dtype=float)
    else:
        lo = np.array([a.start_s for a in alarms], dtype=float)
        hi = np.array([t_end if a.end_s is None else a.end_s for a in alarms], dtype=float)
    return merge_spans(lo, hi, gap)


def pixel(b: Binned, t0: float) -> float:
    """Time width of one plot column [s]."""
    return (b.t_end - t0) / max(len(b.t_bin), 1)


def mask_spans(t_bin: np.ndarray, t_end: float, mask_bins: np.ndarray) -> list[tuple[float, float]]:
    """(start, width) of the runs of masked columns."""
    lo, hi = runs(mask_bins)
    edges = np.append(t_bin, t_end)
    return [(float(edges[a]), float(edges[b] - edges[a])) for a, b in zip(lo, hi, strict=True)]

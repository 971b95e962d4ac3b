"""The zoom levels of the HTML report: min/max envelopes at several bin sizes, and raw windows.

A residual of ``n`` samples is kept at several resolutions, all computed with the PDF's min/max
downsampling (the bins and the reduction of :func:`bgfdi_cli.report._downsample.minmax_downsample`,
read in bounded chunks, so a streamed diagnosis's memory maps are never read whole), so no spike
is lost at any zoom:

* level 0, the overview: ``n_bins`` bins over the whole log (``k0 = ceil(n / n_bins)`` samples
  per bin), drawn when the page opens;
* levels 1, 2, …: level 1 of :data:`ZOOM_BINS` bins (twice the overview's), then bins 4× shorter
  each, down to one sample per bin, over the whole log, as long as the levels so far fit in
  ``budget_bytes``;
* when the finest whole-log level still has several samples per bin: raw windows (one sample per
  bin) of ``±window`` samples around the first alarm onset of each residual and around each
  ground-truth onset, as many as fit in ``raw_budget`` samples, earliest first.

Each level is the bin start times (float64) and, per residual (wheel-major ``r1_fl`` … ``r3_rr``),
the bin minimum and maximum of r and the bin maximum of a (float32; one array of r at one sample
per bin). Arrays are base64 of their little-endian bytes, so the page decodes them only when a
zoom needs them.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli._spill import release
from bgfdi_cli.model import RESIDUALS
from bgfdi_cli.report._downsample import _bins, _reduce_bins

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import Diagnosis

#: bins of the overview, drawn on opening: about one per pixel column of the plot (~1200 px wide);
#: each is a min/max, so no spike is lost (2000 bins drew twice the points for nothing visible)
OVERVIEW_BINS = 1000
#: bins of the first finer level: twice the overview's, so that a first zoom ×2 still shows the
#: zoom script's TARGET_BINS; the next levels divide its bin size by FACTOR each
ZOOM_BINS = 2000
#: base64 bytes the whole-log levels may take together (the overview included)
LEVEL_BUDGET = 9_000_000
#: samples the raw windows may take together, and the half-width of one window [samples]
RAW_BUDGET = 32_000
RAW_HALF_WIDTH = 2000
#: each level's bins are this many times shorter than the previous level's
FACTOR = 4


@dataclass(frozen=True)
class Level:
    """One resolution of every residual over one time span.

    k : samples per bin; t : shape (m,), first sample time of each bin [s]; t_end : time of the
    last sample covered [s]; lo, hi, a : shape (m, 3, 4), bin min and max of r, bin max of a;
    masked : shape (m, 3, 4) bool, any masked sample in the bin.
    """

    k: int
    t: np.ndarray
    t_end: float
    lo: np.ndarray
    hi: np.ndarray
    a: np.ndarray
    masked: np.ndarray


#: rows read at a time when a level is made (whole bins): one chunk of r, a and the mask is
#: ~110 bytes a row, so ~30 MB; a streamed diagnosis's arrays are memory maps of files
CHUNK_ROWS = 1 << 18


def make_level(time: np.ndarray, r: np.ndarray, a: np.ndarray, masked: np.ndarray, k: int) -> Level:
    """The level of (at most) ``k`` samples per bin over the samples given (shapes (n,), (n, 3, 4)).

    The bins are those of :func:`minmax_downsample` for ``ceil(n / k)`` bins; ``Level.k`` is the
    bin size that gives (``ceil(n / n_bins)``, at most ``k``). The arrays are read a chunk of
    whole bins (about :data:`CHUNK_ROWS` rows) at a time, each bin reduced as
    :func:`minmax_downsample` reduces it, so the level is the same bit for bit as from the whole
    arrays, and the memory maps of a streamed diagnosis (:mod:`bgfdi_cli.diagnosis`) are never
    read whole: their pages are released after each chunk."""
    n = time.shape[0]
    n_bins = -(-n // k)
    kk, m = _bins(n, n_bins)
    t_bin = np.asarray(time[::kk], dtype=float)
    shape = (m, *r.shape[1:])
    lo, hi, amax = np.empty(shape), np.empty(shape), np.empty(shape)
    anym = np.empty(shape, dtype=bool)
    per = max(1, CHUNK_ROWS // kk)  # bins per chunk
    for b0 in range(0, m, per):
        b1 = min(m, b0 + per)
        rows = slice(b0 * kk, min(n, b1 * kk))
        for src, dtype, outs in ((r, float, ((lo, np.fmin), (hi, np.fmax))), (a, float, ((amax, np.fmax),)),
                                 (masked, bool, ((anym, np.logical_or),))):
            chunk = np.ascontiguousarray(src[rows], dtype=dtype)
            for out, ufunc in outs:
                out[b0:b1] = chunk if kk == 1 else _reduce_bins(chunk, kk, b1 - b0, ufunc)
            del chunk
            release(src)
    return Level(kk, t_bin, float(time[-1]), lo, hi, amax, anym)


def level_sizes(n: int, n_bins: int = OVERVIEW_BINS, budget: int = LEVEL_BUDGET) -> list[int]:
    """Samples per bin of the whole-log levels of an ``n``-sample log, coarsest first."""
    k = max(1, -(-n // max(1, n_bins)))
    ks = [k]
    total = _size(n, k)
    first = max(1, -(-n // max(1, 2 * n_bins, ZOOM_BINS)))
    while k > 1:
        k = first if first < k else max(1, -(-k // FACTOR))
        first = k
        total += _size(n, k)
        if total > budget:
            break
        ks.append(k)
    return ks


def _size(n: int, k: int) -> int:
    """Base64 bytes of a level of ``k`` samples per bin over ``n`` samples (all 12 residuals)."""
    per_bin = 8 + 4 * 12 * (2 if k == 1 else 3)
    return 4 * -(-per_bin * -(-n // k) // 3)


def whole_log_levels(diag: Diagnosis, n_bins: int = OVERVIEW_BINS, budget: int = LEVEL_BUDGET) -> list[Level]:
    """Level 0 (the overview) and the finer whole-log levels that fit in ``budget``."""
    t = diag.time
    if t.size == 0:
        return []
    return [make_level(t, diag.residuals, diag.thresholds, diag.masked, k) for k in level_sizes(t.size, n_bins, budget)]


def window_centres(diag: Diagnosis) -> list[float]:
    """Times the raw windows are centred on, by priority: the ground-truth onsets, then the first
    alarm onset of each residual, then the other alarm onsets (each group by time)."""
    truth = [] if diag.ground_truth is None else sorted(float(f.onset_s) for f in diag.ground_truth.faults)
    firsts: dict[tuple[str, str], float] = {}
    for al in diag.alarms:
        key = (al.wheel, al.residual)
        firsts[key] = min(firsts.get(key, np.inf), float(al.onset_s))
    first_set = sorted(set(firsts.values()))
    others = sorted({float(al.onset_s) for al in diag.alarms} - set(first_set))
    return [*truth, *first_set, *others]


def raw_windows(diag: Diagnosis, finest_k: int, budget: int = RAW_BUDGET,
                half_width: int = RAW_HALF_WIDTH) -> list[Level]:
    """One-sample-per-bin windows of ``±half_width`` samples around :func:`window_centres`
    (overlapping ones merged), as many as fit in ``budget`` samples, in time order; none when
    the finest whole-log level already has one sample per bin."""
    t = diag.time
    if finest_k <= 1 or t.size == 0:
        return []
    spans: list[tuple[int, int]] = []
    for c in window_centres(diag):
        if not t[0] <= c <= t[-1]:
            continue
        i = int(np.searchsorted(t, c))
        lo, hi = max(0, i - half_width), min(t.size, i + half_width)
        merged = _merge([*spans, (lo, hi)])
        if sum(b - a for a, b in merged) <= budget:
            spans = merged
    return [make_level(t[a:b], diag.residuals[a:b], diag.thresholds[a:b], diag.masked[a:b], 1)
            for a, b in spans]


def _merge(spans: list[tuple[int, int]]) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for a, b in sorted(spans):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def _b64(x: np.ndarray, dtype: str) -> str:
    """Base64 of the little-endian bytes of ``x`` as ``dtype`` (``"f4"``, ``"f8"``)."""
    with np.errstate(over="ignore", invalid="ignore"):  # |x| > float32's max becomes ±inf
        data = np.ascontiguousarray(x, dtype=np.dtype(dtype).newbyteorder("<"))
    return base64.b64encode(data.tobytes()).decode("ascii")


def typed(x: np.ndarray, dtype: str) -> dict[str, str]:
    """``x`` as a plotly typed array (``{"dtype", "bdata"}``: base64, little-endian)."""
    return {"dtype": dtype, "bdata": _b64(x, dtype)}


def encode_level(level: Level) -> dict[str, Any]:
    """The JSON document of one level: ``k``, ``t_end``, ``t`` (base64 float64) and per residual
    ``r1_fl`` … ``{"lo", "hi", "a"}`` (base64 float32; ``hi`` omitted when k == 1; a residual
    that is NaN throughout, i.e. unavailable, omitted)."""
    doc: dict[str, Any] = {"k": level.k, "t_end": level.t_end, "n": len(level.t), "t": _b64(level.t, "f8")}
    series = {}
    for w_idx, w in enumerate(WHEELS):
        for k_idx, rk in enumerate(RESIDUALS):
            if np.isnan(level.lo[:, k_idx, w_idx]).all():  # unavailable: not drawn
                continue
            s = {"lo": _b64(level.lo[:, k_idx, w_idx], "f4"), "a": _b64(level.a[:, k_idx, w_idx], "f4")}
            if level.k > 1:
                s["hi"] = _b64(level.hi[:, k_idx, w_idx], "f4")
            series[f"{rk}_{w}"] = s
    doc["series"] = series
    return doc

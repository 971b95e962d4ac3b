"""Alarm logic (docs/design.md §3): persistence to raise, hold to clear, masks neither raise nor clear.

For one residual column, with ``outside = |r| > a and not masked`` and
``inside = |r| ≤ a and not masked``:

* an alarm is **raised** at the first sample k of a run of ``outside`` samples starting at s with
  ``t[k] − t[s] ≥ persistence`` (``start_s = t[k]`` = onset + persistence; ``onset_s = t[s]``);
  an excursion whose samples span less than ``persistence`` raises nothing;
* an active alarm **clears** at the first sample c of a run of ``inside`` samples starting at s
  with ``t[c] − t[s] ≥ hold`` (``end_s = t[c]``); ``end_s`` is None when still active at the end;
* a **masked** sample belongs to neither kind of run: it interrupts an excursion (the persistence
  timer restarts after the mask) and interrupts a return inside (the hold timer restarts), so an
  alarm raised before a mask stays active through it, and no alarm is raised or cleared on masked
  data.

Everything is run-length arithmetic on boolean arrays (np.diff / searchsorted); the only Python
loop is over alarm episodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bgfdi_cli.residuals import runs


@dataclass(frozen=True)
class Episode:
    """One alarm episode of one residual column, as sample indices and times."""

    onset: int  # first sample of the excursion that raised
    start: int  # raise sample
    end: int | None  # clear sample, None while still active at the end
    onset_s: float
    start_s: float
    end_s: float | None
    peak_ratio: float


def _timed(time: np.ndarray, mask: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """For each True run, the first index k with t[k] − t[run start] ≥ duration (when in the run).

    Returns (run start indices, trigger indices) for the runs that last long enough.
    """
    s, e = runs(mask)
    if s.size == 0:
        return s, s
    # a tolerance for rounding in the sums of stamps: relative to the log's span, never to the
    # stamps' magnitude (1e-9 of an epoch 1.8e9 s would be 1.8 s, longer than the persistence),
    # and at least a few units in the last place of the stamps
    span = float(time[-1] - time[0])
    eps = max(1e-9 * max(1.0, span), 4.0 * float(np.spacing(np.abs(time[-1]))))
    k = np.searchsorted(time, time[s] + duration - eps, side="left")
    ok = k < e
    return s[ok], k[ok]


def _peak(mag: np.ndarray, a: np.ndarray, bad: np.ndarray) -> float:
    """max |r|/a over the unmasked samples of an episode."""
    ok = ~bad
    return float(np.max(mag[ok] / np.maximum(a[ok], 1e-300))) if ok.any() else 0.0


def episodes(
    time: np.ndarray, r: np.ndarray, a: np.ndarray, masked: np.ndarray, persistence_s: float, hold_s: float
) -> list[Episode]:
    """Alarm episodes of one residual.

    time : shape (n,) [s]; r, a : residual and threshold, shape (n,) (a ≥ 0); masked : shape (n,)
    bool; persistence_s, hold_s [s]. NaN residuals count as masked.
    """
    r = np.asarray(r, dtype=float)
    a = np.asarray(a, dtype=float)
    bad = np.asarray(masked, dtype=bool) | ~np.isfinite(r) | ~np.isfinite(a)
    mag = np.abs(r)
    out_ = (mag > a) & ~bad
    in_ = (mag <= a) & ~bad
    onsets, raises = _timed(time, out_, persistence_s)
    if raises.size == 0:
        return []
    _, clears = _timed(time, in_, hold_s)
    result: list[Episode] = []
    pos = 0
    while pos < raises.size:
        start, onset = int(raises[pos]), int(onsets[pos])
        j = int(np.searchsorted(clears, start, side="right"))
        end = int(clears[j]) if j < clears.size else None
        stop = end if end is not None else time.size - 1
        result.append(Episode(
            onset=onset, start=start, end=end, onset_s=float(time[onset]), start_s=float(time[start]),
            end_s=None if end is None else float(time[end]),
            peak_ratio=_peak(mag[onset:stop + 1], a[onset:stop + 1], bad[onset:stop + 1]),
        ))
        if end is None:
            break
        pos = int(np.searchsorted(raises, end, side="right"))
    return result

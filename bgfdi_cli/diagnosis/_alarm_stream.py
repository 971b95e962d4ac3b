"""The alarm logic of :func:`._alarms.episodes` fed block by block, its state carried across blocks.

The same rules (persistence to raise, hold to clear, masks neither raise nor clear; see
:mod:`._alarms`), the same episodes: the state of one residual column between blocks is the run
it is in (excursion ``outside`` or return ``inside``: start index and time, whether its timer has
fired, the largest |r|/a of an excursion so far) and the active episode (onset, raise, peak so
far). The timers compare times with the tolerance of :func:`._alarms._timed`, which depends on
the whole log's span: it is given up front.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bgfdi_cli.diagnosis._alarms import Episode
from bgfdi_cli.residuals import runs


def tolerance(t_first: float, t_last: float) -> float:
    """The timers' tolerance of :func:`._alarms._timed` for a log spanning [t_first, t_last] [s]."""
    span = float(t_last - t_first)
    return max(1e-9 * max(1.0, span), 4.0 * float(np.spacing(np.abs(t_last))))


@dataclass
class _Run:
    """The run of one kind (outside / inside) the column was in at the end of the last block."""

    start: int = -1  # global index; -1: not in such a run
    start_s: float = 0.0
    fired: bool = False  # its timer has fired (raise / clear) already
    peak: float = 0.0  # outside runs: max |r|/a so far


@dataclass
class EpisodeTracker:
    """Alarm episodes of one residual column, fed in consecutive blocks (:meth:`feed`).

    persistence_s, hold_s [s]; eps : :func:`tolerance` of the whole log.
    """

    persistence_s: float
    hold_s: float
    eps: float
    episodes: list[Episode] = field(default_factory=list)
    _out: _Run = field(default_factory=_Run)
    _in: _Run = field(default_factory=_Run)
    _active: tuple[int, float, int, float] | None = None  # onset, onset_s, start, start_s
    _peak: float = 0.0
    _last_s: float | None = None

    def feed(self, i0: int, time: np.ndarray, r: np.ndarray, a: np.ndarray, masked: np.ndarray) -> None:
        """The next block: global rows [i0, i0 + len(time)); r, a, masked of this column."""
        m = time.shape[0]
        if m == 0:
            return
        r = np.asarray(r, dtype=float)
        a = np.asarray(a, dtype=float)
        bad = np.asarray(masked, dtype=bool) | ~np.isfinite(r) | ~np.isfinite(a)
        mag = np.abs(r)
        out_ = (mag > a) & ~bad
        in_ = (mag <= a) & ~bad
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(bad, -np.inf, mag / np.maximum(a, 1e-300))
        raises = self._triggers(i0, time, out_, self._out, self.persistence_s, ratio)
        clears = self._triggers(i0, time, in_, self._in, self.hold_s, None)
        # the episode loop of episodes(), on this block's events, from the carried state
        pos = 0  # next raise
        cur = 0  # first row (local) not yet folded into an active episode's peak
        while True:
            if self._active is None:
                if pos >= len(raises):
                    break
                onset, onset_s, start, peak_before = raises[pos]
                self._active = (onset, onset_s, start, float(time[start - i0]))
                # the excursion's samples before this block's part of it, then its part up to the raise
                lo = max(onset, i0) - i0
                self._peak = max(peak_before, _max(ratio[lo:start - i0 + 1]))
                cur = start - i0 + 1
            j = next((c[2] for c in clears if c[2] > self._active[2]), None)
            if j is None:  # still active at the end of this block
                self._peak = max(self._peak, _max(ratio[cur:]))
                break
            self._peak = max(self._peak, _max(ratio[cur:j - i0 + 1]))
            onset, onset_s, start, start_s = self._active
            self.episodes.append(Episode(onset=onset, start=start, end=j, onset_s=onset_s, start_s=start_s,
                                         end_s=float(time[j - i0]), peak_ratio=_peak_value(self._peak)))
            self._active = None
            cur = j - i0 + 1
            pos = next((q for q, e in enumerate(raises) if e[2] > j), len(raises))
        self._last_s = float(time[-1])

    def finish(self) -> list[Episode]:
        """The episodes, the last one still active (end None) if it did not clear."""
        if self._active is not None:
            onset, onset_s, start, start_s = self._active
            self.episodes.append(Episode(onset=onset, start=start, end=None, onset_s=onset_s, start_s=start_s,
                                         end_s=None, peak_ratio=_peak_value(self._peak)))
            self._active = None
        return self.episodes

    def _triggers(self, i0: int, time: np.ndarray, mask: np.ndarray, run: _Run, duration: float,
                  ratio: np.ndarray | None) -> list[tuple[int, float, int, float]]:
        """(run start, its time, trigger index, peak of the run before this block) of the runs
        whose timer fires in this block (global indices); updates ``run`` to the block's end."""
        m = mask.shape[0]
        s, e = runs(mask)
        out: list[tuple[int, float, int, float]] = []
        for q in range(s.size):
            a, b = int(s[q]), int(e[q])
            carried = a == 0 and run.start >= 0
            start, start_s = (run.start, run.start_s) if carried else (i0 + a, float(time[a]))
            fired = run.fired if carried else False
            before = run.peak if carried else 0.0
            if not fired:
                k = int(np.searchsorted(time, start_s + duration - self.eps, side="left"))
                k = max(k, a)
                if k < b:
                    out.append((start, start_s, i0 + k, before))
                    fired = True
            if b == m:  # the run goes on into the next block
                peak = before
                if ratio is not None:
                    peak = max(before, _max(ratio[a:b]))
                run.start, run.start_s, run.fired, run.peak = start, start_s, fired, peak
        if s.size == 0 or int(e[-1]) != m:
            run.start, run.fired, run.peak = -1, False, 0.0
        return out


def _max(x: np.ndarray) -> float:
    return float(np.max(x)) if x.size else -np.inf


def _peak_value(p: float) -> float:
    """The episode's peak as :func:`._alarms._peak` gives it (0 when no sample was unmasked)."""
    return p if np.isfinite(p) else 0.0

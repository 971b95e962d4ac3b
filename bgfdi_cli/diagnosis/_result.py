"""Result objects of a diagnosis. The writers (``bgfdi_cli.outputs``) and the report
(``bgfdi_cli.report``) read only these."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from bgfdi_cli.logs import Log
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.truth import GroundTruth

if TYPE_CHECKING:  # isolation loads the model's structure tables: only on use
    from bgfdi_cli.isolation import FaultSignatureMatrix


@dataclass(frozen=True)
class AlarmEpisode:
    """One alarm episode of one residual on one wheel (a row of ``alarms.csv``).

    start_s : time the alarm was raised, after persistence [s]
    end_s   : time it cleared, after hold [s]; None while still active at the end of the log
    onset_s : first sample of the excursion that led to the alarm [s]
    peak_ratio : max |r|/a over the episode
    candidates : fault names consistent with the alarm pattern on that wheel, most likely first
        (docs/design.md §4)
    magnitude, magnitude_low, magnitude_high : the first candidate's estimated size and its
        interval, SI in the unit of its target (Ω, m, A, m/s …); None when not estimated
    explained : fraction of the alarmed residuals' energy the first candidate explains, [0, 1]
    unit : of the magnitude (``""`` when not estimated)
    """

    wheel: str
    residual: str  # "r1" | "r2" | "r3"
    start_s: float
    end_s: float | None
    onset_s: float
    peak_ratio: float
    candidates: tuple[str, ...]
    magnitude: float | None = None
    magnitude_low: float | None = None
    magnitude_high: float | None = None
    explained: float | None = None
    unit: str = ""


@dataclass(frozen=True)
class FaultDiagnosis:
    """One minimal diagnosis of several alarms at once (docs/design.md §4): a set of faults, each
    with its estimated magnitude [SI], jointly fitted, and the share of the alarmed residuals'
    energy they explain together.

    faults, magnitudes : in the FSM's order; residuals : the alarm pattern it explains;
    onset_s : the earliest onset of those alarms [s]; cost : the fit's J (lower is better)
    """

    faults: tuple[str, ...]
    magnitudes: tuple[float, ...]
    explained: float
    cost: float
    residuals: tuple[str, ...]
    onset_s: float


@dataclass(frozen=True)
class Unavailable:
    """A residual that was not computed, and why (e.g. ``r3_fl``: no ``speed`` in the log)."""

    residual: str  # e.g. "r3_fl"
    reason: str


@dataclass(frozen=True)
class DiagnoseSettings:
    """Options of one diagnosis."""

    persistence_s: float = 0.2
    hold_s: float = 1.0
    differentiator: str = "gaussian"  # "gaussian" | "savgol" | "super-twisting"
    filter_s: float | None = None  # differentiator time scale [s]; None: chosen from the rate


@dataclass(frozen=True)
class Diagnosis:
    """Residuals, envelopes, alarms and isolation of one log.

    Attributes
    ----------
    log : Log
        The log diagnosed (time base, signals, provenance).
    residuals : ndarray, shape (n, 3, 4)
        r1, r2, r3 for wheels fl, fr, rl, rr [V, N·m, N·m]; NaN where unavailable.
    thresholds : ndarray, shape (n, 3, 4)
        Adaptive thresholds a1, a2, a3 (≥ 0), same units; NaN where unavailable.
    masked : ndarray, shape (n, 3, 4), bool
        Samples excluded from alarm logic (gaps, edges, standstill for r3, saturation).
    mask_intervals : tuple of (residual_name, start_s, end_s, reason)
        Masked intervals per residual, for reporting.
    alarms : tuple of AlarmEpisode
    unavailable : tuple of Unavailable
    params : ParameterSet
    settings : DiagnoseSettings
    fsm : FaultSignatureMatrix
        The fault signature matrix of the available residuals, used for isolation.
    differentiator : str
        The differentiator the residuals were computed with (``settings.differentiator``).
    filter_s : float
        Its base time scale σ [s] as used: ``settings.filter_s``, or the one chosen from the
        sample rate when that is None.
    support : int
        Support of the base filter [samples] (the edge and gap masks; r3: twice this).
    time_scales : tuple of 3 float
        σ of the filters of r1, r2, r3 [s].
    ground_truth : GroundTruth or None
        The ground truth of a simulated or injected log, when found beside it.
    diagnoses : tuple of FaultDiagnosis
        Several-fault explanations, when no single fault explains an alarm pattern (fewest faults
        first, then best fit); empty otherwise.
    """

    log: Log
    residuals: np.ndarray
    thresholds: np.ndarray
    masked: np.ndarray
    mask_intervals: tuple[tuple[str, float, float, str], ...]
    alarms: tuple[AlarmEpisode, ...]
    unavailable: tuple[Unavailable, ...]
    params: ParameterSet
    settings: DiagnoseSettings
    fsm: FaultSignatureMatrix
    differentiator: str
    filter_s: float
    support: int
    time_scales: tuple[float, float, float]
    ground_truth: GroundTruth | None = None
    diagnoses: tuple[FaultDiagnosis, ...] = ()

    @property
    def time(self) -> np.ndarray:
        """Sample time [s], shape (n,)."""
        return self.log.time

    def peak_ratios(self, rows: int = 1 << 18) -> np.ndarray:
        """max |r|/a of each residual, shape (3, 4), over its unmasked samples with a finite
        |r|/a; NaN where there is none (:meth:`peak_samples`)."""
        return self.peak_samples(rows)[0]

    def peak_samples(self, rows: int = 1 << 18) -> tuple[np.ndarray, np.ndarray]:
        """max |r|/a of each residual and the first sample where it is reached: values shape
        (3, 4), NaN where no unmasked sample has a finite |r|/a, and sample indices shape (3, 4),
        −1 there. One pass, ``rows`` rows at a time (the arrays of a streamed diagnosis are
        memory maps, released after each chunk)."""
        from bgfdi_cli._spill import release

        best = np.full(self.residuals.shape[1:], -1.0)
        where = np.full(self.residuals.shape[1:], -1, dtype=np.intp)
        for i in range(0, self.residuals.shape[0], rows):
            q = np.abs(self.residuals[i:i + rows])
            with np.errstate(divide="ignore", invalid="ignore"):
                np.divide(q, self.thresholds[i:i + rows], out=q)
            q[self.masked[i:i + rows] | ~np.isfinite(q)] = -1.0  # below any |r|/a ≥ 0
            j = q.argmax(axis=0)  # first occurrence of the chunk's maximum
            top = np.take_along_axis(q, j[None], axis=0)[0]
            new = top > best  # strictly: an earlier chunk's equal maximum comes first
            best[new], where[new] = top[new], i + j[new]
            del q
            release(self.residuals, self.thresholds, self.masked)
        return np.where(where >= 0, best, np.nan), where

    @property
    def most_likely(self) -> tuple[str, ...]:
        """The diagnosis in fault names: the best several-fault explanation when no single
        fault explains the alarms (one fault per wheel involved, never a union of candidates),
        else the first alarm's first-ranked candidate; empty on a healthy log."""
        if self.diagnoses:
            return tuple(self.diagnoses[0].faults)
        first = next((a for a in self.alarms if a.candidates), None)
        return () if first is None else (first.candidates[0],)

    @property
    def verdict(self) -> str:
        """``"fault"`` when any alarm was raised, else ``"healthy"``."""
        return "fault" if self.alarms else "healthy"

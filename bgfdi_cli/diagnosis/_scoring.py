"""Scoring a diagnosis against its ground truth: detected or missed, delay, wheel, isolation.

For each fault of the ground truth (in order of onset, then name), with the alarms raised at or
after its onset (``start_s ≥ onset_s``) ordered by raise time — leaving out, when the truth has
several faults, the alarms on the wheels of the others (but its own), which are theirs:

* **detected** when there is such an alarm; the first one is the *detecting* alarm, its delay
  ``start_s − onset_s`` the detection delay, and it is on the right wheel when its wheel is the
  fault's (a vehicle-level fault, ``speed``, has no wheel: any wheel is right);
* **isolated** when one of those alarms names the fault among its candidates; the first such is
  the *isolating* alarm (its delay, and the fault's rank among its candidates, 1 = named first);
* **estimated** when the isolating alarm names it first: its magnitude against the truth's mean
  over that alarm's fit window (docs/design.md §4.1; a ramp's estimate is its mean there), for a
  parameter, a force or a sensor bias or drift (a gain, a stuck sensor or noise has no such size).

Alarms raised before the first onset (every alarm, when the truth has no fault) are false alarms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bgfdi_cli.diagnosis._result import AlarmEpisode, Diagnosis
from bgfdi_cli.truth import GroundTruth, TruthFault


@dataclass(frozen=True)
class FaultScore:
    """What a diagnosis made of one ground-truth fault.

    fault : the fault's name (``R_rl``); wheel : its wheel, None for a vehicle-level fault
    onset_s : its onset [s]
    detecting : the first alarm raised at or after the onset, None when missed
    isolating : the first alarm raised at or after the onset whose candidates name the fault
    true_magnitude : the fault's true magnitude, its mean over the isolating alarm's fit window
        [unit of the fault]; None when not isolated or the fault's size is not a bias (a gain,
        ``stuck``, noise)
    """

    fault: str
    wheel: str | None
    onset_s: float
    detecting: AlarmEpisode | None
    isolating: AlarmEpisode | None
    true_magnitude: float | None = None

    @property
    def detected(self) -> bool:
        """An alarm was raised at or after the onset."""
        return self.detecting is not None

    @property
    def delay_s(self) -> float | None:
        """Detection delay: the detecting alarm's raise time minus the onset [s]."""
        return None if self.detecting is None else self.detecting.start_s - self.onset_s

    @property
    def right_wheel(self) -> bool | None:
        """The detecting alarm is on the fault's wheel (any wheel for a vehicle-level fault);
        None when missed."""
        if self.detecting is None:
            return None
        return self.wheel is None or self.detecting.wheel == self.wheel

    @property
    def named_at_detection(self) -> bool:
        """The detecting alarm names the fault among its candidates."""
        return self.detecting is not None and self.fault in self.detecting.candidates

    @property
    def isolated(self) -> bool:
        """An alarm at or after the onset names the fault among its candidates."""
        return self.isolating is not None

    @property
    def isolation_delay_s(self) -> float | None:
        """The isolating alarm's raise time minus the onset [s]."""
        return None if self.isolating is None else self.isolating.start_s - self.onset_s

    @property
    def rank(self) -> int | None:
        """Position of the fault among the isolating alarm's candidates (1 = named first)."""
        return None if self.isolating is None else self.isolating.candidates.index(self.fault) + 1

    @property
    def estimate(self) -> float | None:
        """The isolating alarm's estimated magnitude when it names the fault first [unit of the
        fault], else None."""
        a = self.isolating
        if a is None or self.rank != 1 or a.magnitude is None or self.true_magnitude is None:
            return None
        return float(a.magnitude)

    @property
    def estimate_error(self) -> float | None:
        """(estimate − true magnitude) / |true magnitude| [1], None without an estimate."""
        m = self.estimate
        if m is None or not self.true_magnitude:
            return None
        return (m - self.true_magnitude) / abs(self.true_magnitude)


@dataclass(frozen=True)
class DetectionScore:
    """A diagnosis scored against its ground truth.

    faults : one :class:`FaultScore` per ground-truth fault, by onset then name
    false_alarms : the alarms raised before the first onset (all of them when there is no fault)
    """

    faults: tuple[FaultScore, ...]
    false_alarms: tuple[AlarmEpisode, ...]

    @property
    def first_onset_s(self) -> float | None:
        """The earliest onset of the ground truth [s], None when it has no fault."""
        return min((f.onset_s for f in self.faults), default=None)


#: sensor fault kinds whose magnitude is an offset of the signal, as the fit estimates it
_OFFSET_KINDS = (None, "bias", "drift")


def _true_magnitude(f: TruthFault, a: AlarmEpisode | None, diagnosis: Diagnosis) -> float | None:
    """The truth's mean magnitude over the fit window of alarm ``a`` (None: no alarm, a fault
    whose size is not an offset, a window too short to be fitted)."""
    from bgfdi_cli.diagnosis._ranking import fit_window

    if a is None or f.kind not in _OFFSET_KINDS or not f.magnitude.time:
        return None
    t = diagnosis.time
    lo, hi = fit_window(a, t, diagnosis.support)
    if hi <= lo:
        return None
    return float(np.mean(np.interp(t[lo:hi], f.magnitude.time, f.magnitude.value)))


def _score_fault(f: TruthFault, diagnosis: Diagnosis, truth: GroundTruth) -> FaultScore:
    others = {g.wheel for g in truth.faults if g is not f and g.wheel is not None} - {f.wheel}
    after = sorted((a for a in diagnosis.alarms if a.start_s >= f.onset_s and a.wheel not in others),
                   key=lambda a: a.start_s)
    named = [a for a in after if f.name in a.candidates]
    iso = named[0] if named else None
    return FaultScore(f.name, f.wheel, float(f.onset_s), after[0] if after else None, iso,
                      _true_magnitude(f, iso, diagnosis))


def score(diagnosis: Diagnosis, truth: GroundTruth | None = None) -> DetectionScore:
    """Score ``diagnosis`` against ``truth`` (default: the ground truth it carries).

    Raises ValueError when there is no ground truth to score against.
    """
    truth = truth if truth is not None else diagnosis.ground_truth
    if truth is None:
        raise ValueError("no ground truth to score the diagnosis against")
    faults = sorted(truth.faults, key=lambda f: (f.onset_s, f.name))
    scores = tuple(_score_fault(f, diagnosis, truth) for f in faults)
    first = min((f.onset_s for f in faults), default=None)
    false = tuple(a for a in diagnosis.alarms if first is None or a.start_s < first)
    return DetectionScore(scores, false)

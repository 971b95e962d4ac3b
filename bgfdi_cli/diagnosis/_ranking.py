"""Ranked isolation with fault estimates (docs/design.md §4): each alarm's candidates fitted to its
window, most likely first, and the minimal diagnoses when no single fault explains the alarms.

For an alarm episode, the *window* starts at its onset (after the widest filter's support, where a
step's transient has passed) and ends at the episode's end or after :data:`WINDOW_S`, whichever is
first; the *pattern* is every residual with an episode overlapping [onset, window end] (an episode
that starts later, while this one is still active, is not evidence of what raised this one).

* Single fault: the candidates are the faults whose FSM signature contains the pattern (exact
  signatures first: the FSM prunes), each fitted on the window against every available residual
  of the wheels they touch (:class:`bgfdi_cli.isolation.Fitter`), ranked by the fit
  (:func:`bgfdi_cli.isolation.rank`). The episode gets them in that order, with the first one's
  magnitude, interval and explained share.
* Several faults: when no single fault's signature contains the pattern (alarms on two wheels), or
  the best single fault explains less than :data:`EXPLAINED_MIN` of it, the minimal diagnoses
  (minimal hitting sets of the alarmed residuals' conflicts) are fitted jointly and listed fewest
  faults first, then by the fit (:attr:`Diagnosis.diagnoses`). An episode's own candidates are then
  those of its wheel's part of the pattern only, never a union across wheels.

An episode whose window is too short (it cleared within the settle time), or past the first
:data:`MAX_WINDOWS` windows of the log, keeps the FSM's candidates without an estimate.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from bgfdi_cli.config import VehicleConfig
from bgfdi_cli.diagnosis._result import AlarmEpisode, FaultDiagnosis
from bgfdi_cli.errors import BgfdiError
from bgfdi_cli.isolation import (
    EXPLAINS,
    TIE,
    Estimate,
    FaultSignatureMatrix,
    Fitter,
    Stretch,
    leading,
    minimal_diagnoses,
    onset_cost,
    rank,
    split_fault,
    split_residual,
)
from bgfdi_cli.logs import Log
from bgfdi_cli.model import faults as fault_model
from bgfdi_cli.params import ParameterSet

#: Longest fit window after an alarm's onset [s].
WINDOW_S = 5.0
#: Below this explained share of its best single fault, an alarm pattern also gets its minimal
#: diagnoses of several faults.
EXPLAINED_MIN = EXPLAINS
#: Diagnoses fitted at most per alarm pattern (the minimal ones, fewest faults first).
MAX_DIAGNOSES = 12
#: Alarm windows fitted at most per log; later episodes keep the FSM's candidates, unestimated
#: (a log with hundreds of intermittent episodes stays fast).
MAX_WINDOWS = 24
#: Shortest window worth a fit [samples].
_MIN_SAMPLES = 8


def _wheels(names: Sequence[str] | set[str]) -> set[str]:
    return {split_residual(r)[1] for r in names}


def _covering(fsm: FaultSignatureMatrix, pattern: set[str]) -> tuple[list[str], set[str]]:
    """(faults whose signature contains the pattern, in FSM order; those equal to it)."""
    cover = [f for f in fsm.faults if pattern <= fsm.signature(f)]
    exact = {f for f in cover if fsm.signature(f) == pattern}
    return cover, exact


def _involved(fsm: FaultSignatureMatrix, pattern: set[str], cands: Sequence[str]) -> set[str]:
    """Every available residual of the wheels the pattern and the candidates touch."""
    wheels = _wheels(pattern) | {w for f in cands for w in _wheels(fsm.signature(f))}
    return {r for r in fsm.residuals if split_residual(r)[1] in wheels}


class _Window:
    """The fits of one alarm pattern over one window (shared by its episodes)."""

    def __init__(self, stretch: Stretch, fsm: FaultSignatureMatrix, pattern: set[str]) -> None:
        self.stretch, self.fsm, self.pattern = stretch, fsm, pattern
        self._fits: dict[tuple[frozenset[str], frozenset[str]], Fitter] = {}

    def fitter(self, alarmed: set[str], involved: set[str]) -> Fitter:
        key = (frozenset(alarmed), frozenset(involved))
        if key not in self._fits:
            self._fits[key] = Fitter(self.stretch, alarmed, involved)
        return self._fits[key]

    def ranked(self, part: set[str]) -> tuple[Estimate, ...]:
        """The single faults of ``part`` (the pattern, or one wheel's share of it), fitted and
        ranked; the pattern's alarmed residuals outside ``part`` are another fault's and stay out
        of the cost (a vehicle-level candidate touches every wheel: another wheel's fault would
        otherwise weigh the same on every candidate and tie them all)."""
        cover, exact = _covering(self.fsm, part)
        if not cover:
            return ()
        involved = _involved(self.fsm, part, cover) - (self.pattern - part)
        return rank(self.fitter(part, involved), cover, exact)


def _diagnoses(win: _Window, onset_s: float) -> list[FaultDiagnosis]:
    """The minimal diagnoses of the window's pattern, fitted jointly, fewest faults then best fit."""
    fsm, pattern = win.fsm, win.pattern
    sets = [d for d in minimal_diagnoses(fsm, pattern) if len(d) > 1][:MAX_DIAGNOSES * 4]
    if not sets:
        return []
    faults = sorted({f for d in sets for f in d}, key=fsm.faults.index)
    fit = win.fitter(pattern, _involved(fsm, pattern, faults))
    single = {e.fault: e for e in rank(fit, faults)}
    place: dict[str, int] = {}  # each fault's place among its own wheel's candidates
    for w in sorted(_wheels(pattern)):
        for i, e in enumerate(win.ranked({r for r in pattern if split_residual(r)[1] == w})):
            place.setdefault(e.fault, i)
    out = []
    for d in sets:
        ms, cost, explained = fit.fit_joint(d, [single[f] for f in d])
        if not all(_physical(win, f, m) for f, m in zip(d, ms, strict=True)):
            continue  # a friction or inertia below zero explains nothing
        out.append((FaultDiagnosis(tuple(d), ms, explained, cost, tuple(sorted(pattern)), onset_s),
                    sum(place.get(f, len(fsm.faults)) for f in d)))
    if not out:
        return []
    best = {k: min(x.cost for x, _ in out if len(x.faults) == k) for k in {len(x.faults) for x, _ in out}}

    def key(item: tuple[FaultDiagnosis, int]) -> tuple:
        x, p = item
        tied = x.cost <= best[len(x.faults)] * (1.0 + TIE) + 1e-12
        return (len(x.faults), not tied, p if tied else x.cost, x.cost)

    return [x for x, _ in sorted(out, key=key)][:MAX_DIAGNOSES]


def _physical(win: _Window, fault: str, m: float) -> bool:
    lo, hi = fault_model.magnitude_bounds(split_fault(fault)[0], win.stretch.theta(fault))
    return lo < m < hi


def _onset_order(ranked: tuple[Estimate, ...], win: _Window, onset: Callable[[], Stretch],
                 step_times: np.ndarray) -> tuple[Estimate, ...]:
    """The leading tie (:func:`bgfdi_cli.isolation.leading`) fitted again as steps on the onset
    window (:func:`onset_cost`); a sensor fault that fits the onset best leads when the steady
    leader is a sensor fault too (both steps are modelled exactly: the likelier one leads, where
    the FSM's order would be arbitrary), or when it is better than every other by more than
    :data:`TIE` (and by more than one envelope width², J > 1); otherwise the order stays (a
    parameter's step is only approximated: its steady change, through each ARR's filter). A constant encoder bias on the motor
    (−N·b) and on the wheel (b) give the same twist, but only the wheel's step moves θ̇s, hence
    the slip and r3, at its onset, and only the motor's moves θ̈e."""
    if len(ranked) < 2:
        return ranked
    lead = leading(ranked)
    if len(lead) < 2:
        return ranked
    fit = Fitter(onset(), win.pattern, _involved(win.fsm, win.pattern, [ranked[k].fault for k in lead]))
    cost = {k: onset_cost(fit, ranked[k].fault, step_times, ranked[k].magnitude) for k in lead}
    order = sorted(lead, key=lambda k: (cost[k], k))
    top = ranked[order[0]].fault
    clear = cost[order[0]] * (1.0 + TIE) < cost[order[1]] and cost[order[1]] - cost[order[0]] > 1.0
    # only a sensor's step is modelled exactly (through the engine); a parameter's is approximated
    if order[0] == lead[0] or not _sensor(top):
        return ranked
    # over another sensor fault (both steps exact), the better onset fit leads: the FSM's order
    # would be arbitrary; over a parameter only when clearly better
    if not clear and not _sensor(ranked[lead[0]].fault):
        return ranked
    return (ranked[order[0]], *(e for k, e in enumerate(ranked) if k != order[0]))


def _sensor(fault: str) -> bool:
    return fault_model.effect(split_fault(fault)[0]).kind == "sensor"


def _with_estimate(a: AlarmEpisode, ranked: Sequence[Estimate]) -> AlarmEpisode:
    if not ranked:
        return dataclasses.replace(a, candidates=())
    e = ranked[0]
    return dataclasses.replace(a, candidates=tuple(x.fault for x in ranked), magnitude=e.magnitude,
                               magnitude_low=e.low, magnitude_high=e.high, explained=e.explained, unit=e.unit)


def fit_window(alarm: AlarmEpisode, time: np.ndarray, support: int) -> tuple[int, int]:
    """The samples [lo, hi) of ``time`` an episode's candidates are fitted on: from its onset plus
    the widest filter's settle time (r1's, from the base filter's ``support`` [samples]) to its end
    or onset + :data:`WINDOW_S`, whichever is first; from the onset itself when the rest would be
    shorter than the shortest window worth a fit. hi − lo < 8 samples: not fitted."""
    from bgfdi_cli.residuals import R1_SCALE

    n = time.shape[0]
    settle = int(np.ceil(R1_SCALE * support)) + 1  # the widest filter (r1's) has passed the onset
    i0 = int(np.searchsorted(time, alarm.onset_s))
    i_end = n if alarm.end_s is None else int(np.searchsorted(time, alarm.end_s))
    hi = min(i_end, int(np.searchsorted(time, alarm.onset_s + WINDOW_S)), n)
    lo = i0 + settle if hi - (i0 + settle) >= _MIN_SAMPLES else i0
    return lo, hi


def rank_alarms(alarms: Sequence[AlarmEpisode], fsm: FaultSignatureMatrix | None, log: Log,
                params: ParameterSet, cfg: VehicleConfig, *, differentiator: str, filter_s: float,
                support: int) -> tuple[list[AlarmEpisode], list[FaultDiagnosis]]:
    """The alarms with their candidates ranked and estimated, and the several-fault diagnoses.

    log : the diagnosed log on its uniform time base; params, cfg, differentiator, filter_s : as
    the residuals were computed; support : the base filter's support [samples].
    """
    if fsm is None or not alarms:
        return list(alarms), []
    from bgfdi_cli.residuals import R1_SCALE

    time = log.time
    n = log.n
    settle = int(np.ceil(R1_SCALE * support)) + 1  # the widest filter (r1's) has passed the onset
    margin = 2 * settle + 2 * support
    lo_t = np.array([a.onset_s for a in alarms])
    hi_t = np.array([np.inf if a.end_s is None else a.end_s for a in alarms])
    span_t = np.minimum(hi_t, lo_t + WINDOW_S)  # each episode's fit window ends here at the latest
    names = [f"{a.residual}_{a.wheel}" for a in alarms]
    windows: dict[tuple[frozenset[str], int, int], _Window] = {}
    out: list[AlarmEpisode] = []
    multi: dict[tuple[str, ...], FaultDiagnosis] = {}
    for j, a in enumerate(alarms):
        overlap = (lo_t <= span_t[j]) & (hi_t >= lo_t[j])
        pattern = {names[q] for q in np.flatnonzero(overlap)} & set(fsm.residuals)
        i0 = int(np.searchsorted(time, a.onset_s))
        lo, hi = fit_window(a, time, support)
        if hi - lo < _MIN_SAMPLES or not pattern:
            out.append(a)
            continue
        key = (frozenset(pattern), lo, hi)
        win = windows.get(key)
        if win is None and len(windows) >= MAX_WINDOWS:
            out.append(a)  # past the budget: the FSM's candidates, not estimated
            continue
        try:
            if win is None:
                win = windows[key] = _Window(Stretch(log, params, cfg, differentiator, filter_s, lo, hi, margin),
                                             fsm, pattern)
            ranked = win.ranked(pattern)
            if len(ranked) > 1 and i0 >= support:  # tied faults: told apart on the onset
                on_lo, on_hi = max(0, i0 - 4 * support), min(n, i0 + settle + 4 * support)
                ranked = _onset_order(ranked, win, lambda lo_=on_lo, hi_=on_hi: Stretch(
                    log, params, cfg, differentiator, filter_s, lo_, hi_, margin),
                                      time[i0 - support:min(n, i0 + 2 * support + 1)])
            if not ranked or ranked[0].explained < EXPLAINED_MIN:
                for d in _diagnoses(win, float(a.onset_s)):
                    multi.setdefault(d.faults, d)
            if not ranked:  # several faults: this alarm's own wheel's part of the pattern
                part = {r for r in pattern if split_residual(r)[1] == a.wheel}
                ranked = tuple(e for e in win.ranked(part) if split_fault(e.fault)[1] in (a.wheel, None))
        except (BgfdiError, ValueError):  # a stretch too short for the filters at the log's edge
            out.append(a)
            continue
        out.append(_with_estimate(a, ranked))
    diagnoses = sorted(multi.values(), key=lambda d: (d.onset_s, len(d.faults)))  # stable: fit order kept
    return out, diagnoses

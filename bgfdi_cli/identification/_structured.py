"""Structured bounds (paper §V.A, docs/design.md §5): the least-squares estimate of each wheel over
the runs that identify it, its window estimates, and δ̄ = (max − mean)/θn of the estimates.

Estimates are taken on windows (each run cut into ``windows`` pieces, default one per 5 s, 2 to 8)
of every run. Windows that cannot identify the wheel (rest, too little excitation: standard errors
over :data:`WINDOW_SLACK` × the run limits) are left out, with a note, and a parameter's spread uses
only the windows that resolve it (standard error ≤ :data:`RESOLVE` × its floor; else three standard
errors of the whole estimate) — and, for the recursive methods, also the converged second half of
the recursive trajectory: ``δ̄ = max(|θ̂_w − mean_w θ̂_w|) / θn``, never below
``[uncertainty.floor]`` of the configuration.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from bgfdi_cli.errors import IdentificationError
from bgfdi_cli.identification._chain import identifiability_problem, ls_chain
from bgfdi_cli.identification._estimators import LSFit, LSStats
from bgfdi_cli.identification._windows import LiftRun
from bgfdi_cli.logs import Log

#: windows are a few seconds of a run: their identifiability limits are this much wider
WINDOW_SLACK = 3.0
#: fewest samples a window asked for with ``windows`` may hold (each fits up to 4 parameters)
MIN_WINDOW_SAMPLES = 50
#: a window takes part in a parameter's spread when its standard error is below this fraction of
#: the parameter's floor: its own estimation noise then adds at most about the floor to max − mean
RESOLVE = 0.5


@dataclass(frozen=True)
class WheelFit:
    """The least-squares identification of one wheel, before its bounds.

    runs : the lift runs that identify the wheel (the others are left out for it, with a note)
    theta, rel : Θ (8,) over all those runs and its relative standard errors (8,)
    fits : the LS fit of each regression (ratios, :class:`~._estimators.LSFit`)
    windows, windows_rel : estimates (m, 8) of the windows that identify the wheel, and their
        relative standard errors
    """

    runs: tuple[LiftRun, ...]
    theta: np.ndarray
    rel: np.ndarray
    fits: tuple[LSFit, ...]
    windows: np.ndarray
    windows_rel: np.ndarray


def n_windows(n_samples: int, dt: float, windows: int | None, path: str | None = None) -> int:
    """Windows per run: ``windows`` (at least :data:`MIN_WINDOW_SAMPLES` samples each, else an
    IdentificationError naming the run), or one per 5 s of the run, 2 to 8."""
    if windows is not None:
        if n_samples < MIN_WINDOW_SAMPLES * int(windows):
            raise IdentificationError(f"--windows {windows} leaves fewer than {MIN_WINDOW_SAMPLES} samples "
                                      f"per window ({n_samples} usable samples in the run); ask for at most "
                                      f"{max(n_samples // MIN_WINDOW_SAMPLES, 1)}", path)
        return max(int(windows), 1)
    return int(np.clip(round(n_samples * dt / 5.0), 2, 8))


def fit_wheel(j: int, w: str, regs: Sequence[LiftRun], logs: Sequence[Log],
              corr: float) -> tuple[WheelFit, list[str]]:
    """Least squares of wheel j (named w) over the runs that identify it, and its window
    estimates; also the notes on runs and windows left out. IdentificationError when no run
    identifies the wheel (naming the first run's problem)."""
    notes: list[str] = []
    # sufficient statistics per window of every run; runs and the whole data are their sums
    win_all = [r.windows[j] for r in regs]  # [run][window][regression]
    n_eq = len(win_all[0][0])
    use: list[int] = []
    problems: list[tuple[str, str]] = []
    for ri, (wr, log) in enumerate(zip(win_all, logs, strict=True)):
        rs = [sum((ws[eq] for ws in wr[1:]), wr[0][eq]) for eq in range(n_eq)]
        th_run, rel_run, _ = ls_chain(rs, corr)
        why = identifiability_problem(w, th_run, rel_run)
        if why is None:
            use.append(ri)
        else:
            problems.append((log.provenance.path, why))
    if not use:
        path, why = problems[0]
        raise IdentificationError(why + ("" if len(problems) == 1 else
                                         f" (and in the {len(problems) - 1} other run(s))"), path)
    for path, why in problems:
        notes.append(f"{path}: {why}: run left out for wheel {w}")
    win_stats = [win_all[ri] for ri in use]
    all_stats = [sum((ws[eq] for wr in win_stats for ws in wr), LSStats.zero(win_stats[0][0][eq]))
                 for eq in range(n_eq)]
    theta, rel, fits = ls_chain(all_stats, corr)
    if (why := identifiability_problem(w, theta, rel)) is not None:  # cannot happen
        raise IdentificationError(why, logs[use[0]].provenance.path)
    # window estimates (paper: max − mean)
    wins, wins_rel, skipped = [], [], 0
    for wr in win_stats:
        for ws in wr:
            th_w, rel_w, _ = ls_chain(ws, corr)
            # a window of rest (or too little excitation) says nothing about the spread
            if identifiability_problem(w, th_w, rel_w, slack=WINDOW_SLACK) is None:
                wins.append(th_w)
                wins_rel.append(rel_w)
            else:
                skipped += 1
    if skipped:
        notes.append(f"wheel {w}: {skipped} of {skipped + len(wins)} windows without enough "
                     "excitation left out of the structured bounds")
    fit = WheelFit(runs=tuple(regs[ri] for ri in use), theta=theta, rel=rel, fits=tuple(fits),
                   windows=np.array(wins).reshape(-1, 8), windows_rel=np.array(wins_rel).reshape(-1, 8))
    return fit, notes


def structured_bounds(theta: np.ndarray, rel: np.ndarray, windows: np.ndarray, windows_rel: np.ndarray,
                      trajectory: np.ndarray | None, floor: np.ndarray) -> np.ndarray:
    """Relative structured bounds δ̄ (8,), the paper's rule: (max − mean)/θn of the estimates.

    theta, rel : the estimate Θ (8,) and its relative standard errors; windows, windows_rel :
    window estimates and their relative standard errors (m, 8); trajectory : the converged part
    of a recursive estimate (k, 8) or None; floor : configured floors (8,).

    Per parameter, only windows that resolve it (relative SE ≤ RESOLVE·floor) enter max − mean:
    a short, weakly excited window's own estimation noise is not parameter uncertainty. With fewer
    than two such windows the spread is taken as three standard errors of the whole estimate.
    ``δ̄ = max(|θ̂_w − mean θ̂_w|, |θ̂_traj − mean θ̂_traj|) / θn``, never below the floor.
    """
    delta = np.empty(8)
    used = windows_in_bounds(windows_rel, floor)
    for k in range(8):
        ok = used[:, k]
        if ok.any():
            col = windows[ok, k]
            dev = float(np.max(np.abs(col - col.mean())))
        else:
            dev = 3.0 * float(rel[k]) * abs(float(theta[k]))
        if trajectory is not None:
            col = trajectory[:, k]
            dev = max(dev, _max_abs_dev(col, float(col.mean())))
        delta[k] = max(dev / abs(float(theta[k])), float(floor[k]))
    return delta


def windows_in_bounds(windows_rel: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """Which window estimates enter δ̄: shape (m, 8) bool, per window and parameter.

    A window enters a parameter's max − mean when its relative standard error is at most
    :data:`RESOLVE` × the parameter's floor (``windows_rel`` (m, 8), ``floor`` (8,)), and only
    when at least two windows do (else :func:`structured_bounds` takes three standard errors of
    the whole estimate, and no window enters). The one place the rule is decided: the bounds and
    the identify report's "excluded" marks both read it.
    """
    ok = np.asarray(windows_rel) <= RESOLVE * np.asarray(floor)[None, :]
    return ok & (ok.sum(axis=0) >= 2)[None, :]


@njit(cache=True, nogil=True)
def _max_abs_dev(x: np.ndarray, mean: float) -> float:
    """``np.max(np.abs(x - mean))`` in one pass (NaN if x holds one)."""
    out = -np.inf
    for k in range(x.shape[0]):
        v = abs(x[k] - mean)
        if v != v:
            return v
        if v > out:
            out = v
    return float(out)

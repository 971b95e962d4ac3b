"""What identification repairs or refuses in its input (docs/design.md §5): non-finite samples
(filled and marked invalid), runs too short for the filter, sample periods that differ, and lift
runs that are not — a ``speed`` above 0.1 m/s (99th percentile), or a wheel-side equation that
leaves more than 20 % of N·Δθ unexplained on a wheel whose motor turns (RMS speed > 1 rad/s: the
wheel is loaded, Fx ≠ 0). Each refusal is an :class:`~bgfdi_cli.errors.IdentificationError`
naming the file, the wheel and why.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from numba import njit

from bgfdi_cli import WHEELS
from bgfdi_cli.errors import IdentificationError
from bgfdi_cli.filters import edge
from bgfdi_cli.identification._estimators import least_squares_stats
from bgfdi_cli.identification._results import IdentifySettings
from bgfdi_cli.identification._windows import LiftRun
from bgfdi_cli.logs import Log
from bgfdi_cli.model import ARRS, REGRESSIONS, WHEEL_SENSORS

#: a run must hold this many filter edges (each ⌈5σ/dt⌉ samples), before and after trimming
MIN_EDGES = 20

#: the lift regression that must hold on every wheel whose motor turns: the one of the ARR with
#: the tire term (Fx = 0 on the lift), checked over the whole run
_WHEEL_SIDE = REGRESSIONS[next(k for k, a in enumerate(ARRS) if a.tire is not None)]
_WHEEL_SIDE_TEXT = f"{_WHEEL_SIDE.lhs.text()} = " + " + ".join(t.text() for t in _WHEEL_SIDE.columns)


def sanitize(log: Log) -> Log:
    """The log with non-finite samples of the chain signals filled by linear interpolation and
    marked invalid (so filters and observers never see NaN; kept-sample masks skip them)."""
    arrays = {k: np.asarray(getattr(log, k), dtype=float) for k in WHEEL_SENSORS}
    if _all_finite(*arrays.values()):
        return log
    bad = np.zeros(log.n, dtype=bool)
    for x in arrays.values():
        bad |= ~np.isfinite(x).all(axis=1)
    if not bad.any():
        return log
    idx = np.arange(log.n)
    filled = {}
    for k, x in arrays.items():
        x = x.copy(order="K")  # the log's layout kept (column-major from read_log)
        for j in range(x.shape[1]):
            ok = np.isfinite(x[:, j])
            x[:, j] = np.interp(idx, idx[ok], x[ok, j]) if ok.any() else 0.0
        filled[k] = x
    return dataclasses.replace(log, **filled, valid=np.asarray(log.valid, dtype=bool) & ~bad)


def _all_finite(*xs: np.ndarray) -> bool:
    """Whether every sample of the signals (n, 4) is finite (one pass each, no temporaries)."""
    return all(_finite_2d(x) for x in xs)


@njit(cache=True, nogil=True)
def _finite_2d(x: np.ndarray) -> bool:
    for k in range(x.shape[0]):
        for j in range(x.shape[1]):
            if not np.isfinite(x[k, j]):
                return False
    return True


def check_filter_width(logs: Sequence[Log], dt: float, sigma_s: float) -> None:
    """A filter wider than a run: said before paying for the filtering."""
    need = MIN_EDGES * edge(dt, sigma_s)
    for log in logs:
        if log.n < need:
            raise IdentificationError(f"filter σ = {sigma_s * 1e3:g} ms needs at least {need} "
                                      f"samples, the run has {log.n}: the run is too short for this filter",
                                      log.provenance.path)


def same_period(log: Log, dt: float) -> bool:
    """Whether ``log`` has the sample period ``dt`` (to 0.1 %)."""
    return abs(log.dt - dt) <= 1e-3 * dt


def check_period(log: Log, dt: float, what: str = "the first run's") -> None:
    """Every log of an identification has the first lift run's sample period."""
    if not same_period(log, dt):
        raise IdentificationError(f"sample period {log.dt:g} s differs from {what} {dt:g} s",
                                  log.provenance.path)


def check_lift(log: Log, regs: LiftRun, st: IdentifySettings) -> None:
    """Refuse a lift run that is not one: enough samples after trimming, no speed, and on every
    wheel whose motor turns the wheel-side equation explains the shaft torque (Fx = 0)."""
    path = log.provenance.path
    if regs.m < MIN_EDGES * edge(regs.dt, regs.sigma_s):
        raise IdentificationError(f"only {regs.m} usable samples after trimming the filter edges "
                                  "and gaps: the run is too short", path)
    v = log.speed
    if v is not None:
        # 99th percentile: a lone speed spike (GNSS glitch) does not make a run a road drive
        vmax = float(np.nanpercentile(np.abs(v), 99)) if np.isfinite(v).any() else 0.0
        if vmax > st.max_lift_speed:
            raise IdentificationError(
                f"speed reaches {vmax:.2f} m/s: not a lift run (the wheels must be off the ground, "
                f"Fx = 0); pass road drives with --road", path)
    for j, w in enumerate(WHEELS):
        if not excited(regs, j):  # a motor at rest: nothing to check (nor to identify)
            continue
        fit = least_squares_stats(regs.eq3[j], regs.corr_samples)
        if fit.rms_y == 0.0:
            continue
        ratio = fit.rms_residual / fit.rms_y
        if ratio > st.max_unexplained:
            raise IdentificationError(
                f"wheel {w}: the wheel-side equation {_WHEEL_SIDE_TEXT} leaves "
                f"{100 * ratio:.0f} % of the shaft torque unexplained: the wheel is loaded "
                f"(on the ground or braked, Fx ≠ 0), not free on a lift", path)


def excited(regs: LiftRun, j: int) -> bool:
    """Whether wheel j's motor turns in this run: RMS filtered motor speed θ̇e above 1 rad/s."""
    return bool(regs.motor_rms[j] > 1.0)


"""Uniform time base: the residual and identification filters assume uniform sampling."""

from __future__ import annotations

import dataclasses

import numpy as np

from bgfdi_cli.logs._types import Log

#: time stamps jittering by more than this fraction of the median period are resampled.
JITTER_TOLERANCE = 0.01


def uniform_grid(t: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, str] | None:
    """The uniform grid of stamps ``t`` (n ≥ 3) that jitter by more than 1 % of ``dt``, their
    median step: the grid t0 + k·dt [s] (m,), for each grid time u the index hi[u] (m,) of the
    stamps with u in (t[hi[u] − 1], t[hi[u]]], and the provenance note; None when they do not."""
    n = t.shape[0]
    dev = np.abs(np.diff(t) - dt)
    if float(dev.max()) <= JITTER_TOLERANCE * dt:
        return None
    # any step off the period is resampled (a dropped sample, 2 periods, is neither jitter nor a
    # gap the loader masks); the note tells jitter from the steps that are whole missing periods
    near = dev < 0.5 * dt
    jitter = float(dev[near].max()) if near.any() else 0.0
    long_steps = int(np.count_nonzero(~near))
    del dev, near
    m = int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    tu = t[0] + np.arange(m) * dt
    hi = np.clip(np.searchsorted(t, tu, side="left"), 1, n - 1)
    what = []
    if jitter > JITTER_TOLERANCE * dt:
        what.append(f"time stamps jitter by up to {jitter * 1e3:.3g} ms ({jitter / dt:.1%} of the "
                    f"{dt * 1e3:.4g} ms period)")
    if long_steps:
        what.append(f"{long_steps} step{'s' if long_steps > 1 else ''} of 1.5 periods or more "
                    "(missing samples or gaps)")
    note = f"{' and '.join(what)}: resampled linearly onto a uniform {1 / dt:.6g} Hz grid ({m} samples)"
    return tu, hi, note


def grid_valid(t: np.ndarray, hi: np.ndarray, dt: float, valid: np.ndarray) -> np.ndarray:
    """``valid`` on the grid of :func:`uniform_grid`: both samples around a grid time valid and
    not separated by a gap (a step over two periods); shape (m,) bool."""
    return valid[hi] & valid[hi - 1] & (t[hi] - t[hi - 1] <= 2.0 * dt)


def uniform_time_base(log: Log) -> Log:
    """The log on a uniform time base t0 + k·dt (dt the median period) when its time stamps jitter
    by more than 1 % of dt; otherwise the log itself.

    Treating jittered stamps as uniform turns the jitter into an error of θ̇·δt in every angle
    (±0.1 ms at 200 rad/s is 0.02 rad, ~50 encoder counts), which the differentiators then amplify.
    Every signal is interpolated linearly at the same instants — the same linear operation on all
    terms of each ARR — and a resampled sample is valid when both samples around it are valid and
    are not separated by a gap (a step over two periods). The resampling is recorded in the
    provenance notes.
    """
    t = np.asarray(log.time, dtype=float)
    if log.n < 3:
        return log
    dt = log.dt
    grid = uniform_grid(t, dt)
    if grid is None:
        return log
    tu, hi, note = grid
    vu = grid_valid(t, hi, dt, np.asarray(log.valid, dtype=bool))

    def interp(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x)
        if x.dtype == bool:
            return x[hi] & x[hi - 1]
        if x.ndim == 1:
            return np.interp(tu, t, x.astype(float))
        # column-major (n, m), as read_log's arrays
        return np.stack([np.interp(tu, t, x[:, j].astype(float)) for j in range(x.shape[1])], axis=0).T

    changes: dict[str, object] = {
        "time": tu,
        "voltage": interp(log.voltage),
        "current": interp(log.current),
        "motor_angle": interp(log.motor_angle),
        "wheel_angle": interp(log.wheel_angle),
        "vehicle": {k: interp(v) for k, v in log.vehicle.items()},
        "valid": vu,
    }
    vv = getattr(log, "vehicle_valid", None)
    if vv:
        changes["vehicle_valid"] = {k: interp(v) for k, v in vv.items()}
    changes["provenance"] = dataclasses.replace(log.provenance, notes=(*log.provenance.notes, note))
    return dataclasses.replace(log, **changes)

"""Compensation of a late vehicle-speed source (docs/design.md §3.4, §5.6).

A source late by L logs v(t − L) at t; reading its samples at t + L gives v(t) back. The speed and
the yaw rate (one source, the vehicle topic) are shifted; at the end of the log, where t + L lies
beyond the last sample, the last value is held (those samples lie inside the filters' edge mask
for any latency below the filter support).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from bgfdi_cli.logs import Log


def shift_signal(t: np.ndarray, y: np.ndarray, latency: float) -> np.ndarray:
    """y read at t + latency, shape (n,): linear interpolation over its finite samples; samples
    that were not finite stay NaN."""
    ok = np.isfinite(y)
    if not ok.any():
        return y
    return np.where(ok, np.interp(t + latency, t[ok], y[ok]), np.nan)


def compensate_latency(log: Log, latency: float | None) -> Log:
    """``log`` with ``speed`` and ``yaw_rate`` read ``latency`` [s] later; ``log`` itself when the
    latency is None or 0 or the log has no speed."""
    if not latency or log.speed is None:
        return log
    t = np.asarray(log.time, dtype=float)
    veh = dict(log.vehicle)
    for k in ("speed", "yaw_rate"):
        if k in veh:
            veh[k] = shift_signal(t, np.asarray(veh[k], dtype=float), float(latency))
    return dataclasses.replace(log, vehicle=veh)

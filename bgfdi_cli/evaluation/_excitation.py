"""Where a log excites a fault: onsets drawn from the log's own signals (docs/design.md §9.1).

A fault acts on the residuals through one term of an ARR (§3.1), so it shows only where that
term's signal is not zero: an inductance step through di/dt, an inertia step through θ̈, a stuck
sensor only once the true signal has moved away from the value it froze at, a yaw-rate gain only
in a bend. :func:`excitation` gives, per fault class, the signal its effect is proportional to,
taken from the log alone (never from a ground truth); :func:`excited_onsets` puts the onsets at
fractions of the log's *excited time* for that class instead of fractions of its span, so that on
a drive which is mostly a steady cruise the faults that need a transient meet one.

A sample is excited where |s| ≥ :data:`EXCITED_SHARE` × the 99th percentile of |s| over the log
(the level of its transients; the noise of a steady part stays below it). A class whose signal is
excited everywhere (a bias, a drift, a resistance at a cruise) gets the onsets of the span, and so
does one excited nowhere (a yaw-rate gain on a straight drive: it is then honestly missed).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

#: time scale of the smoothing before each derivative [s] (the excitation is a rough measure)
SMOOTHING_S = 0.05
#: a sample is excited where |s| ≥ this share of the 99th percentile of |s|
EXCITED_SHARE = 0.1

# per target: the signal (and derivative order) its fault's effect is proportional to — for a
# parameter the ARR term it multiplies (§3.1), for a sensor per fault kind
_PARAMETER_SIGNAL: Mapping[str, tuple[str, int]] = {
    "L": ("current", 1), "R": ("current", 0), "ke": ("motor_angle", 1), "Je": ("motor_angle", 2),
    "fe": ("motor_angle", 1), "K": ("current", 0), "Js": ("wheel_angle", 2), "fs": ("wheel_angle", 1),
    "rho": ("wheel_angle", 1), "Fx": ("wheel_angle", 1),
}
#: sensor fault kind → derivative order of the sensor's own signal (None: excited everywhere);
#: an angle's gain error (g − 1)·θ grows while it turns: its first derivative
_KIND_ORDER: Mapping[str, int | None] = {"bias": None, "drift": None, "gain": 0, "stuck": 1,
                                         "noise": None, "dropout": None}
_ANGLES = ("motor_angle", "wheel_angle")


def _smooth(x: np.ndarray, dt: float) -> np.ndarray:
    from scipy.ndimage import gaussian_filter1d

    return gaussian_filter1d(x, max(SMOOTHING_S / dt, 1.0), axis=0, mode="nearest")


def _derivative(x: np.ndarray, t: np.ndarray, order: int) -> np.ndarray:
    """The ``order``-th derivative of ``x`` (shape (n,) or (n, 4)) on time base ``t``, each step
    after a Gaussian smoothing of :data:`SMOOTHING_S` (non-finite samples held from their
    neighbours first, then marked non-finite again)."""
    x = np.asarray(x, dtype=float)
    bad = ~np.isfinite(x)
    if bad.any():
        x = x.copy()
        for col in range(x.shape[1] if x.ndim == 2 else 1):
            v = x[:, col] if x.ndim == 2 else x
            ok = np.isfinite(v)
            if ok.any():
                v[~ok] = np.interp(t[~ok], t[ok], v[ok])
            else:
                v[:] = 0.0
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    y = _smooth(x, dt)
    for _ in range(order):
        y = _smooth(np.gradient(y, t, axis=0), dt)
    y[bad] = np.nan
    return y


def excitation(log: Any, target: str, kind: str | None, wheel: int | None) -> np.ndarray | None:
    """|s(t)|, shape (n,): the signal the effect of a fault of ``target`` (``kind`` for a sensor
    fault) on wheel index ``wheel`` (None for a vehicle sensor) is proportional to, from ``log``
    alone; None when the fault acts alike everywhere (a bias, a drift) or the signal is absent."""
    if kind is None:
        if target not in _PARAMETER_SIGNAL:
            return None
        name, order = _PARAMETER_SIGNAL[target]
    else:
        order_k = _KIND_ORDER.get(kind)
        if order_k is None:
            return None
        name, order = target, order_k
        if name in _ANGLES and kind == "gain":
            order = 1
    x = getattr(log, name, None)
    if x is None:
        return None
    x = np.asarray(x, dtype=float)
    if x.ndim == 2:
        x = x[:, wheel if wheel is not None else 0]
    return np.abs(_derivative(x, np.asarray(log.time, dtype=float), order))


def excited_onsets(time: np.ndarray, s: np.ndarray | None, fractions: Sequence[float]) -> tuple[float, ...] | None:
    """The times [s] at which ``fractions`` of the log's excited time have passed (the first
    sample reaching each share), or None when every sample, or none, is excited (the span's
    fractions then apply)."""
    if s is None:
        return None
    finite = np.isfinite(s)
    if not finite.any():
        return None
    level = EXCITED_SHARE * float(np.percentile(s[finite], 99))
    excited = finite & (s >= level) & (s > 0)
    if excited.all() or not excited.any():
        return None
    t = np.asarray(time, dtype=float)
    dt = np.diff(t, prepend=t[0])
    cum = np.cumsum(np.where(excited, dt, 0.0))
    total = float(cum[-1])
    if total <= 0:
        return None
    return tuple(round(float(t[min(int(np.searchsorted(cum, f * total)), t.size - 1)]), 6) for f in fractions)


def class_onsets(log: Any, classes: Sequence[Any], fractions: Sequence[float]) -> dict[str, tuple[float, ...]]:
    """Per fault class (:class:`~bgfdi_cli.evaluation.FaultClass`) whose excitation on ``log`` is
    partial: its onsets at ``fractions`` of the excited time (:func:`excited_onsets`)."""
    from bgfdi_cli import WHEELS

    out: dict[str, tuple[float, ...]] = {}
    cache: dict[tuple[str, str | None, int | None], tuple[float, ...] | None] = {}
    for cls in classes:
        tf = cls.template
        w = WHEELS.index(tf.wheel) if tf.wheel is not None else None
        key = (tf.target, tf.kind, w)
        if key not in cache:
            cache[key] = excited_onsets(log.time, excitation(log, tf.target, tf.kind, w), fractions)
        if cache[key] is not None:
            out[cls.name] = cache[key]  # type: ignore[assignment]
    return out

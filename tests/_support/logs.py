"""Small deterministic logs built from arrays (no file involved), for tests of every layer."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from bgfdi_cli.logs import Log, Provenance


def synthetic_log(
    n: int = 400,
    rate: float = 1000.0,
    *,
    seed: int = 0,
    time: np.ndarray | None = None,
    vehicle: Mapping[str, np.ndarray] | None | str = "default",
    **arrays: np.ndarray,
) -> Log:
    """A small, deterministic :class:`Log` built from arrays (no file involved).

    Per-wheel arrays (``voltage``, ``current``, ``motor_angle``, ``wheel_angle``, shape (n, 4))
    default to smooth seeded signals with values already on the CSV/MCAP decimal grid, so a
    write/read round trip reproduces them exactly. ``vehicle="default"`` gives ``speed`` and
    ``yaw_rate``; pass a mapping to choose, or None for no vehicle signals.
    """
    t = np.arange(n) / rate if time is None else np.asarray(time, dtype=float)
    n = t.shape[0]
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, size=4)
    tt = t[:, None]
    default = {
        "voltage": np.round(12.0 + 6.0 * np.sin(2 * np.pi * 1.5 * tt + phase), 3),
        "current": np.round(3.0 * np.cos(2 * np.pi * 0.7 * tt + phase) + rng.normal(0, 0.05, (n, 4)), 4),
        "motor_angle": np.round(150.0 * tt + 2.0 * np.sin(tt + phase), 7),
        "wheel_angle": np.round(15.0 * tt + 0.2 * np.sin(tt + phase), 7),
    }
    default.update({k: np.asarray(v, dtype=float) for k, v in arrays.items()})
    if isinstance(vehicle, str):
        vehicle = {"speed": np.round(2.0 + np.sin(t), 4), "yaw_rate": np.round(0.1 * np.cos(t), 5)}
    return Log(
        time=t, vehicle=dict(vehicle or {}), valid=np.ones(n, dtype=bool), masked=(),
        provenance=Provenance(path="<synthetic>", sha256="", format="synthetic"),
        **default,
    )


def log_window(log, t_a: float, t_b: float):
    """The samples of ``log`` in [t_a, t_b), every per-sample array cut alike, time from 0."""
    i, j = np.searchsorted(log.time, [t_a, t_b])
    changes = {}
    for f in dataclasses.fields(log):
        v = getattr(log, f.name)
        if isinstance(v, np.ndarray) and v.shape[:1] == (log.n,):
            changes[f.name] = v[i:j]
        elif f.name in ("vehicle", "vehicle_valid"):
            changes[f.name] = {k: a[i:j] for k, a in v.items()}
    changes["time"] = np.round(log.time[i:j] - log.time[i], 9)
    changes["masked"] = ()
    return dataclasses.replace(log, **changes)

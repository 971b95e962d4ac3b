"""Drives: the lift calibration excitation and the road speed profiles.

Lift (docs/design.md §5, paper §V.A): wheels free, ``Fx = 0``. Each motor gets its own voltage:

    u_j(t) = level_j(t) + multisine_j(t)        clipped to ±0.95·supply

* ``level_j``: a staircase of random levels (held 2.5 s each, in [−6, 14] V, reversals included):
  steps excite the electrical time constant L/R ≈ 0.23 s and the mechanical one
  J·R/ke² ≈ 0.14 s, and the speed range separates ``fe``, ``fs`` from the inertias;
* ``multisine_j``: 24 log-spaced tones 0.2–40 Hz and a comb of 11 tones over 15–28 Hz, random
  phases, amplitudes weighted ×2 in 12–30 Hz, so the shaft resonance ω² = K·(1/Je + N²/Js) (≈ 21 Hz for the reference chain) is
  excited — it is what makes ``K``, ``Je`` and ``Js`` separable; peak ≈ 6 V.

Wheels use independent random streams (``SeedSequence([seed, 101, j])``), so their inputs are
uncorrelated. Road: a speed set-point v_ref(t) [m/s] from a named profile or a CSV file
(columns ``time,speed``), piecewise linear, held at its last value. A profile may steer: a
yaw-rate set-point r_ref(t) [rad/s] (:data:`YAW_PROFILES`, or a third CSV column ``yaw_rate``)
that the steering follows (docs/design.md §2.2); surfaces and grades come from the scenario's
``[[road]]`` segments.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from bgfdi_cli._files import read_text
from bgfdi_cli.errors import ConfigError

#: Named road profiles: breakpoints (time [s], speed [m/s]), linear in between, last value held.
PROFILES: dict[str, tuple[tuple[float, float], ...]] = {
    # 0 → 4 m/s at 0.5 m/s², then hold (the scenario runs)
    "cruise": ((0.0, 0.0), (2.0, 0.0), (10.0, 4.0)),
    # varied speeds 1–5 m/s with accelerations and decelerations (road calibration)
    "calibration": ((0.0, 0.0), (2.0, 0.0), (6.0, 2.0), (14.0, 2.0), (18.0, 4.0), (26.0, 4.0),
                    (30.0, 5.0), (36.0, 5.0), (42.0, 2.0), (50.0, 2.0), (54.0, 3.5), (62.0, 3.5),
                    (68.0, 1.0), (76.0, 1.0), (80.0, 3.0), (90.0, 3.0), (95.0, 4.5), (110.0, 4.5),
                    (116.0, 1.5), (120.0, 1.5)),
    # stop and go: 0 → 3 m/s in 6 s, hold 8 s, stop in 5 s, wait 5 s; repeated
    "urban": tuple(
        (24.0 * c + dt, v) for c in range(10)
        for dt, v in ((0.0, 0.0), (2.0, 0.0), (8.0, 3.0), (16.0, 3.0), (21.0, 0.0))
    ),
}

#: A field drive (docs/design.md §2.2), 19.5 s: off at 1.2 m/s² with a left bend at 3 m/s
#: (0.25 rad/s) and a right one (0.2 rad/s), 4 m/s and regenerative braking at 1.5 m/s² to a
#: standstill, 1.5 m/s in reverse with a bend, a stop, and a restart with a bend while accelerating.
PROFILES["field"] = ((0.0, 0.0), (1.0, 0.0), (3.5, 3.0), (7.5, 3.0), (8.5, 4.0), (9.0, 4.0),
                     (11.7, 0.0), (13.2, 0.0), (14.2, -1.5), (15.2, -1.5), (16.2, 0.0), (16.7, 0.0),
                     (19.0, 3.0))

#: Yaw-rate set-points of the steered profiles: breakpoints (time [s], yaw rate [rad/s]), linear in
#: between, last value held (left turns positive).
YAW_PROFILES: dict[str, tuple[tuple[float, float], ...]] = {
    "field": ((0.0, 0.0), (3.5, 0.0), (4.0, 0.25), (5.5, 0.25), (6.0, 0.0), (6.2, 0.0),
              (6.5, -0.2), (7.0, -0.2), (7.5, 0.0), (14.3, 0.0), (14.5, 0.2), (15.0, 0.2),
              (15.3, 0.0), (17.5, 0.0), (17.8, 0.15), (18.7, 0.15), (19.0, 0.0)),
}

#: Drives of ``bgfdi simulate``.
DRIVES: tuple[str, ...] = ("lift", "road")


def profile_names() -> tuple[str, ...]:
    """The named road profiles, sorted."""
    return tuple(sorted(PROFILES))


def load_profile_table(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Read a profile CSV: header ``time,speed`` or ``time,speed,yaw_rate`` (s, m/s, rad/s), time
    strictly increasing → (time, speed, yaw_rate or None)."""
    p = Path(path)
    text = read_text(p, ConfigError, "profile file")
    rows = list(csv.reader(text.splitlines()))
    head = [c.strip() for c in rows[0]] if rows else []
    if head[:2] != ["time", "speed"] or head[2:] not in ([], ["yaw_rate"]):
        raise ConfigError("speed profile must have the header 'time,speed' or 'time,speed,yaw_rate'", p)
    cols = len(head)
    names = ",".join(head)
    out: list[list[float]] = []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        try:
            vals = [float(row[c]) for c in range(cols)]
        except (ValueError, IndexError):
            raise ConfigError(f"line {lineno}: expected {cols} numbers {names}, got {row!r}", p) from None
        if not all(np.isfinite(vals)):
            raise ConfigError(f"line {lineno}: values must be finite", p)
        out.append(vals)
    if not out:
        raise ConfigError("speed profile has no rows", p)
    arr = np.array(out)
    if np.any(np.diff(arr[:, 0]) <= 0):
        raise ConfigError("speed profile: time must be strictly increasing", p)
    return arr[:, 0], arr[:, 1], (arr[:, 2] if cols == 3 else None)


def load_profile_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a speed profile CSV (header ``time,speed[,yaw_rate]``; s, m/s) → (time, speed)."""
    t, v, _ = load_profile_table(path)
    return t, v


def yaw_reference(profile: str | Path, t: np.ndarray) -> np.ndarray | None:
    """Yaw-rate set-point at times ``t`` (n,) [s] → (n,) [rad/s], or None for an unsteered profile
    (a name without :data:`YAW_PROFILES` entry, a CSV without a ``yaw_rate`` column)."""
    name = str(profile)
    if name in PROFILES:
        if name not in YAW_PROFILES:
            return None
        bp = np.array(YAW_PROFILES[name], dtype=float)
        return np.interp(np.asarray(t, dtype=float), bp[:, 0], bp[:, 1])
    tb, _, yb = load_profile_table(name)
    return None if yb is None else np.interp(np.asarray(t, dtype=float), tb, yb)


def speed_reference(profile: str | Path, t: np.ndarray, *, max_speed: float | None = None) -> np.ndarray:
    """Speed set-point at times ``t`` (n,) [s] → (n,) [m/s].

    ``profile``: a name of :data:`PROFILES` or a path to a ``time,speed`` CSV file. Speeds beyond
    ``max_speed`` [m/s] are an error (the drive could not follow them).
    """
    name = str(profile)
    if name in PROFILES:
        bp = np.array(PROFILES[name], dtype=float)
        tb, vb = bp[:, 0], bp[:, 1]
        where: str | None = None
    elif name.lower().endswith(".csv") or Path(name).exists():
        tb, vb = load_profile_csv(name)
        where = name
    else:
        raise ConfigError(f"unknown speed profile {name!r} (one of {', '.join(profile_names())}, "
                          "or a CSV file with columns time,speed)")
    if max_speed is not None and np.max(np.abs(vb)) > max_speed:
        raise ConfigError(f"speed profile exceeds the vehicle's max_speed {max_speed} m/s", where)
    return np.interp(np.asarray(t, dtype=float), tb, vb)


def lift_excitation(t: np.ndarray, seed: int, *, supply_voltage: float) -> np.ndarray:
    """Per-wheel calibration voltages on the lift, shape (n, 4) [V] (see the module docstring)."""
    t = np.asarray(t, dtype=float)
    n = t.shape[0]
    out = np.empty((n, 4))
    # Hz: log-spaced over the band, plus a dense comb over the shaft resonance
    freqs = np.concatenate([np.geomspace(0.2, 40.0, 24), np.linspace(15.25, 27.75, 11)])
    weight = np.where((freqs >= 12.0) & (freqs <= 30.0), 2.0, 1.0)
    hold = 2.5  # s per staircase level
    n_levels = int(np.floor(t[-1] / hold)) + 1 if n else 1
    for j in range(4):
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), 101, j])))
        levels = rng.uniform(-6.0, 14.0, n_levels)
        levels[0] = rng.uniform(6.0, 12.0)  # start forward
        phases = rng.uniform(0.0, 2.0 * np.pi, freqs.size)
        ms = np.sin(2.0 * np.pi * t[:, None] * freqs[None, :] + phases[None, :]) @ weight
        ms *= 6.0 / max(float(np.max(np.abs(ms))), 1e-12)
        lev = levels[np.minimum((t // hold).astype(int), n_levels - 1)]
        out[:, j] = lev + ms
    lim = 0.95 * supply_voltage
    return np.clip(out, -lim, lim)

"""The loaded-log object: one time base, per-wheel arrays, vehicle signals, masks, provenance."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class MaskedInterval:
    """A time interval [start_s, end_s] in which samples are not to be trusted, and why."""

    start_s: float
    end_s: float
    reason: str  # e.g. "gap", "nan current_rl", "standstill", "saturation voltage_fl"


@dataclass(frozen=True)
class SourceInfo:
    """One source stream of a log (an MCAP topic, or the CSV table) as found by the loader."""

    name: str  # MCAP topic, or "csv"
    n_samples: int
    rate_hz: float  # median sample rate
    signals: tuple[str, ...]  # canonical signals it fed
    start_s: float = 0.0  # first sample time [s], on the log's time axis
    end_s: float = 0.0  # last sample time [s]
    max_step_s: float = 0.0  # longest step between consecutive samples [s]
    jitter_s: float = 0.0  # median |step − median step| [s]


@dataclass(frozen=True)
class Provenance:
    """Where a log came from and what the loader did to it."""

    path: str
    sha256: str
    format: str  # "csv", "csv.gz", "csv.zst", "mcap"
    sources: tuple[SourceInfo, ...] = ()
    notes: tuple[str, ...] = ()  # alignment and resampling done, in words
    warnings: tuple[str, ...] = ()  # e.g. truncated MCAP: where it stops
    metadata: Mapping[str, str] = field(default_factory=dict)  # MCAP metadata records, flattened
    #: MCAP: absolute log_time [ns since epoch] of ``time == 0``; other formats: the absolute
    #: time [ns UTC] of ``time == 0`` when the time base is an epoch, else None.
    start_ns: int | None = None
    #: whether ``start_ns`` is a UTC instant (an epoch time base, docs/design.md §1.9)
    epoch: bool = False

    def utc(self, t_s: float) -> str | None:
        """ISO-8601 UTC text of the log time ``t_s`` [s] when the time base is an epoch, else None."""
        if not self.epoch or self.start_ns is None:
            return None
        from bgfdi_cli.logs._timebase import utc_text

        return utc_text(self.start_ns + round(float(t_s) * 1e9))


@dataclass(frozen=True)
class Log:
    """A log on one time base.

    Attributes
    ----------
    time : ndarray, shape (n,)
        Sample time [s], strictly increasing: a CSV's time column as logged (usually starting at
        0); for MCAP, ``log_time`` relative to the first message of the mapped topics (so 0 unless
        a vehicle topic starts before the traction topics, or the time base was trimmed to the
        traction topics' common span). ``provenance.start_ns`` is the MCAP epoch of ``time == 0``.
    voltage, current, motor_angle, wheel_angle : ndarray, shape (n, 4)
        Armature voltage [V], armature current [A], motor-shaft angle [rad], wheel angle [rad],
        columns in wheel order fl, fr, rl, rr. ``read_log`` stores them column-major (each wheel's
        column contiguous, as the residual engine and identification read them); any layout works.
    vehicle : Mapping[str, ndarray]
        Vehicle-level signals present in the log, each shape (n,): ``speed`` [m/s],
        ``yaw_rate`` [rad/s], ``x``, ``y`` [m], ``heading`` [rad].
    valid : ndarray, shape (n,), bool
        False inside masked intervals of the required (per-wheel) signals: NaN/inf runs, which the
        loader fills by linear interpolation so that every array stays finite, and the two samples
        on either side of a gap in time.
    masked : tuple of MaskedInterval
        The masked intervals, for reporting (gaps, required and vehicle signals), sorted by start.
    provenance : Provenance
    vehicle_valid : Mapping[str, ndarray]
        Per vehicle signal, shape (n,), bool: False where the signal was not logged (NaN/inf, or
        outside the span of its slower topic) and has been filled by interpolation or held at the
        nearest logged value. A signal absent from this mapping is valid everywhere.
    """

    time: np.ndarray
    voltage: np.ndarray
    current: np.ndarray
    motor_angle: np.ndarray
    wheel_angle: np.ndarray
    vehicle: Mapping[str, np.ndarray]
    valid: np.ndarray
    masked: tuple[MaskedInterval, ...]
    provenance: Provenance
    vehicle_valid: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.time.shape[0])

    @cached_property
    def dt(self) -> float:
        """Median sample period [s] (computed once per Log: a diff and a median over every sample,
        ~10 ms on 10⁶ rows, were paid by each of the loader, engine, report and outputs)."""
        return float(np.median(np.diff(self.time)))

    @property
    def duration(self) -> float:
        """Time span [s]."""
        return float(self.time[-1] - self.time[0])

    @property
    def speed(self) -> np.ndarray | None:
        """Vehicle speed [m/s], shape (n,), or None when not logged."""
        return self.vehicle.get("speed")

    @property
    def yaw_rate(self) -> np.ndarray | None:
        """Yaw rate [rad/s], shape (n,), or None when not logged."""
        return self.vehicle.get("yaw_rate")

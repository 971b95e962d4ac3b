"""A fault scenario as data: the targets a fault may have, :class:`Fault` (its profile over time)
and :class:`Scenario` (the file format is described in :mod:`bgfdi_cli.scenario`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bgfdi_cli.model import CHAIN_KEYS
from bgfdi_cli.scenario.road import RoadSegment, SpeedSource

#: Parameters of a chain a fault may change (Θ of docs/design.md §5, and the wheel radius).
PARAMETER_TARGETS: tuple[str, ...] = (*CHAIN_KEYS, "rho")
#: External load force on a wheel [N].
FORCE_TARGETS: tuple[str, ...] = ("Fx",)
#: Measured signals a sensor fault may corrupt.
SENSOR_TARGETS: tuple[str, ...] = ("voltage", "current", "motor_angle", "wheel_angle", "speed", "yaw_rate")
#: Vehicle-level sensor targets: no ``wheel``.
VEHICLE_TARGETS: tuple[str, ...] = ("speed", "yaw_rate")
PROFILES: tuple[str, ...] = ("step", "ramp", "intermittent")
SENSOR_KINDS: tuple[str, ...] = ("bias", "drift", "gain", "stuck", "noise", "dropout")

#: Angle signals: outputs of encoders, kept on the count grid.
ENCODER_SIGNALS: tuple[str, ...] = ("motor_angle", "wheel_angle")

#: Amplitude key of step/intermittent faults, per sensor kind (None: the kind has no amplitude).
AMPLITUDE_KEY: Mapping[str | None, str | None] = {
    None: "value", "bias": "value", "drift": None, "gain": "gain", "noise": "sigma",
    "stuck": None, "dropout": None,
}


@dataclass(frozen=True)
class Fault:
    """One fault of a scenario.

    Attributes
    ----------
    target : str
        A parameter (:data:`PARAMETER_TARGETS`), ``"Fx"``, or a sensor (:data:`SENSOR_TARGETS`).
    wheel : str or None
        ``fl fr rl rr``; None for the vehicle-level sensors ``speed`` and ``yaw_rate``.
    profile : str
        ``step``, ``ramp`` or ``intermittent``.
    start : float
        Onset [s] from the log's first sample.
    end : float or None
        The fault is active on ``start ≤ t < end`` (None: to the end of the log).
    kind : str or None
        Sensor fault kind (:data:`SENSOR_KINDS`); None for parameter and force faults.
    value : float or None
        Step/intermittent amplitude: additive change (parameters, ``Fx``, bias), the factor of a
        ``gain`` fault, σ of a ``noise`` fault; None for ramps, ``stuck`` and ``dropout``.
    rate, max : float or None
        Ramp slope [unit/s] and optional cap [unit] of the change.
    period, duty : float or None
        Intermittent period [s] and on-fraction in (0, 1].
    """

    target: str
    wheel: str | None
    profile: str
    start: float
    end: float | None = None
    kind: str | None = None
    value: float | None = None
    rate: float | None = None
    max: float | None = None
    period: float | None = None
    duty: float | None = None

    @property
    def name(self) -> str:
        """Fault name as in the FSM (docs/design.md §4): ``R_rl``, ``current_fr``, ``speed``."""
        return self.target if self.wheel is None else f"{self.target}_{self.wheel}"

    @property
    def is_parameter(self) -> bool:
        """True for faults of the plant (parameters and ``Fx``), which need a replay."""
        return self.target in PARAMETER_TARGETS or self.target in FORCE_TARGETS

    @property
    def is_sensor(self) -> bool:
        """True for sensor faults, applied to the logged signal directly."""
        return self.kind is not None

    def active(self, t: np.ndarray) -> np.ndarray:
        """Where the fault acts, shape (n,) bool: inside [start, end) and, if intermittent, on-phase.

        ``t`` : ndarray, shape (n,) — time [s] from the log's first sample.
        """
        t = np.asarray(t, dtype=float)
        on = t >= self.start
        if self.end is not None:
            on &= t < self.end
        if self.profile == "intermittent":
            assert self.period is not None and self.duty is not None
            if self.duty < 1.0:
                # cycle k starts at start + k·period; the same expressions give the ground truth's
                # edges, so both agree to the last bit at the boundaries
                k = np.floor((t - self.start) / self.period)
                k = np.where(t >= self.start + (k + 1) * self.period, k + 1, k)
                k = np.where(t < self.start + k * self.period, k - 1, k)
                on &= t < self.start + k * self.period + self.duty * self.period
        return on

    def magnitude(self, t: np.ndarray) -> np.ndarray:
        """The fault's change over time, shape (n,), 0 where inactive (before start, after end).

        Parameters, ``Fx``, bias, drift: the additive change in the target's unit. ``gain``: the
        change of the factor (gain − 1). ``noise``: σ. ``stuck``, ``dropout``: 1 where active.
        """
        t = np.asarray(t, dtype=float)
        on = self.active(t)
        if self.profile == "ramp":
            assert self.rate is not None
            m = self.rate * np.maximum(t - self.start, 0.0)
            if self.max is not None:
                m = np.minimum(m, self.max) if self.rate >= 0 else np.maximum(m, self.max)
        elif self.kind in ("stuck", "dropout"):
            m = np.ones_like(t)
        else:
            assert self.value is not None
            m = np.full_like(t, self.value - 1.0 if self.kind == "gain" else self.value)
        return np.where(on, m, 0.0)

    def is_null(self) -> bool:
        """True when the fault changes nothing whatever the log (zero amplitude, gain 1, σ 0)."""
        if self.kind in ("stuck", "dropout"):
            return False
        if self.profile == "ramp":
            return self.rate == 0.0 or self.max == 0.0
        return self.value == (1.0 if self.kind == "gain" else 0.0)

    def describe(self) -> dict[str, Any]:
        """The fault's fields as in the scenario file (JSON/TOML-able; None fields left out)."""
        d: dict[str, Any] = {"target": self.target}
        if self.wheel is not None:
            d["wheel"] = self.wheel
        if self.kind is not None:
            d["kind"] = self.kind
        d["profile"] = self.profile
        d["start"] = self.start
        for k in ("end", "rate", "max", "period", "duty"):
            v = getattr(self, k)
            if v is not None:
                d[k] = v
        key = AMPLITUDE_KEY[self.kind]
        if self.value is not None and key is not None:
            d[key] = self.value
        return d


@dataclass(frozen=True)
class Scenario:
    """A named set of faults (``faults`` may be empty: normal operation), and the field conditions
    of a simulated drive: road segments (``road``) and the speed source (``speed_source``)."""

    name: str
    faults: tuple[Fault, ...]
    path: str | None = None
    description: str = ""
    road: tuple[RoadSegment, ...] = ()
    speed_source: SpeedSource | None = None

    @property
    def has_field(self) -> bool:
        """True when the scenario sets road segments or a speed source (simulation only)."""
        return bool(self.road) or self.speed_source is not None

    @property
    def parameter_faults(self) -> tuple[Fault, ...]:
        """Faults of the plant (parameters, ``Fx``): they need a healthy/faulty replay."""
        return tuple(f for f in self.faults if f.is_parameter)

    @property
    def sensor_faults(self) -> tuple[Fault, ...]:
        """Sensor faults, applied to the logged signals."""
        return tuple(f for f in self.faults if f.is_sensor)

    def to_doc(self) -> dict[str, Any]:
        """The scenario as a TOML/JSON-able document that :func:`parse_scenario` reads back."""
        doc: dict[str, Any] = {"name": self.name}
        if self.description:
            doc["description"] = self.description
        doc["fault"] = [f.describe() for f in self.faults]
        if self.road:
            doc["road"] = [r.describe() for r in self.road]
        if self.speed_source is not None:
            doc["speed_source"] = self.speed_source.describe()
        return doc

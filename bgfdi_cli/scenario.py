"""Fault scenarios (DESIGN §6): the file format shared by ``bgfdi simulate`` and ``bgfdi inject``.

A scenario is a name and zero or more faults (zero faults = normal operation)::

    name = "resistance-ramp-rl"
    description = "optional free text"

    [[fault]]
    target = "R"          # parameter L R ke Je fe K Js fs rho | "Fx" | sensor (see below)
    wheel = "rl"          # fl fr rl rr; omitted (forbidden) for vehicle-level sensors speed, yaw_rate
    profile = "ramp"      # step | ramp | intermittent   (optional, default "step"; "ramp" for drift)
    start = 50.0          # s from the log's first sample, ≥ 0 (required)
    end = 120.0           # s, optional: the fault disappears at `end` (active on start ≤ t < end)
    rate = 0.0125         # ramp: change per second (additive, target's unit per s)
    max = 0.2             # ramp: optional cap on the change (same sign as rate)

Profile fields (all numbers finite; every other key is an error):

* ``step``:         ``value`` — the change while active.
* ``ramp``:         ``rate`` [unit/s], optional ``max`` — change ``rate·(t − start)``, capped at ``max``.
* ``intermittent``: ``value``, ``period`` [s] > 0, ``duty`` in (0, 1] — the change is ``value`` during
  the first ``duty·period`` of every period from ``start`` (a deterministic on/off pattern), 0 otherwise.

Targets:

* parameters ``L R ke Je fe K Js fs rho`` of one wheel's chain: additive change in the parameter's SI
  unit (H, Ω, V·s/rad, kg·m², N·m·s/rad, N·m/rad, kg·m², N·m·s/rad, m);
* ``Fx`` of one wheel: an external load force [N] added to that wheel's tire–road force (positive
  resists forward motion: an obstacle, a dragging brake);
* sensors ``voltage current motor_angle wheel_angle`` (per wheel) and ``speed yaw_rate`` (vehicle):
  the logged signal itself is corrupted; the fault needs ``kind``:

  ========  ==========================================================================  =============
  kind      effect on the measured signal y while active                                amplitude key
  ========  ==========================================================================  =============
  bias      y + b, b in the signal's unit (``value``; ramp: ``rate``/``max``)           ``value``
  drift     y + rate·(t − start), capped at ``max`` (= a bias with a ramp profile)      ``rate``
  gain      y·gain (step/intermittent); ramp: y·(1 + rate·(t − start)) capped           ``gain``
  stuck     y held at its value at the onset of each active interval                    —
  noise     y + σ·n, n ~ N(0, 1) seeded (ramp: σ = rate·(t − start), capped at max)      ``sigma``
  dropout   the samples become NaN (missing)                                            —
  ========  ==========================================================================  =============

  ``stuck`` and ``dropout`` take ``step`` or ``intermittent`` only. Encoder angles stay on their
  count grid: the change added to an angle is rounded to whole counts.

Errors name the file and the field, faults counted from 1 in file order:
``scenario.toml: fault[2].wheel: unknown wheel 'rx'``.

One-off faults on the command line (``--fault``), see :func:`parse_fault_option`::

    TARGET[:WHEEL][:PROFILE|KIND][:KEY=VALUE,KEY=VALUE,...]
    R:rl:ramp:start=50,rate=0.0125,max=0.2
    current:fr:bias:start=10,value=3
    speed:drift:start=5,rate=0.01,max=0.2
    Fx:fl:intermittent:start=20,value=300,period=2,duty=0.25
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.errors import ScenarioError

#: Parameters of a chain a fault may change (Θ of DESIGN §5, and the wheel radius).
PARAMETER_TARGETS: tuple[str, ...] = ("L", "R", "ke", "Je", "fe", "K", "Js", "fs", "rho")
#: External load force on a wheel [N].
FORCE_TARGETS: tuple[str, ...] = ("Fx",)
#: Measured signals a sensor fault may corrupt.
SENSOR_TARGETS: tuple[str, ...] = ("voltage", "current", "motor_angle", "wheel_angle", "speed", "yaw_rate")
#: Vehicle-level sensor targets: no ``wheel``.
VEHICLE_TARGETS: tuple[str, ...] = ("speed", "yaw_rate")
PROFILES: tuple[str, ...] = ("step", "ramp", "intermittent")
SENSOR_KINDS: tuple[str, ...] = ("bias", "drift", "gain", "stuck", "noise", "dropout")

#: Θ order of :attr:`PlantTrajectories.chain` (= ``bgfdi_cli.config.CHAIN_KEYS``).
_CHAIN_ORDER: tuple[str, ...] = ("L", "R", "ke", "Je", "fe", "K", "Js", "fs")
#: Angle signals: outputs of encoders, kept on the count grid.
ENCODER_SIGNALS: tuple[str, ...] = ("motor_angle", "wheel_angle")

#: Amplitude key of step/intermittent faults, per sensor kind (None: the kind has no amplitude).
_AMPLITUDE_KEY: Mapping[str | None, str | None] = {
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
        """Fault name as in the FSM (DESIGN §4): ``R_rl``, ``current_fr``, ``speed``."""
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
        key = _AMPLITUDE_KEY[self.kind]
        if self.value is not None and key is not None:
            d[key] = self.value
        return d


@dataclass(frozen=True)
class Scenario:
    """A named set of faults (``faults`` may be empty: normal operation)."""

    name: str
    faults: tuple[Fault, ...]
    path: str | None = None
    description: str = ""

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
        return doc


# ----------------------------------------------------------------------------------------------
# parsing and validation

_COMMON_KEYS = frozenset({"target", "wheel", "profile", "start", "end", "kind"})
_PROFILE_KEYS: Mapping[str, frozenset[str]] = {
    "step": frozenset({"value"}),
    "ramp": frozenset({"rate", "max"}),
    "intermittent": frozenset({"value", "period", "duty"}),
}
_ALL_KEYS = _COMMON_KEYS | {"value", "rate", "max", "period", "duty", "gain", "sigma"}


def _number(sec: Mapping[str, Any], key: str, where: str, path: str, *, required: bool = True) -> float | None:
    if key not in sec:
        if required:
            raise ScenarioError(f"{where}.{key}: missing", path)
        return None
    v = sec[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(f"{where}.{key}: must be a number, got {v!r}", path)
    if not math.isfinite(v):
        raise ScenarioError(f"{where}.{key}: must be finite, got {v!r}", path)
    return float(v)


def _string(sec: Mapping[str, Any], key: str, where: str, path: str) -> str | None:
    if key not in sec:
        return None
    v = sec[key]
    if not isinstance(v, str):
        raise ScenarioError(f"{where}.{key}: must be a string, got {v!r}", path)
    return v


def parse_fault(sec: Mapping[str, Any], where: str = "fault", path: str = "<scenario>") -> Fault:
    """Validate one fault table (``where`` names it in messages, e.g. ``fault[2]``)."""
    if not isinstance(sec, Mapping):
        raise ScenarioError(f"{where}: must be a table", path)
    unknown = sorted(set(sec) - _ALL_KEYS)
    if unknown:
        raise ScenarioError(f"{where}.{unknown[0]}: unknown key", path)
    target = _string(sec, "target", where, path)
    if target is None:
        raise ScenarioError(f"{where}.target: missing", path)
    known = (*PARAMETER_TARGETS, *FORCE_TARGETS, *SENSOR_TARGETS)
    if target not in known:
        raise ScenarioError(f"{where}.target: unknown target {target!r} (one of {' '.join(known)})", path)
    sensor = target in SENSOR_TARGETS

    wheel = _string(sec, "wheel", where, path)
    if target in VEHICLE_TARGETS:
        if wheel is not None:
            raise ScenarioError(f"{where}.wheel: not allowed for the vehicle-level target {target!r}", path)
    elif wheel is None:
        raise ScenarioError(f"{where}.wheel: missing (target {target!r} is per wheel: "
                            f"{' '.join(WHEELS)})", path)
    elif wheel not in WHEELS:
        raise ScenarioError(f"{where}.wheel: unknown wheel {wheel!r} (one of {' '.join(WHEELS)})", path)

    kind = _string(sec, "kind", where, path)
    if sensor:
        if kind is None:
            raise ScenarioError(f"{where}.kind: missing (sensor target {target!r} needs one of "
                                f"{' '.join(SENSOR_KINDS)})", path)
        if kind not in SENSOR_KINDS:
            raise ScenarioError(f"{where}.kind: unknown kind {kind!r} (one of {' '.join(SENSOR_KINDS)})", path)
    elif kind is not None:
        raise ScenarioError(f"{where}.kind: only sensor faults have a kind (target {target!r})", path)

    profile = _string(sec, "profile", where, path)
    if profile is None:
        profile = "ramp" if kind == "drift" else "step"
    if profile not in PROFILES:
        raise ScenarioError(f"{where}.profile: unknown profile {profile!r} (one of {' '.join(PROFILES)})", path)
    if kind == "drift" and profile != "ramp":
        raise ScenarioError(f"{where}.profile: a drift is a ramp, got {profile!r}", path)
    if kind in ("stuck", "dropout") and profile == "ramp":
        raise ScenarioError(f"{where}.profile: a {kind} fault has no ramp (step or intermittent)", path)

    # which keys this fault may carry
    amp_key = _AMPLITUDE_KEY[kind]
    allowed = set(_COMMON_KEYS)
    if profile == "ramp":
        allowed |= {"rate", "max"}
    else:
        if amp_key is not None:
            allowed.add(amp_key)
        if profile == "intermittent":
            allowed |= {"period", "duty"}
    extra = sorted(set(sec) - allowed)
    if extra:
        what = f"{profile} {kind} fault" if kind else f"{profile} fault"
        raise ScenarioError(f"{where}.{extra[0]}: not a field of a {what}", path)

    start = _number(sec, "start", where, path)
    assert start is not None
    if start < 0:
        raise ScenarioError(f"{where}.start: must be ≥ 0 s, got {start!r}", path)
    end = _number(sec, "end", where, path, required=False)
    if end is not None and end <= start:
        raise ScenarioError(f"{where}.end: must be after start ({start!r} s), got {end!r}", path)

    value = rate = cap = period = duty = None
    if profile == "ramp":
        rate = _number(sec, "rate", where, path)
        cap = _number(sec, "max", where, path, required=False)
        assert rate is not None
        if cap is not None and cap * rate < 0:
            raise ScenarioError(f"{where}.max: must have the sign of rate ({rate!r}), got {cap!r}", path)
        if kind == "noise" and rate < 0:
            raise ScenarioError(f"{where}.rate: σ cannot decrease, got {rate!r}", path)
    elif amp_key is not None:
        value = _number(sec, amp_key, where, path)
        assert value is not None
        if kind == "noise" and value < 0:
            raise ScenarioError(f"{where}.sigma: must be ≥ 0, got {value!r}", path)
    if profile == "intermittent":
        period = _number(sec, "period", where, path)
        duty = _number(sec, "duty", where, path)
        assert period is not None and duty is not None
        if period <= 0:
            raise ScenarioError(f"{where}.period: must be > 0 s, got {period!r}", path)
        if not 0 < duty <= 1:
            raise ScenarioError(f"{where}.duty: must be in (0, 1], got {duty!r}", path)
    return Fault(target=target, wheel=wheel, profile=profile, start=start, end=end, kind=kind,
                 value=value, rate=rate, max=cap, period=period, duty=duty)


def parse_scenario(doc: Mapping[str, Any], path: str = "<scenario>", *,
                   extra_keys: tuple[str, ...] = ()) -> Scenario:
    """Validate a parsed scenario document (see the module docstring) and build a :class:`Scenario`.

    ``extra_keys``: further top-level keys the caller handles itself (ignored here), so that a
    command may keep its own settings in the same file.
    """
    allowed = {"name", "description", "fault", *extra_keys}
    unknown = sorted(set(doc) - allowed)
    if unknown:
        raise ScenarioError(f"{unknown[0]}: unknown key", path)
    name = doc.get("name", Path(path).stem if path and not path.startswith("<") else "scenario")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"name: must be a non-empty string, got {name!r}", path)
    desc = doc.get("description", "")
    if not isinstance(desc, str):
        raise ScenarioError(f"description: must be a string, got {desc!r}", path)
    raw = doc.get("fault", [])
    if isinstance(raw, Mapping):
        raise ScenarioError("fault: must be an array of tables, written [[fault]]", path)
    if not isinstance(raw, list | tuple):
        raise ScenarioError(f"fault: must be an array of tables, got {raw!r}", path)
    faults = tuple(parse_fault(sec, f"fault[{i}]", path) for i, sec in enumerate(raw, start=1))
    return Scenario(name=name, faults=faults, path=None if path.startswith("<") else path,
                    description=desc)


def load_scenario(path: str | Path, *, extra_keys: tuple[str, ...] = ()) -> Scenario:
    """Read and validate a scenario TOML file."""
    from bgfdi_cli._files import read_toml

    return parse_scenario(read_toml(path, ScenarioError), str(Path(path)), extra_keys=extra_keys)


def scenario_from_options(path: str | os.PathLike[str] | None, fault_specs: Sequence[str]) -> Scenario | None:
    """The scenario of a command line: ``-s FILE`` plus any ``--fault SPEC`` (appended), a
    scenario of the ``--fault`` faults alone, or None when neither is given."""
    extra = tuple(parse_fault_option(f) for f in fault_specs)
    if path is not None:
        scenario = load_scenario(path)
        return dataclasses.replace(scenario, faults=scenario.faults + extra)
    if not extra:
        return None
    return Scenario(name="+".join(f.name for f in extra), faults=extra, path="--fault")


def parse_fault_option(text: str) -> Fault:
    """Parse a one-off fault given on the command line.

    Syntax ``TARGET[:WHEEL][:PROFILE|KIND][:KEY=VALUE,KEY=VALUE,...]``; tokens after the target
    are recognised by their value (a wheel name, a profile, a sensor kind), the last one holds
    the scenario-file fields as ``key=value`` pairs (numbers, or the words of ``profile``/``kind``).
    Examples: ``R:rl:ramp:start=50,rate=0.0125,max=0.2``, ``current:fr:bias:start=10,value=3``,
    ``speed:noise:start=0,sigma=0.05``. Errors are :class:`ScenarioError` of ``--fault``.
    """
    where, path = "fault", f"--fault {text!r}"
    tokens = [s.strip() for s in text.strip().split(":")]
    if not tokens or not tokens[0]:
        raise ScenarioError("empty fault; expected TARGET[:WHEEL][:PROFILE|KIND][:KEY=VALUE,...]", path)
    doc: dict[str, Any] = {"target": tokens[0]}
    for tok in tokens[1:]:
        if "=" in tok:
            for pair in (p.strip() for p in tok.split(",")):
                if not pair:
                    continue
                key, sep, val = pair.partition("=")
                key, val = key.strip(), val.strip()
                if not sep or not key:
                    raise ScenarioError(f"expected KEY=VALUE, got {pair!r}", path)
                if key in doc:
                    raise ScenarioError(f"{where}.{key}: given twice", path)
                if key in ("target", "wheel", "profile", "kind"):
                    doc[key] = val
                else:
                    try:
                        doc[key] = float(val)
                    except ValueError:
                        raise ScenarioError(f"{where}.{key}: must be a number, got {val!r}", path) from None
        elif tok in WHEELS:
            _put(doc, "wheel", tok, path)
        elif tok in PROFILES:
            _put(doc, "profile", tok, path)
        elif tok in SENSOR_KINDS:
            _put(doc, "kind", tok, path)
        else:
            raise ScenarioError(f"unknown token {tok!r} (a wheel {'/'.join(WHEELS)}, a profile "
                                f"{'/'.join(PROFILES)}, a kind {'/'.join(SENSOR_KINDS)}, or KEY=VALUE,...)",
                                path)
    return parse_fault(doc, where, path)


def _put(doc: dict[str, Any], key: str, val: str, path: str) -> None:
    if key in doc:
        raise ScenarioError(f"fault.{key}: given twice", path)
    doc[key] = val


# ----------------------------------------------------------------------------------------------
# plant faults


@dataclass(frozen=True)
class PlantTrajectories:
    """Additive changes of the plant over time, for the faulty replay (DESIGN §6).

    Attributes
    ----------
    chain : ndarray, shape (n, 4, 8)
        Additive offsets to Θ = [L, R, ke, Je, fe, K, Js, fs] of each wheel (SI units).
    rho : ndarray, shape (n, 4)
        Additive change of each wheel's radius [m].
    Fx_ext : ndarray, shape (n, 4)
        External load force on each wheel [N], added to the tire–road force (positive resists
        forward motion).
    """

    chain: np.ndarray
    rho: np.ndarray
    Fx_ext: np.ndarray
    any: bool = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "any", bool(np.any(self.chain) or np.any(self.rho)
                                             or np.any(self.Fx_ext)))


def plant_trajectories(scenario: Scenario, t: np.ndarray) -> PlantTrajectories:
    """Sum the scenario's parameter and force faults over the time base ``t`` (shape (n,), s)."""
    t = np.asarray(t, dtype=float)
    n = t.shape[0]
    chain = np.zeros((n, 4, 8))
    rho = np.zeros((n, 4))
    fx = np.zeros((n, 4))
    for f in scenario.parameter_faults:
        j = WHEELS.index(f.wheel)  # type: ignore[arg-type]
        m = f.magnitude(t)
        if f.target == "rho":
            rho[:, j] += m
        elif f.target == "Fx":
            fx[:, j] += m
        else:
            chain[:, j, _CHAIN_ORDER.index(f.target)] += m
    return PlantTrajectories(chain=chain, rho=rho, Fx_ext=fx)


# ----------------------------------------------------------------------------------------------
# sensor faults


def _hold_at_onset(y: np.ndarray, on: np.ndarray) -> np.ndarray:
    """y held at its value at the onset of each run of ``on`` (shape (n,)).

    The held value is the last logged (finite) sample at or before the run's first sample; samples
    missing in the log (NaN: a slower stream's empty cells) stay missing.
    """
    n = y.shape[0]
    idx = np.arange(n)
    first = on & ~np.concatenate(([False], on[:-1]))
    seg = np.maximum.accumulate(np.where(first, idx, 0))
    last_ok = np.maximum.accumulate(np.where(np.isfinite(y), idx, -1))
    src = last_ok[seg]
    held = np.where(src >= 0, y[np.maximum(src, 0)], np.nan)
    return np.where(on & np.isfinite(y), held, y)


def _apply_one(f: Fault, t: np.ndarray, y: np.ndarray, on: np.ndarray, rng_seed: tuple[int, int],
               q: float | None) -> np.ndarray:
    """One sensor fault on one signal column y (n,), returning a new array."""
    if not on.any():
        return y
    out = y.copy()
    if f.kind == "dropout":
        out[on] = np.nan
        return out
    if f.kind == "stuck":
        return _hold_at_onset(y, on)
    if f.kind in ("bias", "drift"):
        delta = f.magnitude(t)[on]
    elif f.kind == "gain":
        ya = y[on]
        delta = (ya * f.value - ya) if f.profile != "ramp" else ya * f.magnitude(t)[on]
        if q is None:  # exact y·gain where active
            out[on] = ya * f.value if f.profile != "ramp" else ya * (1.0 + f.magnitude(t)[on])
            return out
    else:  # noise
        rng = np.random.default_rng(np.random.SeedSequence(list(rng_seed)))
        delta = f.magnitude(t)[on] * rng.standard_normal(y.shape[0])[on]
    if q is not None:  # encoders: change by whole counts, so the output stays on the count grid
        delta = np.round(delta / q) * q
    out[on] = y[on] + delta
    return out


def apply_sensor_faults(scenario: Scenario, t: np.ndarray, signals: Mapping[str, np.ndarray], *,
                        seed: int, encoder_counts: Mapping[str, int]) -> dict[str, np.ndarray]:
    """Apply the scenario's sensor faults to measured signals, in file order.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time [s] from the log's first sample.
    signals : mapping
        ``voltage``, ``current``, ``motor_angle``, ``wheel_angle`` of shape (n, 4) and ``speed``,
        ``yaw_rate`` of shape (n,); any may be absent, unless a fault targets it.
    seed : int
        Seed of the ``noise`` faults (fault k draws from ``SeedSequence([seed, k])``).
    encoder_counts : mapping
        Counts per revolution of the encoders, ``{"motor_angle": 16384, "wheel_angle": 65536}``;
        angle changes are rounded to whole counts of 2π/counts rad.

    Returns
    -------
    dict
        Every input signal, as a copy; samples where no fault is active keep their values exactly.
    """
    t = np.asarray(t, dtype=float)
    out = {k: np.array(v, dtype=float, copy=True) for k, v in signals.items()}
    for k, f in enumerate(scenario.faults, start=1):
        if f.is_sensor and f.target not in out:
            raise ScenarioError(f"fault[{k}].target: the log has no {f.target!r} signal",
                                scenario.path or "<scenario>")
    for stem, arr in out.items():
        if stem not in SENSOR_TARGETS:
            continue
        if arr.ndim == 1:
            out[stem] = apply_sensor_faults_column(scenario, stem, None, t, arr, seed=seed,
                                                   encoder_counts=encoder_counts)
        else:
            for j, w in enumerate(WHEELS):
                arr[:, j] = apply_sensor_faults_column(scenario, stem, w, t, arr[:, j], seed=seed,
                                                       encoder_counts=encoder_counts)
    return out


def apply_sensor_faults_column(scenario: Scenario, stem: str, wheel: str | None, t: np.ndarray,
                               y: np.ndarray, *, seed: int,
                               encoder_counts: Mapping[str, int]) -> np.ndarray:
    """The scenario's sensor faults on one measured stream, in file order.

    ``stem`` is a sensor target (``current``, ``speed``...), ``wheel`` its wheel (None for vehicle
    signals); ``t`` (m,) [s from the log's start] and ``y`` (m,) are that stream's own samples (a
    topic may have its own rate). Same seeding as :func:`apply_sensor_faults`. Returns ``y`` itself
    when no fault touches it, else a new array.
    """
    t = np.asarray(t, dtype=float)
    q = None
    if stem in ENCODER_SIGNALS:
        counts = encoder_counts.get(stem)
        q = 2.0 * math.pi / counts if counts else None
    for k, f in enumerate(scenario.faults, start=1):
        if f.is_sensor and f.target == stem and f.wheel == wheel:
            y = _apply_one(f, t, np.asarray(y, dtype=float), f.active(t), (int(seed), k), q)
    return y


# ----------------------------------------------------------------------------------------------
# ground truth


def _events(f: Fault, t0: float, t1: float) -> list[tuple[float, float, float]]:
    """(time, left value, right value) of the fault's magnitude at its jumps and kinks in (t0, t1]."""
    ev: list[tuple[float, float, float]] = []
    stop = t1 if f.end is None else min(f.end, t1)
    if f.profile == "ramp":
        assert f.rate is not None
        ev.append((f.start, 0.0, 0.0))
        if f.max is not None and f.rate != 0:
            knee = f.start + f.max / f.rate
            if f.end is None or knee < f.end:
                ev.append((knee, f.max, f.max))
        if f.end is not None:
            left = float(f.magnitude(np.array([np.nextafter(f.end, -np.inf)]))[0])
            ev.append((f.end, left, 0.0))
    else:
        v = float(f.magnitude(np.array([f.start]))[0])
        if f.profile == "step":
            ev.append((f.start, 0.0, v))
            if f.end is not None:
                ev.append((f.end, v, 0.0))
        else:
            assert f.period is not None and f.duty is not None
            k = 0
            while True:
                on_t = f.start + k * f.period
                if on_t >= stop:
                    break
                off_t = f.start + k * f.period + f.duty * f.period
                if f.duty < 1.0 or k == 0:
                    ev.append((on_t, 0.0, v))
                if f.duty < 1.0 and off_t < stop:
                    ev.append((off_t, v, 0.0))
                k += 1
            if f.end is not None and bool(f.active(np.array([np.nextafter(f.end, -np.inf)]))[0]):
                ev.append((f.end, v, 0.0))
    return [e for e in ev if t0 < e[0] <= t1]


def _intervals(f: Fault, t0: float, t1: float) -> list[list[float | None]]:
    """Active intervals [on, off] within the log; off is None when still active at its end."""
    ivs: list[list[float | None]] = []
    stop = math.inf if f.end is None else f.end
    if f.profile == "intermittent" and f.duty is not None and f.duty < 1.0:
        assert f.period is not None
        k = max(0, math.floor((t0 - f.start) / f.period))
        while True:
            a = f.start + k * f.period
            if a > t1 or a >= stop:
                break
            b = min(f.start + k * f.period + f.duty * f.period, stop)
            if b > t0:
                ivs.append([max(a, t0), None if b > t1 else b])
            k += 1
    elif f.start <= t1 and stop > t0:
        ivs.append([max(f.start, t0), None if stop > t1 else stop])
    return ivs


def ground_truth(scenario: Scenario, t: np.ndarray) -> dict[str, Any]:
    """Which fault is active when, with its magnitude over time, for a log on time base ``t`` [s].

    The magnitude (as :meth:`Fault.magnitude`) is given as breakpoints ``time``, ``value``: linear
    interpolation between consecutive points reproduces it exactly (a jump is two points at the
    same time). ``active`` lists the intervals ``[on_s, off_s]`` inside the log (``off_s`` null
    while still active at the log's end); ``onsets_s`` maps each fault name to its onset [s].
    JSON-able, deterministic.
    """
    t = np.asarray(t, dtype=float)
    t0, t1 = float(t[0]), float(t[-1])
    faults = []
    for f in scenario.faults:
        pts: list[tuple[float, float]] = [(t0, float(f.magnitude(np.array([t0]))[0]))]
        for time, left, right in _events(f, t0, t1):
            if pts[-1][0] != time or pts[-1][1] != left:
                pts.append((time, left))
            if right != left:
                pts.append((time, right))
        if pts[-1][0] < t1:
            pts.append((t1, float(f.magnitude(np.array([t1]))[0])))
        ivs = _intervals(f, t0, t1)
        entry: dict[str, Any] = {
            "name": f.name,
            "target": f.target,
            "wheel": f.wheel,
            "kind": f.kind,
            "profile": f.profile,
            "onset_s": f.start,
            "end_s": f.end,
            "in_log": bool(ivs),
            "fields": f.describe(),
            "unit": _unit(f),
            "active": ivs,
            "magnitude": {"time": [p[0] for p in pts], "value": [p[1] for p in pts]},
        }
        faults.append(entry)
    onsets: dict[str, float] = {}
    for f in scenario.faults:
        onsets[f.name] = min(onsets.get(f.name, math.inf), f.start)
    return {"scenario": scenario.name, "description": scenario.description,
            "log_span_s": [t0, t1], "faults": faults, "onsets_s": onsets}


_UNITS: Mapping[str, str] = {
    "L": "H", "R": "Ohm", "ke": "V*s/rad", "Je": "kg*m^2", "fe": "N*m*s/rad", "K": "N*m/rad",
    "Js": "kg*m^2", "fs": "N*m*s/rad", "rho": "m", "Fx": "N", "voltage": "V", "current": "A",
    "motor_angle": "rad", "wheel_angle": "rad", "speed": "m/s", "yaw_rate": "rad/s",
}


def _unit(f: Fault) -> str:
    """Unit of :meth:`Fault.magnitude`."""
    if f.kind == "gain":
        return "1 (gain - 1)"
    if f.kind in ("stuck", "dropout"):
        return "1 (active)"
    return _UNITS[f.target]

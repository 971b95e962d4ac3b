"""The fault catalogue of a campaign: which faults, at which magnitudes and onsets (docs/design.md §9).

A :class:`FaultClass` is one fault of the scenario-file syntax without its onset, with the list of
magnitudes it is tried at; a :class:`Catalogue` is the classes plus the onsets (seconds, or
fractions of each log's span). :func:`default_catalogue` covers every column of the fault
signature matrix (each parameter and the load force of each wheel, each per-wheel sensor with a
bias, a gain, a stuck and a drift fault, the vehicle speed and yaw-rate sensors likewise), at the
magnitudes of :data:`REFERENCE_MAGNITUDES` scaled to the vehicle of the parameter set;
:func:`load_catalogue` reads one's own from TOML.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from bgfdi_cli.errors import ScenarioError
from bgfdi_cli.scenario import (
    FORCE_TARGETS,
    PARAMETER_TARGETS,
    SENSOR_TARGETS,
    Fault,
    parse_fault,
)

#: the sensor fault kinds of the default catalogue, in this order
DEFAULT_KINDS: tuple[str, ...] = ("bias", "gain", "stuck", "drift")
#: default onsets, as fractions of each log's span (first to last sample), or of its excited time
DEFAULT_ONSET_FRACTIONS: tuple[float, ...] = (0.4, 0.65)
#: what ``onset_fractions`` are fractions of: the log's span (``time``) or, per class, the part of
#: it where the log excites that fault (``excitation``, :mod:`bgfdi_cli.evaluation._excitation`)
ONSET_BASES: tuple[str, ...] = ("time", "excitation")

#: Magnitudes of the default catalogue on the reference vehicle (configs/robucar.toml), with why.
#: Parameter and force faults are steps (additive, SI unit of the target); sensor faults per kind:
#: ``bias`` value, ``gain`` factor, ``drift`` (rate per s, cap). Scaled to another vehicle by
#: :func:`scale_factors`.
REFERENCE_MAGNITUDES: Mapping[str, Mapping[str, Any]] = {
    "L": {"value": 0.0375, "why": "+50 % armature inductance (winding short)"},
    "R": {"value": 0.1, "why": "+0.1 Ω armature resistance, the paper's detection point"},
    "ke": {"value": 0.01, "why": "+10 % EMF/torque constant (magnet ageing, other sign)"},
    "Je": {"value": 2.0e-3, "why": "+100 % motor-side inertia"},
    "fe": {"value": 2.0e-3, "why": "+2e-3 N·m·s/rad motor friction (the friction ramp's value 20 s in)"},
    "K": {"value": -10.0, "why": "−50 % shaft stiffness (a cracked coupling)"},
    "Js": {"value": 0.25, "why": "+100 % wheel-side inertia"},
    "fs": {"value": 0.1, "why": "+0.1 N·m·s/rad wheel-side friction (a bearing going)"},
    "rho": {"value": -0.02, "why": "a 2 cm puncture, the paper's"},
    "Fx": {"value": 100.0, "why": "+100 N load on one wheel (a dragging brake)"},
    "voltage": {"bias": 1.0, "gain": 1.1, "drift": (0.1, 2.0), "why": "1 V, 10 %, 0.1 V/s to 2 V"},
    "current": {"bias": 5.0, "gain": 1.2, "drift": (0.5, 5.0), "why": "5 A (the shipped scenario), 20 %, 0.5 A/s to 5 A"},
    "motor_angle": {"bias": 0.5, "gain": 1.01, "drift": (0.05, 1.0), "why": "0.5 rad, 1 %, 0.05 rad/s to 1 rad"},
    "wheel_angle": {"bias": 0.05, "gain": 1.01, "drift": (0.005, 0.1), "why": "0.05 rad, 1 %, 5 mrad/s to 0.1 rad"},
    "speed": {"bias": 0.05, "gain": 1.05, "drift": (0.01, 0.2), "why": "0.05 m/s (the shipped scenario), 5 %, 0.01 m/s² to 0.2 m/s"},
    "yaw_rate": {"bias": 0.1, "gain": 1.5, "drift": (0.01, 0.2), "why": "0.1 rad/s, 50 %, 0.01 rad/s² to 0.2 rad/s"},
}


@dataclass(frozen=True)
class FaultClass:
    """One fault of a catalogue, tried at each of its magnitudes and each onset.

    name : the class name (``R_rl``, ``current_fr:bias``); unique in its catalogue
    fault : the FSM column the class is a fault of (``R_rl``, ``current_fr``, ``speed``)
    template : the fault with ``start = 0`` and the first magnitude (a validated :class:`Fault`)
    key : the field the magnitudes set (``value``, ``gain``, ``rate``, ``sigma``), None for a
        fault without magnitude (``stuck``)
    magnitudes : the values of ``key`` tried, in the unit of the target (gain: the factor)
    onsets : onsets of this class [s], None: the catalogue's
    why : what the magnitude stands for (the default catalogue's documentation)
    """

    name: str
    fault: str
    template: Fault
    key: str | None
    magnitudes: tuple[float | None, ...]
    onsets: tuple[float, ...] | None = None
    why: str = ""

    @property
    def kind(self) -> str | None:
        """Sensor fault kind, None for a parameter or force fault."""
        return self.template.kind

    @property
    def wheel(self) -> str | None:
        return self.template.wheel

    def fault_at(self, magnitude: float | None, onset_s: float) -> Fault:
        """The fault of this class at ``magnitude`` (of :attr:`key`), starting at ``onset_s``."""
        changes: dict[str, Any] = {"start": float(onset_s)}
        if self.key is not None and magnitude is not None:
            changes["value" if self.key in ("gain", "sigma") else self.key] = float(magnitude)  # Fault keeps both in value
        if self.template.end is not None:
            changes["end"] = float(onset_s) + float(self.template.end)
        return replace(self.template, **changes)

    def to_json(self) -> dict[str, Any]:
        """The class as ``metrics.json`` lists it (the fault's fields, its magnitudes, onsets)."""
        fields = {k: v for k, v in _fields(self.template).items() if k != "start"}
        if self.key is not None:
            fields.pop(self.key, None)
        return {"name": self.name, "fault": self.fault, "fields": fields, "key": self.key,
                "magnitudes": list(self.magnitudes), "onsets_s": None if self.onsets is None else list(self.onsets),
                "why": self.why}


@dataclass(frozen=True)
class Catalogue:
    """The faults of a campaign.

    name : a name for the catalogue (``default``, or the file's ``name``)
    classes : the fault classes, in order
    onsets_s : onsets [s] from each log's first sample, or None
    onset_fractions : onsets as fractions of each log's span (used when ``onsets_s`` is None)
    source : where it came from (``default``, a file path)
    onset_basis : ``time`` (fractions of the span) or ``excitation`` (fractions of the time the
        log excites each class, :func:`bgfdi_cli.evaluation._excitation.class_onsets`)
    """

    name: str
    classes: tuple[FaultClass, ...]
    onsets_s: tuple[float, ...] | None
    onset_fractions: tuple[float, ...] = DEFAULT_ONSET_FRACTIONS
    source: str = "default"
    onset_basis: str = "time"

    def onsets_for(self, cls: FaultClass, span: tuple[float, float],
                   excited: Mapping[str, tuple[float, ...]] | None = None) -> tuple[float, ...]:
        """The onsets [s] of ``cls`` on a log spanning ``span`` = (first, last) sample time;
        ``excited``: that log's excited-time onsets per class (used with the ``excitation``
        basis; a class not in it gets the span's fractions)."""
        if cls.onsets is not None:
            return cls.onsets
        if self.onsets_s is not None:
            return self.onsets_s
        if self.onset_basis == "excitation" and excited is not None and cls.name in excited:
            return excited[cls.name]
        t0, t1 = span
        return tuple(round(t0 + f * (t1 - t0), 6) for f in self.onset_fractions)

    def class_named(self, name: str) -> FaultClass:
        for c in self.classes:
            if c.name == name:
                return c
        raise KeyError(name)

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "source": self.source,
                "onsets_s": None if self.onsets_s is None else list(self.onsets_s),
                "onset_fractions": list(self.onset_fractions), "onset_basis": self.onset_basis,
                "classes": [c.to_json() for c in self.classes]}


def _fields(f: Fault) -> dict[str, Any]:
    out: dict[str, Any] = {"target": f.target}
    for k in ("wheel", "kind", "profile", "start", "end", "value", "rate", "max", "period", "duty"):
        v = getattr(f, k)
        if v is not None:
            out[k] = v
    if f.kind == "gain" and "value" in out:
        out["gain"] = out.pop("value")
    if f.kind == "noise" and "value" in out:
        out["sigma"] = out.pop("value")
    return out


def amplitude_key(fields: Mapping[str, Any]) -> str | None:
    """The field a magnitude sets for a fault given by its scenario fields: ``rate`` for a ramp
    (and a drift), else the kind's amplitude (``value``, ``gain``, ``sigma``), None for ``stuck``
    and ``dropout``."""
    kind = fields.get("kind")
    profile = fields.get("profile", "ramp" if kind == "drift" else "step")
    if profile == "ramp":
        return "rate"
    return {None: "value", "bias": "value", "gain": "gain", "noise": "sigma"}.get(kind)


def class_name(f: Fault) -> str:
    """Default class name: the FSM column, ``:kind`` for a sensor fault, ``:profile`` for a
    parameter fault that is not a step (``R_rl``, ``current_fr:bias``, ``fe_rl:ramp``)."""
    if f.kind is not None:
        return f"{f.name}:{f.kind}"
    return f.name if f.profile == "step" else f"{f.name}:{f.profile}"


# ----------------------------------------------------------------------------------------------
# the default catalogue


def scale_factors(params: Any, reference: Any) -> dict[str, list[float]]:
    """Per target, per wheel (fl fr rl rr), the factor taking a reference-vehicle magnitude to the
    vehicle of ``params`` (a ParameterSet; ``reference`` the reference VehicleConfig): a parameter
    by the ratio of its nominal value to the reference's (the same relative change), the radius by
    the radius ratio, a load force by the mass ratio, a current by the rated current
    (motor power / supply voltage), a voltage by the supply voltage; angles, the speed and the yaw
    rate keep their magnitude (a property of the sensor, not of the vehicle)."""
    from bgfdi_cli.model import CHAIN_KEYS

    v, rv = params.vehicle, reference.vehicle
    out: dict[str, list[float]] = {}
    for k in CHAIN_KEYS:
        out[k] = [float(x) / float(getattr(reference.chain, k)) for x in params.nominal(k)]
    out["rho"] = [float(x) / rv.rho for x in params.rho()]
    out["Fx"] = [v.mass / rv.mass] * 4
    out["current"] = [(v.motor_power / v.supply_voltage) / (rv.motor_power / rv.supply_voltage)] * 4
    out["voltage"] = [v.supply_voltage / rv.supply_voltage] * 4
    for k in ("motor_angle", "wheel_angle", "speed", "yaw_rate"):
        out[k] = [1.0] * 4
    return out


def _sig(x: float) -> float:
    return float(f"{x:.4g}")


def default_catalogue(params: Any, reference: Any = None) -> Catalogue:
    """Every fault of the fault signature matrix (:func:`bgfdi_cli.isolation.build_fsm`) at the
    magnitudes of :data:`REFERENCE_MAGNITUDES`, scaled to the vehicle of ``params``
    (:func:`scale_factors`, 4 significant digits), at :data:`DEFAULT_ONSET_FRACTIONS` of the time
    each log excites each class (the ``excitation`` onset basis).

    A fault column whose target has no reference magnitude (a target a new ARR term brought in)
    raises ValueError: the catalogue never silently leaves a column out.
    """
    from bgfdi_cli import WHEELS
    from bgfdi_cli.config import load_config
    from bgfdi_cli.isolation import build_fsm, split_fault

    reference = reference if reference is not None else load_config()
    factors = scale_factors(params, reference)
    classes: list[FaultClass] = []
    for name in build_fsm().faults:
        target, wheel = split_fault(name)
        ref = REFERENCE_MAGNITUDES.get(target)
        if ref is None:
            raise ValueError(f"no default magnitude for the fault target {target!r} (fault {name})")
        k = factors[target][WHEELS.index(wheel) if wheel is not None else 0]
        docs: list[dict[str, Any]] = []
        if target in PARAMETER_TARGETS or target in FORCE_TARGETS:
            docs.append({"profile": "step", "value": _sig(ref["value"] * k)})
        elif target in SENSOR_TARGETS:
            for kind in DEFAULT_KINDS:
                if kind == "bias":
                    docs.append({"kind": "bias", "profile": "step", "value": _sig(ref["bias"] * k)})
                elif kind == "gain":
                    docs.append({"kind": "gain", "profile": "step", "gain": ref["gain"]})
                elif kind == "stuck":
                    docs.append({"kind": "stuck", "profile": "step"})
                else:
                    rate, cap = ref["drift"]
                    docs.append({"kind": "drift", "profile": "ramp", "rate": _sig(rate * k), "max": _sig(cap * k)})
        else:  # pragma: no cover - every FSM target is a parameter, a force or a sensor
            raise ValueError(f"fault target {target!r} is neither a parameter nor a sensor")
        for doc in docs:
            doc = {"target": target, **({"wheel": wheel} if wheel is not None else {}), "start": 0.0, **doc}
            fault = parse_fault(doc, "fault", "<default catalogue>")
            key = amplitude_key(doc)
            mag = None if key is None else float(doc[key])
            classes.append(FaultClass(class_name(fault), name, fault, key, (mag,), None, str(ref["why"])))
    return Catalogue("default", tuple(classes), None, DEFAULT_ONSET_FRACTIONS, "default", "excitation")


# ----------------------------------------------------------------------------------------------
# one's own: TOML

_CLASS_KEYS = ("name", "magnitudes", "onsets")
_TOP_KEYS = ("name", "description", "fault", "onsets", "onset_fractions", "onset_basis")


def _numbers(v: Any, where: str, path: str, *, positive: bool = False) -> tuple[float, ...]:
    if not isinstance(v, list | tuple) or not v:
        raise ScenarioError(f"{where}: must be a non-empty list of numbers, got {v!r}", path)
    out = []
    for i, x in enumerate(v):
        if not isinstance(x, int | float) or isinstance(x, bool) or not math.isfinite(x):
            raise ScenarioError(f"{where}[{i}]: must be a finite number, got {x!r}", path)
        if positive and x < 0:
            raise ScenarioError(f"{where}[{i}]: must be ≥ 0, got {x!r}", path)
        out.append(float(x))
    return tuple(out)


def parse_catalogue(doc: Mapping[str, Any], path: str = "<catalogue>") -> Catalogue:
    """A catalogue document: the scenario file's syntax (``[[fault]]`` tables) without ``start``,
    plus ``magnitudes = [...]`` (the values of the fault's amplitude field, :func:`amplitude_key`)
    and ``onsets = [...]`` [s] per fault, ``onsets`` or ``onset_fractions`` at the top. Errors name
    the file and the field (:class:`ScenarioError`)."""
    unknown = sorted(set(doc) - set(_TOP_KEYS))
    if unknown:
        raise ScenarioError(f"{unknown[0]}: unknown key", path)
    if "onsets" in doc and "onset_fractions" in doc:
        raise ScenarioError("onsets: give either onsets [s] or onset_fractions, not both", path)
    onsets = _numbers(doc["onsets"], "onsets", path, positive=True) if "onsets" in doc else None
    fractions = DEFAULT_ONSET_FRACTIONS
    if "onset_fractions" in doc:
        fractions = _numbers(doc["onset_fractions"], "onset_fractions", path, positive=True)
        if any(f >= 1 for f in fractions):
            raise ScenarioError("onset_fractions: each must be in [0, 1)", path)
    basis = doc.get("onset_basis", "time")
    if basis not in ONSET_BASES:
        raise ScenarioError(f"onset_basis: must be one of {', '.join(ONSET_BASES)}, got {basis!r}", path)
    if basis != "time" and onsets is not None:
        raise ScenarioError("onset_basis: applies to onset_fractions, not to onsets [s]", path)
    raw = doc.get("fault", [])
    if not isinstance(raw, list | tuple) or not raw:
        raise ScenarioError("fault: needs at least one [[fault]] table", path)
    classes: list[FaultClass] = []
    for i, sec in enumerate(raw, start=1):
        where = f"fault[{i}]"
        if not isinstance(sec, Mapping):
            raise ScenarioError(f"{where}: must be a table", path)
        if "start" in sec:
            raise ScenarioError(f"{where}.start: set by onsets, not per fault", path)
        fields = {k: v for k, v in sec.items() if k not in _CLASS_KEYS}
        key = amplitude_key(fields)
        if fields.get("kind") == "dropout":
            raise ScenarioError(f"{where}.kind: dropout is not evaluated (its NaN samples need the "
                                "file round trip); inject it with bgfdi inject and use --truth", path)
        if "magnitudes" in sec:
            if key is None:
                raise ScenarioError(f"{where}.magnitudes: a {fields.get('kind')} fault has no magnitude", path)
            if key in fields:
                raise ScenarioError(f"{where}.{key}: give magnitudes or {key}, not both", path)
            mags: tuple[float | None, ...] = _numbers(sec["magnitudes"], f"{where}.magnitudes", path)
        elif key is None:
            mags = (None,)
        elif key in fields:
            mags = (fields[key],)
        else:
            raise ScenarioError(f"{where}: needs {key} or magnitudes", path)
        cls_onsets = _numbers(sec["onsets"], f"{where}.onsets", path, positive=True) if "onsets" in sec else None
        for m in mags:  # each magnitude must make a valid fault
            probe = {**fields, "start": 0.0, **({key: m} if key is not None else {})}
            fault = parse_fault(probe, where, path)
        probe = {**fields, "start": 0.0, **({key: mags[0]} if key is not None else {})}
        template = parse_fault(probe, where, path)
        name = sec.get("name", class_name(fault))
        if not isinstance(name, str) or not name or any(ch.isspace() or ch == "." for ch in name):
            raise ScenarioError(f"{where}.name: must be a non-empty name without spaces or dots, got {name!r}", path)
        if any(c.name == name for c in classes):
            raise ScenarioError(f"{where}.name: {name!r} is given twice (name the classes apart)", path)
        classes.append(FaultClass(name, template.name, template, key, mags, cls_onsets))
    cname = doc.get("name", Path(path).stem if not path.startswith("<") else "catalogue")
    if not isinstance(cname, str) or not cname:
        raise ScenarioError(f"name: must be a non-empty string, got {cname!r}", path)
    return Catalogue(cname, tuple(classes), onsets, fractions, path, basis)


def load_catalogue(path: str | Path) -> Catalogue:
    """Read and validate a catalogue TOML file (:func:`parse_catalogue`)."""
    from bgfdi_cli._files import read_toml

    return parse_catalogue(read_toml(path, ScenarioError), str(Path(path)))


def with_magnitudes(cls: FaultClass, magnitudes: Sequence[float]) -> FaultClass:
    """``cls`` tried at other magnitudes (the sweep's probes)."""
    return replace(cls, magnitudes=tuple(float(m) for m in magnitudes))

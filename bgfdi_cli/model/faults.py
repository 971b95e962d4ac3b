"""How a fault of magnitude m enters the ARRs, derived from their term lists (:mod:`.arrs`).

Each column of the fault signature matrix is one *fault target*: a chain parameter or the rolling
radius ρ of a wheel (an additive change Δθ = m), an external force ``Fx`` on a wheel (m [N] added
to the tire force), or a measured signal (a sensor bias: the logged signal reads ``true + m``).
The data satisfy the true model, so the nominal residual of a faulty chain is

    parameter θ (sign·θ·x in r):   r = −Σ sign·Δθ·x            over the terms with θ
    sensor s biased by b:           r = Σ sign·c·dᵏb/dtᵏ         over the terms reading s
                                    (the twist Δθ = θe − N·θs reads θe with +1, θs with −N)
    external force m:               r = −sign·ρ·m                (the tire term −ρ·Fx)
    ρ, θ̇s (wheel_angle), vw (speed, yaw_rate) in the tire term: r moves by −Δ[ρ·Fx(ρ, θ̇s, vw)],
                                    nonlinear (the slip and the lever arm)

so a ΔR adds ΔR·i to r1; a current bias b enters r1 as −R·b − L·ḃ and r2 as ke·b; an encoder
bias enters through the twist (and its derivatives at the onset only).

:func:`effect` gives that description per target (:class:`FaultEffect`, with the printed
equations :func:`effect_equations`); :func:`corrected` applies the *hypothesis* "target is off by
m" to the nominal parameters and the measured signals — θ + m, or the signal − m — so that the
residual engine, re-evaluated on the corrected inputs, gives the residual the fault would leave
(``r(m)``, zero-mean when the hypothesis is right): the signatures are computed by the model's
own evaluation, never typed a second time. This module imports nothing of bgfdi but the model.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from bgfdi_cli.model.arrs import (
    ARRS,
    DERIVED,
    VEHICLE_SENSORS,
    WHEEL_SENSORS,
    Term,
    TireTerm,
    affected,
    symbol,
    vehicle_targets,
    wheel_targets,
)
from bgfdi_cli.model.chain import PARAM_MEANING, PARAM_UNITS, physical_problem

#: Unit of a sensor bias (the signal's unit, docs/design.md §1).
SIGNAL_UNITS = MappingProxyType({
    "voltage": "V", "current": "A", "motor_angle": "rad", "wheel_angle": "rad", "speed": "m/s",
    "yaw_rate": "rad/s",
})

#: What each sensor is, in words (for "rear-left current sensor: bias +3.0 A").
SENSOR_MEANING = MappingProxyType({
    "voltage": "voltage sensor", "current": "current sensor", "motor_angle": "motor encoder",
    "wheel_angle": "wheel encoder", "speed": "vehicle speed sensor", "yaw_rate": "yaw-rate sensor",
})

#: A probe step per sensor target, to linearise the residual's response (its unit): small against
#: the faults bgfdi detects, large against the float noise of the residuals.
_SENSOR_PROBE = MappingProxyType({
    "voltage": 0.1, "current": 0.1, "motor_angle": 1e-3, "wheel_angle": 1e-4, "speed": 1e-2,
    "yaw_rate": 1e-2,
})
#: The probe of a parameter, relative to its nominal value; of ``Fx`` [N].
_PARAM_PROBE_REL = 0.01
_FORCE_PROBE = 10.0


@dataclass(frozen=True)
class Entry:
    """How a fault target enters one ARR: the residual, the terms it changes, and the change of r
    as a printed expression of the magnitude (``"ΔR·i"``, ``"−R·b − L·ḃ"``)."""

    residual: str
    terms: tuple[int, ...]
    expression: str


@dataclass(frozen=True)
class FaultEffect:
    """One fault target's way into the ARRs.

    target : ``"R"``, ``"rho"``, ``"Fx"``, ``"current"``, ``"speed"`` …
    kind : ``"parameter"`` (additive Δθ, SI unit of θ), ``"force"`` (an external force [N]) or
        ``"sensor"`` (a bias, the signal's unit)
    vehicle : a vehicle-level signal (moves the ARR on every wheel)
    unit, meaning : of the magnitude; what the target is, in words
    entries : one :class:`Entry` per ARR the target enters, in ARR order (its FSM column)
    linear : the residual change is exactly linear in m (False when it enters the tire term)
    probe : a step of m to linearise the residual's response with (unit of m)
    """

    target: str
    kind: str
    vehicle: bool
    unit: str
    meaning: str
    entries: tuple[Entry, ...]
    linear: bool
    probe: float

    @property
    def residuals(self) -> tuple[str, ...]:
        """The ARRs the target enters (``("r1", "r2")``): its structural signature."""
        return tuple(e.residual for e in self.entries)


def _sign(s: int, first: bool) -> str:
    return ("" if s > 0 else "−") if first else (" + " if s > 0 else " − ")


def _param_entry(k: int, target: str) -> Entry | None:
    a = ARRS[k]
    idx, parts = [], []
    for j, t in enumerate(a.terms):
        if isinstance(t, Term) and t.param == target:
            idx.append(j)
            gear = "N·" if t.geared else ""
            parts.append(_sign(-t.sign, not parts) + f"{gear}Δ{target}·{symbol(t.signal, t.order)}")
        elif isinstance(t, TireTerm) and target in t.params:
            idx.append(j)
            parts.append(_sign(-t.sign, not parts) + ("ρ·ΔFx" if target == "Fx" else "Δ[ρ·Fx(ρ, θ̇s, vw)]"))
    return Entry(a.name, tuple(idx), "".join(parts)) if idx else None


_DOTS = {0: "b", 1: "ḃ", 2: "b̈"}


def _sensor_entry(k: int, target: str) -> Entry | None:
    a = ARRS[k]
    idx, parts = [], []
    for j, t in enumerate(a.terms):
        if isinstance(t, TireTerm):
            if target in t.sources:
                idx.append(j)
                parts.append(_sign(t.sign, not parts) + "Δ[ρ·Fx(ρ, θ̇s, vw)]")
            continue
        if target not in t.sources:
            continue
        idx.append(j)
        coef = "" if t.param is None else ("N·" if t.geared else "") + t.param + "·"
        sign = t.sign
        if t.signal in DERIVED and target == "wheel_angle":  # Δθ = θe − N·θs
            sign, coef = -sign, ("N²·" + coef[2:]) if coef.startswith("N·") else "N·" + coef
        parts.append(_sign(sign, not parts) + coef + _DOTS[t.order])
    return Entry(a.name, tuple(idx), "".join(parts)) if idx else None


def _make(target: str) -> FaultEffect:
    sensor = target in WHEEL_SENSORS or target in VEHICLE_SENSORS
    make = _sensor_entry if sensor else _param_entry
    entries = tuple(e for k in range(len(ARRS)) if (e := make(k, target)) is not None)
    assert tuple(e.residual for e in entries) == affected(target)  # the FSM column, by construction
    tire_ids = {j for e in entries for j in e.terms if isinstance(ARRS[int(e.residual[1:]) - 1].terms[j], TireTerm)}
    if sensor:
        kind, unit, meaning, probe = "sensor", SIGNAL_UNITS[target], SENSOR_MEANING[target], _SENSOR_PROBE[target]
    elif target == "Fx":
        kind, unit, meaning, probe = "force", PARAM_UNITS[target], PARAM_MEANING[target], _FORCE_PROBE
    else:
        kind, unit, meaning, probe = "parameter", PARAM_UNITS[target], PARAM_MEANING[target], _PARAM_PROBE_REL
    # the external force enters the tire term additively (ρn·m): linear; ρ, θ̇s, vw enter the slip
    linear = not tire_ids or target == "Fx"
    if target == "wheel_angle":  # a bias leaves θ̇s unchanged: the tire term sees it at the onset only
        linear = True
    return FaultEffect(target, kind, target in VEHICLE_SENSORS, unit, meaning, entries, linear, probe)


#: Every fault target of the FSM → its effect, in FSM order (wheel targets, then vehicle ones).
EFFECTS: Mapping[str, FaultEffect] = MappingProxyType(
    {t: _make(t) for t in (*wheel_targets(), *vehicle_targets())})


def effect(target: str) -> FaultEffect:
    """The :class:`FaultEffect` of a fault target (``"R"``, ``"current"``, ``"speed"``)."""
    try:
        return EFFECTS[target]
    except KeyError:
        raise ValueError(f"unknown fault target {target!r}") from None


def effect_equations(target: str) -> tuple[str, ...]:
    """``("r1 += ΔR·i",)``; ``("r1 += −L·ḃ − R·b", "r2 += ke·b")`` for a current bias b."""
    return tuple(f"{e.residual} += {e.expression}" for e in effect(target).entries)


def probe(target: str, theta: Mapping[str, float]) -> float:
    """The step of m to linearise with: 1 % of a parameter's nominal value (``rho`` in ``theta``
    too), 10 N of a force, a small bias of a sensor."""
    e = effect(target)
    if e.kind == "parameter":
        return _PARAM_PROBE_REL * abs(float(theta[target]))
    return e.probe


def corrected_parameter(theta: Mapping[str, float], target: str, m: float) -> dict[str, float]:
    """The nominal values under the hypothesis "parameter ``target`` is off by m": θ + m.

    ``theta`` holds the wheel's chain parameters and ``rho``; ValueError when θ + m is not
    physical (:func:`physical_problem`)."""
    if effect(target).kind != "parameter":
        raise ValueError(f"{target} is not a parameter")
    out = dict(theta)
    out[target] = float(theta[target]) + float(m)
    why = physical_problem(target, out[target])
    if why is not None:
        raise ValueError(f"{target} = {out[target]:g} {why}")
    return out


def corrected_signal(x: np.ndarray, target: str, m: float) -> np.ndarray:
    """A measured signal under the hypothesis "sensor ``target`` reads m too much": x − m."""
    if effect(target).kind != "sensor":
        raise ValueError(f"{target} is not a sensor")
    return np.asarray(x, dtype=float) - float(m)


def force_change(rho: float, m: float) -> dict[str, float]:
    """The change of each residual under the hypothesis "an external force m [N] acts on the
    wheel": its tire term ``sign·ρ·Fx`` becomes ``sign·ρn·(Fx + m)`` (residual → change)."""
    out: dict[str, float] = {}
    for a in ARRS:
        if a.tire is not None and "Fx" in a.tire.params:
            out[a.name] = float(a.tire.sign) * float(rho) * float(m)
    return out


#: Where to search the magnitude of a fault entering the tire term (nonlinear, with more than
#: one local minimum: a radius near 0 removes the tire torque): ρ within −25 % … +10 % of ρn
#: (a flat tire keeps its rim), a speed bias within ±0.5 m/s, a yaw-rate bias within ±0.5 rad/s.
_SEARCH = MappingProxyType({"rho": (-0.25, 0.10), "speed": (-0.5, 0.5), "yaw_rate": (-0.5, 0.5)})


def search_range(target: str, theta: Mapping[str, float]) -> tuple[float, float] | None:
    """The range of m to scan for a nonlinear entry (None for a linear one, fitted exactly)."""
    if effect(target).linear:
        return None
    lo, hi = _SEARCH[target]
    scale = abs(float(theta[target])) if effect(target).kind == "parameter" else 1.0
    return lo * scale, hi * scale


def magnitude_bounds(target: str, theta: Mapping[str, float]) -> tuple[float, float]:
    """The magnitudes m that keep a parameter physical, (lower, upper): θ + m must stay > 0 (or
    ≥ 0 for a friction); ±inf for a force or a sensor."""
    if effect(target).kind != "parameter":
        return -np.inf, np.inf
    return -float(theta[target]), np.inf


__all__ = [
    "EFFECTS",
    "SENSOR_MEANING",
    "SIGNAL_UNITS",
    "Entry",
    "FaultEffect",
    "corrected_parameter",
    "corrected_signal",
    "effect",
    "effect_equations",
    "force_change",
    "magnitude_bounds",
    "probe",
    "search_range",
]

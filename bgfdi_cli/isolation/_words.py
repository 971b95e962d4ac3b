"""A fault estimate in words: ``"rear-left tire: rolling radius −1.9 cm (−2.3…−1.5) from 50.0 s"``."""

from __future__ import annotations

import math

from bgfdi_cli.isolation._names import split_fault
from bgfdi_cli.model import faults as fault_model

#: A wheel in words.
WHEEL_WORDS = {"fl": "front-left", "fr": "front-right", "rl": "rear-left", "rr": "rear-right"}

#: The part a fault target belongs to.
_PART = {"L": "motor", "R": "motor", "ke": "motor", "Je": "motor", "fe": "motor", "K": "shaft",
         "Js": "wheel", "fs": "wheel", "rho": "tire", "Fx": "wheel"}

#: Units shown scaled (SI unit → (shown unit, factor)).
_SHOWN = {"m": ("cm", 100.0)}


def _num(x: float) -> str:
    """2 significant digits, a real minus sign, no exponent for everyday sizes."""
    if not math.isfinite(x):
        return "?"
    if x == 0:
        return "0"
    digits = max(0, 1 - int(math.floor(math.log10(abs(x)))))
    s = f"{x:.{digits}f}" if abs(x) >= 1e-3 else f"{x:.1e}"
    return s.replace("-", "−")


def describe(fault: str, magnitude: float, low: float, high: float, onset_s: float | None = None) -> str:
    """One estimate in words, for people: where, what, how much, the interval, since when.

    ``magnitude``, ``low``, ``high`` in SI (the target's unit); a sensor fault is a bias."""
    target, wheel = split_fault(fault)
    eff = fault_model.effect(target)
    where = WHEEL_WORDS.get(wheel or "", "vehicle")
    if eff.kind == "sensor":
        head, what = f"{where} {eff.meaning}" if wheel else eff.meaning, "bias"
    else:
        head, what = f"{where} {_PART.get(target, 'chain')}", eff.meaning.split(" (")[0]
    unit, k = _SHOWN.get(eff.unit, (eff.unit, 1.0))
    sign = "+" if magnitude > 0 else ""
    size = f"{sign}{_num(k * magnitude)} {unit}"
    interval = f" ({_num(k * low)}…{_num(k * high)})" if math.isfinite(low) and math.isfinite(high) else ""
    since = f" from {onset_s:.1f} s" if onset_s is not None else ""
    return f"{head}: {what} {size}{interval}{since}"


def estimate_lines(alarms: object, diagnoses: object = ()) -> list[str]:
    """The estimates of a diagnosis in words, one line per distinct first candidate (in alarm
    order), then each several-fault diagnosis: ``"several faults: … and … (explain 97 %)"``.

    alarms : the episodes (with ``candidates``, ``magnitude``, ``magnitude_low``,
    ``magnitude_high``, ``onset_s``); diagnoses : the several-fault diagnoses (``faults``,
    ``magnitudes``, ``explained``, ``onset_s``)."""
    out: list[str] = []
    seen: set[str] = set()
    for a in alarms:  # type: ignore[attr-defined]
        if not a.candidates or a.magnitude is None or a.candidates[0] in seen:
            continue
        seen.add(a.candidates[0])
        out.append(describe(a.candidates[0], a.magnitude, a.magnitude_low, a.magnitude_high, a.onset_s)
                   + f" (explains {100 * (a.explained or 0.0):.0f} %)")
    for d in list(diagnoses)[:3]:  # type: ignore[call-overload]
        parts = [describe(f, m, math.nan, math.nan) for f, m in zip(d.faults, d.magnitudes, strict=True)]
        out.append(f"several faults from {d.onset_s:.1f} s: " + " and ".join(parts)
                   + f" (explain {100 * d.explained:.0f} %)")
    return out

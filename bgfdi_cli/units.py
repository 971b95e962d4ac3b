"""Units of logged signals converted to the canonical SI units with pint (docs/design.md §1.9).

One :class:`pint.UnitRegistry` per process, built on first use (~0.2 s); each (unit, signal)
conversion is reduced once to an affine map ``SI = a + b·raw`` and applied to whole arrays, so no
Python runs per sample. pint counts the radian as dimensionless: ``deg`` → ``rad`` converts,
and so would ``count`` or ``percent``, which are refused for an angle (only a unit with an angle in
it, or a bare number, is taken); ``mA`` for an angle is an error.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

#: canonical SI unit per signal stem (wheel suffix removed)
SI_UNITS: dict[str, str] = {
    "time": "s", "voltage": "V", "current": "A", "motor_angle": "rad", "wheel_angle": "rad",
    "speed": "m/s", "yaw_rate": "rad/s", "x": "m", "y": "m", "heading": "rad",
}

#: unit spellings of loggers that pint does not know, and what they mean
_ALIASES: dict[str, str] = {"°": "degree", "deg/s": "degree/second", "°/s": "degree/second",
                            "kph": "km/h", "": "dimensionless", "-": "dimensionless"}


def si_unit(signal: str) -> str:
    """The canonical SI unit of a canonical signal (``current_rl`` → ``A``)."""
    stem = signal
    for w in ("_fl", "_fr", "_rl", "_rr"):
        if signal.endswith(w):
            stem = signal[: -len(w)]
    return SI_UNITS[stem]


@lru_cache(maxsize=1)
def _registry():  # noqa: ANN202 - pint's registry type
    import pint

    return pint.UnitRegistry(cache_folder=None)


@lru_cache(maxsize=512)
def affine(unit: str, signal: str) -> tuple[float, float]:
    """(a, b) with ``SI = a + b·raw`` for values logged in ``unit`` of canonical ``signal``.

    Raises
    ------
    ValueError
        An unknown unit, or one of another dimension than the signal's SI unit (both named).
    """
    import pint

    ureg = _registry()
    target = si_unit(signal)
    name = _ALIASES.get(unit.strip(), unit.strip())
    try:
        q = ureg.Quantity(np.array([0.0, 1.0]), name)
        v = q.to(target).magnitude
    except pint.DimensionalityError:
        raise ValueError(f"unit {unit!r} cannot be converted to {target} (the unit of {signal}): "
                         "another dimension") from None
    except (pint.UndefinedUnitError, pint.errors.DefinitionSyntaxError, AttributeError, TypeError,
            ValueError, SyntaxError, KeyError) as exc:
        raise ValueError(f"unknown unit {unit!r} ({exc})") from None
    if name not in _BARE and _angle_power(ureg, name) != _angle_power(ureg, target):
        hint = ("; encoder counts need unit = \"rad\" and scale = 2π / (counts per revolution) in the map"
                if "count" in name else "")
        raise ValueError(f"unit {unit!r} is not an angle unit like {target} (the unit of {signal}); pint "
                         f"would take it as a bare number{hint}")
    return float(v[0]), float(v[1] - v[0])


#: unit spellings of a bare number: taken in the signal's SI unit
_BARE = frozenset({"dimensionless"})


def _angle_power(ureg, name: str) -> int:  # noqa: ANN001 - pint's registry type
    """The power of the radian in ``name``'s root units (``deg/s`` → 1, ``count`` → 0)."""
    return int(ureg.get_root_units(name)[1]._units.get("radian", 0))


def check_unit(unit: str, signal: str) -> None:
    """Raise ``ValueError`` (naming the unit) unless ``unit`` converts to ``signal``'s SI unit."""
    affine(unit, signal)


def to_si(values: np.ndarray, signal: str, unit: str | None = None, scale: float = 1.0,
          offset: float = 0.0) -> np.ndarray:
    """``values`` (n,) in ``unit`` → canonical SI: unit conversion, then ``·scale + offset``.

    Works in place on a writable float64 array (the CSV reader's column views stay views of one
    block); returns the result.
    """
    a, b = affine(unit, signal) if unit is not None else (0.0, 1.0)
    gain, shift = b * scale, a * scale + offset
    if gain == 1.0 and shift == 0.0:
        return values
    out = values if (isinstance(values, np.ndarray) and values.dtype == np.float64
                     and values.flags.writeable) else np.array(values, dtype=np.float64)
    if gain != 1.0:
        np.multiply(out, gain, out=out)
    if shift != 0.0:
        np.add(out, shift, out=out)
    return out

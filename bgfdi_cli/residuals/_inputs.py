"""The engine's filter plan: which filter each ARR's terms go through, and one wheel's filtered inputs.

Every term of one residual goes through the same filter (one lag for all its terms), and the
filters are (see the engine's docstring for why):

    r1 : E = the differentiator at R1_SCALE·σ           Eₖ·x
    r2 : F = the differentiator at σ                     Fₖ·x
    r3 : G = F∘F on the linear terms                     Gₖ·x = Fₖ·(F₀·x)
         F₀ of the tire torque, computed from F₁·θs     (:mod:`._tire`)

:class:`WheelInputs` maps each ``(signal, order)`` of a model term to its filtered array at the
level of the ARR, computing every order a signal needs in one call of the differentiator, keeping
the F₀ outputs that a later G needs, and dropping each raw or filtered signal after its last use
(memory stays at a few arrays of one wheel).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping

import numpy as np

from bgfdi_cli import model
from bgfdi_cli.residuals._differentiators import Differentiator

#: Time scale of ARR1's filter relative to the base σ (see the engine's docstring).
R1_SCALE = 4.0

#: Filter level of each ARR's linear terms: "E", "F" or "G" (module docstring).
LEVELS: Mapping[str, str] = {"r1": "E", "r2": "F", "r3": "G"}


class Origins:
    """The value each filtered signal's FIR subtracts first, by name (see
    :func:`bgfdi_cli.filters.smooth_derivatives`): recorded from the first block of a log (which
    starts at the log's first sample, so the value is the whole log's x[0]) and reused for every
    later block, whose filtered rows are then the whole log's bit for bit away from its ends.
    Called as ``origins(key, row) -> float``; thread-safe for distinct keys."""

    def __init__(self) -> None:
        self._values: dict[Hashable, float] = {}

    def __call__(self, key: Hashable, row: np.ndarray) -> float:
        v = self._values.get(key)
        if v is None:
            v = self._values[key] = float(row[0])
        return v

    def __len__(self) -> int:
        return len(self._values)


#: ``origin(key, row)`` of one wheel's signals, or None (each row's own first sample)
OriginOf = Callable[[Hashable, np.ndarray], float] | None


def _uses(arr: model.ARR) -> set[tuple[str, str]]:
    """(level, signal) pairs an ARR reads: its linear terms at its level, and the tire term's
    wheel speed F₁·θs."""
    level = LEVELS[arr.name]
    out = {(level, t.signal) for t in arr.linear}
    if arr.tire is not None:
        out.add(("F", "wheel_angle"))
    return out


def _needs_raw(uses: set[tuple[str, str]], cached_f0: set[str]) -> set[str]:
    """Signals whose raw samples these uses need (a G input needs them only until F₀ is kept)."""
    return {s for lv, s in uses if lv != "G" or s not in cached_f0}


class WheelInputs:
    """One wheel's signals and their filtered derivatives, in ARR order.

    raw : the measured signals of the wheel, each shape (n,), contiguous, non-finite samples
    filled; E, F : the two differentiators; N : gear ratio (the twist Δθ = θe − N·θs, filtered as
    one signal so that two large unwrapped angles do not cancel after filtering).
    """

    def __init__(self, raw: dict[str, np.ndarray], E: Differentiator, F: Differentiator, N: float,
                 origin: OriginOf = None) -> None:
        self._raw = raw
        self._origin = origin
        self._filters = {"E": E, "F": F}
        self._N = N
        self._f0: dict[str, np.ndarray] = {}  # F₀·x kept for a later G

    def _signal(self, name: str) -> np.ndarray:
        if name == "twist":
            if "twist" not in self._raw:
                self._raw["twist"] = self._raw["motor_angle"] - self._N * self._raw["wheel_angle"]  # Δθ [rad]
            return self._raw["twist"]
        return self._raw[name]

    def origin(self, name: str, row: np.ndarray) -> float | None:
        """The origin of another filtered row of this wheel (None: the row's own first sample)."""
        return None if self._origin is None else self._origin(("tire", name), row)

    def _apply(self, level: str, key: tuple[str, str], x: np.ndarray, orders: tuple[int, ...]) -> tuple:
        o = self._origin
        return self._filters[level].apply(x, orders, origin=None if o is None else o(key, x))

    def filtered(self, level: str, signal: str, orders: tuple[int, ...]) -> dict[int, np.ndarray]:
        """``{k: level_k·signal}`` for k in ``orders``, every order of one level in one call."""
        if level == "G":
            f0 = self._f0.get(signal)
            if f0 is None:
                x = self._signal(signal)
                (f0,) = self._apply("F", ("F", signal), x, (0,))
                self._f0[signal] = f0
            return dict(zip(orders, self._apply("F", ("G", signal), f0, orders), strict=True))
        x = self._signal(signal)
        out = dict(zip(orders, self._apply(level, (level, signal), x, orders), strict=True))
        if level == "F" and 0 in orders:
            self._f0[signal] = out[0]
        return out

    def inputs(self, arr: model.ARR) -> tuple[np.ndarray, ...]:
        """The filtered input of each linear term of ``arr``, in term order."""
        level = LEVELS[arr.name]
        wanted: dict[str, list[int]] = {}
        for t in arr.linear:
            wanted.setdefault(t.signal, [])
            if t.order not in wanted[t.signal]:
                wanted[t.signal].append(t.order)
        got = {s: self.filtered(level, s, tuple(sorted(o))) for s, o in wanted.items()}
        return tuple(got[t.signal][t.order] for t in arr.linear)

    def release(self, later: tuple[model.ARR, ...]) -> None:
        """Drop what none of the ``later`` ARRs reads."""
        uses: set[tuple[str, str]] = set().union(*(_uses(a) for a in later)) if later else set()
        g_signals = {s for lv, s in uses if lv == "G"}
        for s in [s for s in self._f0 if s not in g_signals]:
            del self._f0[s]
        keep = _needs_raw(uses, set(self._f0))
        keep |= {src for s in keep for src in model.DERIVED.get(s, ()) if s not in self._raw}
        for s in [s for s in self._raw if s not in keep]:
            del self._raw[s]


def supports(E: Differentiator, F: Differentiator) -> tuple[int, ...]:
    """Filter support of each ARR [samples], in model order: E's, F's, twice F's for G = F∘F."""
    level = {"E": E.support, "F": F.support, "G": 2 * F.support}
    return tuple(level[LEVELS[a.name]] for a in model.ARRS)


def time_scales(E: Differentiator, F: Differentiator) -> tuple[float, ...]:
    """σ of each ARR's filter [s], in model order (G = F∘F: F's, applied twice)."""
    level = {"E": E.filter_s, "F": F.filter_s, "G": F.filter_s}
    return tuple(level[LEVELS[a.name]] for a in model.ARRS)

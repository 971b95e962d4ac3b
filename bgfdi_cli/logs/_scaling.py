"""The signal map's units and scaling applied to a reader's raw sources (docs/design.md §1.9)."""

from __future__ import annotations

from collections.abc import Mapping

from bgfdi_cli.config import Scaling
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._assemble import RawLog
from bgfdi_cli.units import si_unit, to_si


def describe(signal: str, unit: str | None, sc: Scaling | None) -> str:
    """``current_fl (mA → A, ·-1)``: what was done to one signal, for the notes."""
    parts = []
    if unit is not None:
        parts.append(f"{unit} → {si_unit(signal)}")
    if sc is not None and sc.scale != 1.0:
        parts.append(f"·{sc.scale:g}")
    if sc is not None and sc.offset != 0.0:
        parts.append(f"{sc.offset:+g} {si_unit(signal)}")
    return f"{signal} ({', '.join(parts)})"


def apply_scaling(raw: RawLog, scaling: Mapping[str, Scaling]) -> None:
    """Convert every mapped signal with a unit or scaling to SI, in place (the CSV reader's
    column-major blocks stay blocks), and note what was done."""
    done = []
    for src in raw.sources:
        for sig, v in list(src.signals.items()):
            sc = scaling.get(sig)
            if sc is None:
                continue
            try:
                src.signals[sig] = to_si(v, sig, sc.unit, sc.scale, sc.offset)
            except ValueError as exc:  # the map was checked on loading; a unit pint cannot parse now
                raise LogError(f"{sig}: {exc}", raw.path) from None
            done.append(describe(sig, sc.unit, sc))
    if done:
        raw.notes.append("converted to SI as the signal map says: " + ", ".join(sorted(set(done))))

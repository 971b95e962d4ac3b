"""JSON text of the outputs and the provenance block every output file carries.

Nothing time-dependent is written: sorted keys, non-finite floats as null, non-ASCII kept.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

import numpy as np

from bgfdi_cli import __version__

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import Diagnosis
    from bgfdi_cli.params import ParameterSet


def jsonable(x: Any) -> Any:
    """``x`` as JSON data: tuples as lists, non-finite floats as None, numpy scalars as Python
    ones, anything else as its ``str``."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, float):
        return x if np.isfinite(x) else None
    if isinstance(x, int | str | bool) or x is None:
        return x
    if isinstance(x, np.generic):
        return jsonable(x.item())
    return str(x)


def json_text(obj: Any, **kw: Any) -> str:
    """JSON text, keys sorted, non-ASCII kept as is; a lone surrogate (a file name that is not
    UTF-8, as Python decodes it) written as its ``\\udcXX`` escape, so the text is valid UTF-8
    and JSON."""
    text = json.dumps(obj, sort_keys=True, ensure_ascii=False, **kw)
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def parameters_origin(ps: ParameterSet) -> dict[str, Any]:
    """Where the parameters of a diagnosis come from: ``source`` "file" (``path``, ``sha256``),
    "identified" (in memory) or "reference" — the configuration's nominal values, which a vehicle
    that differs from them can read healthy with, so a ``note`` says so."""
    o = dict(ps.origin) or {"source": "unknown"}
    if o["source"] == "reference":
        o["note"] = (f"no parameter file: the nominal values of configuration {o.get('configuration')} "
                     "are used; identify the vehicle (bgfdi identify) and pass -p")
    return o


def provenance(d: Diagnosis) -> dict[str, Any]:
    """Log, parameters, settings and tool of a diagnosis, as JSON-able data.

    ``settings`` holds the differentiator and its time scale as used (``filter_s`` chosen from
    the sample rate when the settings left it open).
    """
    p = d.log.provenance
    return jsonable({
        "log": {"path": p.path, "sha256": p.sha256, "format": p.format, "n_samples": d.log.n,
                "duration_s": round(d.log.duration, 6), "rate_hz": round(1.0 / d.log.dt, 6),
                "notes": list(p.notes), "warnings": list(p.warnings),
                **({"start_utc": p.utc(0.0)} if p.epoch else {})},
        "params": dict(d.params.meta),
        "parameters": parameters_origin(d.params),
        "settings": {"persistence_s": d.settings.persistence_s, "hold_s": d.settings.hold_s,
                     "differentiator": d.differentiator, "filter_s": d.filter_s},
        "tool": {"name": "bgfdi", "version": __version__},
    })

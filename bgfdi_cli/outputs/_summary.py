"""The summary document of a diagnosis: ``summary.json`` (docs/design.md §7).

The verdict, the alarm table, the residuals in alarm and the candidate faults (most likely
first), the minimal diagnoses of several faults when no single fault explains the alarms, what was
unavailable or masked, the provenance, and the ground truth when the log has one. Keys sorted,
two-space indent, no NaN.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from bgfdi_cli.outputs._alarms import alarm_rows, round_s, round_sig
from bgfdi_cli.outputs._provenance import json_text, jsonable, provenance

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import Diagnosis


def summary(d: Diagnosis) -> dict[str, Any]:
    """The ``summary.json`` document."""
    rows = alarm_rows(d.alarms)
    prov = provenance(d)
    return jsonable({
        "verdict": d.verdict,
        "alarms": rows,
        "first_alarm_s": min((r["start_s"] for r in rows), default=None),
        "residuals_alarmed": sorted({f"{r['residual']}_{r['wheel']}" for r in rows}),
        # most likely first: the alarms' candidates in their order, each once
        "candidates": list(dict.fromkeys(c for r in rows for c in r["candidates"].split(";") if c)),
        "diagnoses": [{"faults": list(x.faults), "magnitudes": [round_sig(m) for m in x.magnitudes],
                       "explained": round(float(x.explained), 4), "residuals": list(x.residuals),
                       "onset_s": round_s(x.onset_s)} for x in d.diagnoses],
        "unavailable": [{"residual": u.residual, "reason": u.reason} for u in d.unavailable],
        "masked": [{"residual": n, "start_s": round_s(s), "end_s": round_s(e), "reason": why}
                   for n, s, e, why in d.mask_intervals],
        "log_masked": [{"start_s": round_s(m.start_s), "end_s": round_s(m.end_s), "reason": m.reason} for m in d.log.masked],
        "log": prov["log"],
        "params": prov["params"],
        "settings": prov["settings"],
        "tool": prov["tool"],
        "ground_truth": None if d.ground_truth is None else d.ground_truth.to_json(),
    })


def write_summary(d: Diagnosis, path: Path) -> None:
    """``summary.json``: :func:`summary` as JSON text."""
    path.write_text(json_text(summary(d), indent=2, allow_nan=False) + "\n", encoding="utf-8")

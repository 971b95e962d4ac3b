"""The summary document of a diagnosis: ``summary.json`` (docs/design.md §7).

The verdict, the alarm table, the residuals in alarm and the candidate faults (most likely
first), the minimal diagnoses of several faults when no single fault explains the alarms, what was
unavailable or masked, the provenance, and the ground truth when the log has one, with the
diagnosis scored against it (``detection``: what the report's summary page says of each fault —
onset, detected, delay, wheel, isolated, rank — and the false alarms before the first onset;
null without a ground truth). Keys sorted, two-space indent, no NaN.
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
        "parameters": prov["parameters"],
        "settings": prov["settings"],
        "tool": prov["tool"],
        "ground_truth": None if d.ground_truth is None else d.ground_truth.to_json(),
        "detection": detection(d),
    })


def detection(d: Diagnosis) -> dict[str, Any] | None:
    """The diagnosis scored against its ground truth (:func:`bgfdi_cli.diagnosis.score`), None
    without one: per fault its onset, whether and when it was detected (raise time − onset),
    by which residual, on the right wheel, whether it was isolated (named among the candidates of
    an alarm at or after the onset) and its rank there; the alarms before the first onset."""
    if d.ground_truth is None:
        return None
    from bgfdi_cli.diagnosis import score

    s = score(d, d.ground_truth)
    faults = []
    for f in s.faults:
        a = f.detecting
        faults.append({
            "fault": f.fault, "onset_s": round_s(f.onset_s), "detected": f.detected, "delay_s": round_s(f.delay_s),
            "residual": None if a is None else f"{a.residual}_{a.wheel}", "right_wheel": f.right_wheel,
            "isolated": f.isolated, "isolation_delay_s": round_s(f.isolation_delay_s), "rank": f.rank,
        })
    return {"faults": faults, "false_alarms": len(s.false_alarms)}


def write_summary(d: Diagnosis, path: Path) -> None:
    """``summary.json``: :func:`summary` as JSON text."""
    path.write_text(json_text(summary(d), indent=2, allow_nan=False) + "\n", encoding="utf-8")

"""Campaign metrics, as diagnosis competitions report them (docs/design.md §9).

Over a set of faulty cases (all of them, one fault class, or one FSM column):

* ``cases`` — faulty cases; ``tdr`` — detected / cases; ``missed_rate`` = 1 − ``tdr``;
* ``delay_median_s``, ``delay_p90_s``, ``delay_max_s`` — detection delays of the detected cases
  (linear-interpolated percentiles; None when none was detected);
* ``correct_wheel_rate`` — detected on the fault's wheel / detected;
* ``fia`` — fault isolation accuracy: the fault is among the candidates / detected;
* ``mean_candidates`` — mean size of the candidate set (of the isolating alarm, else the
  detecting one) over the detected cases;
* ``ranked_first_rate`` — the fault named first among the candidates / detected;
* ``false_alarms`` — alarms before the onset, summed over the cases.

Per healthy log (and over all of them): ``false_alarms`` (every alarm of the log as it is),
``hours`` and ``false_alarms_per_hour``. The confusion table counts true fault × first candidate
of the detecting alarm (``missed`` when there is none). Rates of an empty set are None.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from bgfdi_cli.evaluation._cases import CaseResult, log_name

#: the metric names of a set of faulty cases, in metrics.json order
FAULT_METRICS: tuple[str, ...] = ("cases", "detected", "tdr", "missed_rate", "delay_median_s", "delay_p90_s",
                                  "delay_max_s", "correct_wheel_rate", "fia", "mean_candidates",
                                  "ranked_first_rate", "false_alarms")
#: the metric names of the healthy logs
HEALTHY_METRICS: tuple[str, ...] = ("false_alarms", "hours", "false_alarms_per_hour", "logs")
#: the overall-only names: FSM columns with faulty cases, those detected on the right wheel in at
#: least one case, and the others
COLUMN_METRICS: tuple[str, ...] = ("columns", "columns_detected", "columns_missed")
MISSED = "missed"
#: the confusion column of a detected case whose alarm names no candidate
NO_CANDIDATE = "none"


def _rate(num: int, den: int) -> float | None:
    return None if den == 0 else num / den


def _r(x: float | None, nd: int = 6) -> float | None:
    return None if x is None else round(float(x), nd)


def fault_metrics(rows: Iterable[CaseResult]) -> dict[str, Any]:
    """:data:`FAULT_METRICS` over faulty case rows."""
    rows = [r for r in rows if not r.healthy]
    det = [r for r in rows if r.detected]
    delays = np.array([r.delay_s for r in det], dtype=float)
    pct = (lambda q: _r(float(np.percentile(delays, q)))) if delays.size else (lambda q: None)
    return {
        "cases": len(rows),
        "detected": len(det),
        "tdr": _r(_rate(len(det), len(rows))),
        "missed_rate": _r(_rate(len(rows) - len(det), len(rows))),
        "delay_median_s": pct(50),
        "delay_p90_s": pct(90),
        "delay_max_s": _r(float(delays.max())) if delays.size else None,
        "correct_wheel_rate": _r(_rate(sum(bool(r.right_wheel) for r in det), len(det))),
        "fia": _r(_rate(sum(bool(r.isolated) for r in det), len(det))),
        "mean_candidates": _r(float(np.mean([r.n_candidates or 0 for r in det]))) if det else None,
        "ranked_first_rate": _r(_rate(sum(r.rank == 1 for r in det), len(det))),
        "false_alarms": sum(r.false_alarms for r in rows),
    }


def healthy_metrics(rows: Iterable[CaseResult]) -> dict[str, Any]:
    """:data:`HEALTHY_METRICS` over healthy case rows."""
    rows = [r for r in rows if r.healthy]
    hours = sum(r.duration_s for r in rows) / 3600.0
    fa = sum(r.false_alarms for r in rows)
    return {"false_alarms": fa, "hours": _r(hours), "false_alarms_per_hour": _r(fa / hours) if hours > 0 else None,
            "logs": len(rows)}


def confusion(rows: Iterable[CaseResult]) -> dict[str, dict[str, int]]:
    """True FSM column → first candidate of the detecting alarm (or ``missed``) → count; keys sorted."""
    out: dict[str, dict[str, int]] = {}
    for r in rows:
        if r.healthy:
            continue
        col = (r.first_candidate or NO_CANDIDATE) if r.detected else MISSED
        row = out.setdefault(r.fault, {})
        row[col] = row.get(col, 0) + 1
    return {k: dict(sorted(v.items())) for k, v in sorted(out.items())}


def campaign_metrics(rows: Sequence[CaseResult], class_order: Sequence[str]) -> dict[str, Any]:
    """The ``metrics`` block of metrics.json.

    ``overall``: the faulty-case metrics over every case, with the healthy logs' false alarms
    (``false_alarms``: alarms of the healthy logs plus pre-onset alarms of the faulty cases;
    ``false_alarms_healthy``, ``false_alarms_per_hour`` of the healthy logs; ``columns``,
    ``columns_detected``, ``columns_missed``: FSM columns with cases, detected on the right wheel
    in at least one, the others); ``classes``: per
    fault class (in catalogue order); ``faults``: per FSM column; ``logs``: per healthy log
    (by stem); ``confusion``.
    """
    faulty = [r for r in rows if not r.healthy]
    healthy = [r for r in rows if r.healthy]
    overall = fault_metrics(faulty)
    h = healthy_metrics(healthy)
    overall["false_alarms_healthy"] = h["false_alarms"]
    overall["false_alarms"] = h["false_alarms"] + overall["false_alarms"]
    overall["false_alarms_per_hour"] = h["false_alarms_per_hour"]
    overall["hours"] = h["hours"]
    overall["logs"] = h["logs"]
    cols = sorted({r.fault for r in faulty})
    hit = {r.fault for r in faulty if r.detected and r.right_wheel}
    overall["columns"] = len(cols)
    overall["columns_detected"] = len(hit)
    overall["columns_missed"] = len(cols) - len(hit)
    seen = [c for c in class_order if any(r.fault_class == c for r in faulty)]
    seen += sorted({r.fault_class for r in faulty} - set(seen))
    classes = {c: fault_metrics(r for r in faulty if r.fault_class == c) for c in seen}
    faults = {f: fault_metrics(r for r in faulty if r.fault == f) for f in cols}
    logs: dict[str, Any] = {}
    for r in healthy:
        name = log_name(r.log)
        key, k = name, 1
        while key in logs:
            k += 1
            key = f"{name}-{k}"
        logs[key] = healthy_metrics([r])
    return {"overall": overall, "classes": classes, "faults": faults, "logs": logs,
            "confusion": confusion(faulty)}

"""The alarm table of a diagnosis: ``alarms.csv`` and ``alarms.parquet`` (docs/design.md §7).

One row per alarm episode, sorted as the diagnosis sorted them (by raise time): ``wheel``,
``residual``, ``onset_s``, ``start_s``, ``end_s`` (empty/null while still active at the end of
the log), ``peak_ratio`` (max |r|/a), ``candidates`` (fault names joined by ``;``, most likely
first), and the first candidate's estimate: ``magnitude``, ``magnitude_low``, ``magnitude_high``
(SI, in ``unit``; empty/null when not estimated) and ``explained`` (the share of the alarmed
residuals' energy it explains, 0..1).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bgfdi_cli.outputs._provenance import json_text, provenance

if TYPE_CHECKING:
    import pyarrow as pa

    from bgfdi_cli.diagnosis import AlarmEpisode, Diagnosis

ALARM_COLUMNS: tuple[str, ...] = ("wheel", "residual", "onset_s", "start_s", "end_s", "peak_ratio", "candidates",
                                  "magnitude", "magnitude_low", "magnitude_high", "unit", "explained")


def round_sig(x: float | None, digits: int = 6) -> float | None:
    """A magnitude rounded to ``digits`` significant digits (None and non-finite stay None)."""
    if x is None or not np.isfinite(x):
        return None
    return float(f"{float(x):.{digits}g}")


def round_s(x: float | None) -> float | None:
    """A time [s] rounded to 1 µs (None stays None)."""
    return None if x is None else round(float(x), 6)


def _finite(x: float | None) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def alarm_rows(alarms: Sequence[AlarmEpisode]) -> list[dict[str, Any]]:
    """The alarm table, one dict per episode (times rounded to 1 µs, peak ratio and explained share
    to 4 decimals, magnitudes to 6 significant digits)."""
    return [
        {"wheel": a.wheel, "residual": a.residual, "onset_s": round_s(a.onset_s), "start_s": round_s(a.start_s),
         "end_s": round_s(a.end_s), "peak_ratio": round(float(a.peak_ratio), 4),
         "candidates": ";".join(a.candidates), "magnitude": round_sig(a.magnitude),
         "magnitude_low": round_sig(a.magnitude_low), "magnitude_high": round_sig(a.magnitude_high),
         "unit": a.unit, "explained": None if a.explained is None else round(float(a.explained), 4)}
        for a in alarms
    ]


def _csv_cell(v: Any) -> str:
    if v is None:
        return ""
    s = repr(v) if isinstance(v, float) else str(v)
    return f'"{s}"' if ("," in s or '"' in s) else s


def write_alarms_csv(d: Diagnosis, path: Path) -> None:
    """``alarms.csv``: header then one row per episode; ``end_s`` empty while still active; when
    the log's time base is an epoch, a last column ``start_utc`` (ISO-8601 UTC of ``start_s``)."""
    prov = d.log.provenance
    columns = (*ALARM_COLUMNS, "start_utc") if prov.epoch else ALARM_COLUMNS
    rows = alarm_rows(d.alarms)
    if prov.epoch:
        rows = [{**r, "start_utc": prov.utc(a.start_s)} for r, a in zip(rows, d.alarms, strict=True)]
    lines = [",".join(columns)]
    lines += [",".join(_csv_cell(r[c]) for c in columns) for r in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def alarm_table(d: Diagnosis) -> pa.Table:
    """The ``alarms.parquet`` table: the columns of :data:`ALARM_COLUMNS` (times, peak ratio,
    magnitudes and explained share float64 at full precision), the provenance as JSON under the schema metadata key ``bgfdi``."""
    import pyarrow as pa

    from bgfdi_cli.outputs._arrow import optional, strings

    rows = alarm_rows(d.alarms)
    cols = {
        "wheel": strings([r["wheel"] for r in rows]),
        "residual": strings([r["residual"] for r in rows]),
        "onset_s": optional([a.onset_s for a in d.alarms]),
        "start_s": optional([a.start_s for a in d.alarms]),
        "end_s": optional([a.end_s for a in d.alarms]),
        "peak_ratio": optional([a.peak_ratio for a in d.alarms]),
        "candidates": strings([r["candidates"] for r in rows]),
        "magnitude": optional([_finite(a.magnitude) for a in d.alarms]),
        "magnitude_low": optional([_finite(a.magnitude_low) for a in d.alarms]),
        "magnitude_high": optional([_finite(a.magnitude_high) for a in d.alarms]),
        "unit": strings([r["unit"] for r in rows]),
        "explained": optional([a.explained for a in d.alarms]),
    }
    meta = {"bgfdi": json_text(provenance(d))}
    return pa.Table.from_arrays(list(cols.values()), names=list(cols)).replace_schema_metadata(meta)


def write_alarms_parquet(d: Diagnosis, path: Path) -> None:
    """``alarms.parquet`` (:func:`alarm_table`; zstd)."""
    from bgfdi_cli.outputs._arrow import write_parquet

    write_parquet(alarm_table(d), path)

"""The fleet summary of ``bgfdi diagnose`` with several logs: ``fleet.csv`` and ``fleet.parquet``.

One row per log, in command-line order (:data:`FLEET_COLUMNS`): the log as given, its sha256,
the verdict (``healthy``, ``fault``, or ``error``), the first alarm (raise time and residual),
the candidates (sorted union over its alarms, ``;``-joined), the sub-folder of its outputs
(relative to the output folder), and
when the log has a ground truth its detection score (faults, detected, isolated, delay of the
first fault); ``error`` holds the one-line message of a log that could not be diagnosed. Built
from each log's ``summary.json`` (the diagnosis as written), so it says what the folders say.
Both files are written atomically, together, and only when some log was diagnosed.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bgfdi_cli._atomic import commit, sha256_file, staging_folder

#: the columns of fleet.csv and fleet.parquet, in order
FLEET_COLUMNS: tuple[str, ...] = (
    "log", "sha256", "verdict", "first_alarm_s", "first_residual", "alarms", "candidates", "out",
    "truth_faults", "detected", "isolated", "delay_s", "false_alarms", "error")
FLEET_FILES: tuple[str, ...] = ("fleet.csv", "fleet.parquet")


def _summary(out: str | None) -> dict[str, Any] | None:
    if not out:
        return None
    p = Path(out) / "summary.json"
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def fleet_rows(results: Sequence[Mapping[str, Any]], out_dir: str | os.PathLike[str] | None = None) -> list[dict[str, Any]]:
    """The rows from ``diagnose``'s per-log results (``log``, ``out``, ``verdict``, ``error``) and
    the ``summary.json`` each successful one wrote; ``out`` relative to ``out_dir`` when given (the
    sub-folder's name: the table stays right when the folder moves)."""
    rows = []
    for res in results:
        s = _summary(res.get("out")) if res.get("error") is None else None
        sha = s["log"]["sha256"] if s is not None else None
        if sha is None:
            try:
                sha = sha256_file(res["log"])
            except OSError:
                sha = None
        row: dict[str, Any] = {c: None for c in FLEET_COLUMNS}
        sub = res.get("out")
        if sub is not None and out_dir is not None:
            sub = os.path.relpath(sub, out_dir)
        row.update({"log": str(res["log"]), "sha256": sha, "out": sub, "error": res.get("error")})
        if s is None:
            row["verdict"] = "error" if res.get("error") is not None else res.get("verdict")
        else:
            alarms = s["alarms"]
            first = min(alarms, key=lambda a: a["start_s"]) if alarms else None
            row.update({"verdict": s["verdict"], "alarms": len(alarms),
                        "first_alarm_s": None if first is None else first["start_s"],
                        "first_residual": None if first is None else f"{first['residual']}_{first['wheel']}",
                        "candidates": ";".join(s["candidates"])})
            det = s.get("detection")
            if det is not None:
                faults = det["faults"]
                row.update({"truth_faults": ";".join(f["fault"] for f in faults),
                            "detected": sum(bool(f["detected"]) for f in faults),
                            "isolated": sum(bool(f["isolated"]) for f in faults),
                            "delay_s": faults[0]["delay_s"] if faults else None,
                            "false_alarms": det["false_alarms"]})
        rows.append(row)
    return rows


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_fleet(out_dir: str | os.PathLike[str], results: Sequence[Mapping[str, Any]]) -> list[Path]:
    """``fleet.csv`` and ``fleet.parquet`` in ``out_dir``, staged and renamed together; nothing
    when no log was diagnosed (a run that failed on every log leaves no new file, §7)."""
    import csv
    import io

    import pyarrow as pa

    from bgfdi_cli.outputs._arrow import write_parquet

    if all(res.get("error") is not None or res.get("verdict") is None for res in results):
        return []
    rows = fleet_rows(results, out_dir)
    out = Path(out_dir)
    ints = ("alarms", "detected", "isolated", "false_alarms")
    floats = ("first_alarm_s", "delay_s")
    with staging_folder(out) as tmp:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(FLEET_COLUMNS)
        for r in rows:
            w.writerow([_cell(r[c]) for c in FLEET_COLUMNS])
        (tmp / "fleet.csv").write_text(buf.getvalue(), encoding="utf-8", errors="surrogateescape")
        cols = {c: pa.array([r[c] for r in rows], type=pa.int32() if c in ints else
                            pa.float64() if c in floats else pa.string()) for c in FLEET_COLUMNS}
        write_parquet(pa.table(cols), tmp / "fleet.parquet")
        return commit((tmp / f, out / f) for f in FLEET_FILES)

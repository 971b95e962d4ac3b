"""The output folder of ``bgfdi evaluate`` (docs/design.md §9): every file written, or none.

``cases.csv`` / ``cases.parquet`` (one row per case, :data:`CASE_COLUMNS`), ``metrics.json`` (the
document the caller builds: metrics, settings, catalogue, provenance, gates, sweep),
``junit.xml`` (one testsuite per fault class, one testcase per case; a missed, misisolated or
wrong-wheel fault or a false alarm is a ``<failure>`` with a one-line message) and, through the
writer it is given, ``report.pdf``. Byte-deterministic: no times, no host names.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from bgfdi_cli._atomic import commit, staging_folder
from bgfdi_cli.outputs._provenance import json_text, jsonable

#: the columns of cases.csv and cases.parquet, in order
CASE_COLUMNS: tuple[str, ...] = (
    "log", "fault_class", "fault", "wheel", "kind", "magnitude", "onset_s", "detected", "delay_s",
    "first_residual", "right_wheel", "candidates", "isolated", "rank", "n_candidates", "false_alarms",
    "outcome", "estimate", "estimate_error")
#: the files of an evaluate output folder, in the order they are renamed into place
CAMPAIGN_FILES: tuple[str, ...] = ("cases.csv", "cases.parquet", "metrics.json", "junit.xml", "report.pdf",
                                   "report.html")

_FAILURE = {"missed": "fault not detected", "wrong_wheel": "first alarm on another wheel",
            "misisolated": "fault never among the candidates", "false_alarm": "false alarm"}


def _r6(x: float | None) -> float | None:
    return None if x is None else round(float(x), 6)


def _g6(x: float | None) -> float | None:
    return None if x is None else float(f"{float(x):.6g}")


def case_rows(results: Sequence[Any]) -> list[dict[str, Any]]:
    """One dict per case (:data:`CASE_COLUMNS`), times rounded to 1 µs, candidates ``;``-joined."""
    return [{
        "log": r.log, "fault_class": r.fault_class, "fault": r.fault, "wheel": r.wheel or "", "kind": r.kind or "",
        "magnitude": r.magnitude, "onset_s": _r6(r.onset_s), "detected": r.detected, "delay_s": _r6(r.delay_s),
        "first_residual": r.first_residual or "", "right_wheel": r.right_wheel, "candidates": ";".join(r.candidates),
        "isolated": r.isolated, "rank": r.rank, "n_candidates": r.n_candidates, "false_alarms": r.false_alarms,
        "outcome": r.outcome, "estimate": _g6(r.estimate), "estimate_error": _g6(r.estimate_error),
    } for r in results]


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_cases_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CASE_COLUMNS)
    for r in rows:
        w.writerow([_cell(r[c]) for c in CASE_COLUMNS])
    path.write_text(buf.getvalue(), encoding="utf-8", errors="surrogateescape")


def write_cases_parquet(rows: Sequence[dict[str, Any]], path: Path, meta: dict[str, Any]) -> None:
    import pyarrow as pa

    from bgfdi_cli.outputs._arrow import write_parquet

    types = {"magnitude": pa.float64(), "onset_s": pa.float64(), "delay_s": pa.float64(), "detected": pa.bool_(),
             "right_wheel": pa.bool_(), "isolated": pa.bool_(), "rank": pa.int32(), "n_candidates": pa.int32(),
             "false_alarms": pa.int32(), "estimate": pa.float64(), "estimate_error": pa.float64()}
    cols = {c: pa.array([r[c] for r in rows], type=types.get(c, pa.string())) for c in CASE_COLUMNS}
    table = pa.table(cols).replace_schema_metadata({"bgfdi": json_text(jsonable(meta))})
    write_parquet(table, path)


def junit_xml(results: Sequence[Any], class_order: Sequence[str]) -> bytes:
    """The JUnit XML document: ``<testsuites>`` with one ``<testsuite>`` per fault class (the
    healthy logs first, as suite ``healthy``), one ``<testcase>`` per case; a case whose outcome
    is not ``pass`` has a ``<failure type=OUTCOME message=…>``. Attribute ``time`` is 0 (the
    document must not depend on the machine's speed)."""
    from bgfdi_cli.evaluation import HEALTHY

    order = [HEALTHY, *class_order]
    order += sorted({r.fault_class for r in results} - set(order))
    root = ET.Element("testsuites", {"name": "bgfdi evaluate"})
    total = failures = 0
    for cls in order:
        mine = [r for r in results if r.fault_class == cls]
        if not mine:
            continue
        nfail = sum(r.outcome != "pass" for r in mine)
        suite = ET.SubElement(root, "testsuite", {"name": cls, "tests": str(len(mine)), "failures": str(nfail),
                                                  "errors": "0", "skipped": "0", "time": "0"})
        for r in mine:
            case = ET.SubElement(suite, "testcase", {"classname": f"bgfdi.evaluate.{cls}", "name": _case_name(r),
                                                     "time": "0"})
            if r.outcome != "pass":
                f = ET.SubElement(case, "failure", {"type": r.outcome, "message": _message(r)})
                f.text = _message(r)
        total += len(mine)
        failures += nfail
    root.set("tests", str(total))
    root.set("failures", str(failures))
    root.set("errors", "0")
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def _case_name(r: Any) -> str:
    from bgfdi_cli.evaluation import log_name

    if r.healthy:
        return log_name(r.log)
    mag = "" if r.magnitude is None else f" magnitude={r.magnitude:g}"
    return f"{log_name(r.log)} onset={r.onset_s:g}s{mag}"


def _message(r: Any) -> str:
    """One line: what went wrong and what was seen."""
    what = _FAILURE[r.outcome]
    if r.outcome == "false_alarm":
        return f"{what}: {r.false_alarms} alarm(s) " + ("on the healthy log" if r.healthy else
                                                         f"before the onset at {r.onset_s:g} s")
    if r.outcome == "missed":
        return f"{r.fault}: {what} after the onset at {r.onset_s:g} s"
    cands = ";".join(r.candidates) or "none"
    return f"{r.fault}: {what} (first alarm {r.first_residual} at +{r.delay_s:.3f} s, candidates {cands})"


#: a writer of the campaign report: (path of report.pdf) → None
CampaignReportWriter = Callable[[Path], None]


def write_campaign(out_dir: str | os.PathLike[str], results: Sequence[Any], metrics_doc: dict[str, Any],
                   class_order: Sequence[str], *, report: CampaignReportWriter | None = None,
                   html: CampaignReportWriter | None = None) -> list[Path]:
    """Write every file of a campaign into ``out_dir`` (created): staged, then renamed into place
    together (nothing new is left on an error or interrupt). ``report`` writes ``report.pdf``;
    None removes a stale one from an earlier run; ``html`` the same for ``report.html``."""
    out = Path(out_dir)
    rows = case_rows(results)
    with staging_folder(out) as tmp:
        write_cases_csv(rows, tmp / "cases.csv")
        write_cases_parquet(rows, tmp / "cases.parquet", {"provenance": metrics_doc.get("provenance"),
                                                          "columns": list(CASE_COLUMNS)})
        (tmp / "metrics.json").write_text(json_text(jsonable(metrics_doc), indent=2, allow_nan=False) + "\n",
                                          encoding="utf-8")
        (tmp / "junit.xml").write_bytes(junit_xml(results, class_order))
        if report is not None:
            report(tmp / "report.pdf")
        if html is not None:
            html(tmp / "report.html")
        written = commit((tmp / f, out / f) for f in CAMPAIGN_FILES if (tmp / f).exists())
    for name, writer in (("report.pdf", report), ("report.html", html)):
        if writer is None:
            with contextlib.suppress(FileNotFoundError):
                (out / name).unlink()
    return written

"""The report of an evaluation campaign (``bgfdi evaluate``, docs/design.md §9): ``report.pdf``.

Pages: the summary (overall metrics, gates, one line per fault class), the detection delays of
each class (box plots), detection against magnitude (from ``--sweep``), the confusion table true
fault × first candidate as a heat map, and the worst cases. Reads only the case rows and the
metrics document; fixed metadata (no dates), so identical inputs give identical bytes.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bgfdi_cli import WHEELS
from bgfdi_cli.report._style import A4_LANDSCAPE, IDENTIFY_RC, PDF_METADATA

_ROWS_PER_PAGE = 52


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def _text_page(pdf: Any, title: str, lines: Sequence[str]) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=A4_LANDSCAPE)
    fig.text(0.04, 0.95, title, fontsize=12, va="top")
    fig.text(0.04, 0.91, "\n".join(lines), family="DejaVu Sans Mono", fontsize=6.5, va="top")
    pdf.savefig(fig)


def _summary_pages(pdf: Any, doc: dict[str, Any]) -> None:
    m = doc["metrics"]
    o = m["overall"]
    s = doc.get("settings", {})
    cat = doc.get("catalogue") or {}
    head = [f"logs: {o['logs']} ({_fmt(o['hours'], 4)} h)   faulty cases: {o['cases']}   catalogue: "
            f"{cat.get('name', 'the ground truths (--truth)')} ({len(cat.get('classes', []))} classes)",
            f"params: {s.get('params', '-')}   mode: {s.get('mode', '-')}",
            "",
            f"TDR {_fmt(o['tdr'])}   missed {_fmt(o['missed_rate'])}   delay median/p90/max "
            f"{_fmt(o['delay_median_s'])}/{_fmt(o['delay_p90_s'])}/{_fmt(o['delay_max_s'])} s",
            f"correct wheel {_fmt(o['correct_wheel_rate'])}   FIA {_fmt(o['fia'])}   mean candidates "
            f"{_fmt(o['mean_candidates'], 2)}   ranked first {_fmt(o['ranked_first_rate'])}",
            f"false alarms: {o['false_alarms_healthy']} on the healthy logs ({_fmt(o['false_alarms_per_hour'], 2)}/h), "
            f"{o['false_alarms'] - o['false_alarms_healthy']} before an onset",
            *([f"FSM columns detected on the right wheel: {o['columns_detected']} of {o['columns']}"]
              if "columns" in o else []),
            ""]
    for g in doc.get("gates", []):
        head.append(("PASS " if g["passed"] else "FAIL ") + g["message"])
    if doc.get("gates"):
        head.append("")
    table = [f"{'class':<22} {'cases':>5} {'TDR':>6} {'med s':>7} {'p90 s':>7} {'max s':>7} {'wheel':>6} "
             f"{'FIA':>6} {'cand':>5} {'1st':>6} {'FA':>3}"]
    for name, c in m["classes"].items():
        table.append(f"{name:<22} {c['cases']:>5} {_fmt(c['tdr'], 2):>6} {_fmt(c['delay_median_s']):>7} "
                     f"{_fmt(c['delay_p90_s']):>7} {_fmt(c['delay_max_s']):>7} {_fmt(c['correct_wheel_rate'], 2):>6} "
                     f"{_fmt(c['fia'], 2):>6} {_fmt(c['mean_candidates'], 1):>5} {_fmt(c['ranked_first_rate'], 2):>6} "
                     f"{c['false_alarms']:>3}")
    first = _ROWS_PER_PAGE - len(head)
    _text_page(pdf, "bgfdi evaluate: summary", head + table[:first])
    rest = table[first:]
    for k in range(0, len(rest), _ROWS_PER_PAGE):
        _text_page(pdf, "bgfdi evaluate: fault classes (continued)", [table[0], *rest[k:k + _ROWS_PER_PAGE]])


def _delay_pages(pdf: Any, rows: Sequence[dict[str, Any]], classes: Sequence[str]) -> None:
    from matplotlib.figure import Figure

    data = [(c, [r["delay_s"] for r in rows if r["fault_class"] == c and r["detected"]]) for c in classes]
    data = [(c, d) for c, d in data if d]
    if not data:
        _text_page(pdf, "Detection delays", ["no fault was detected"])
        return
    pages = -(-len(data) // 40)
    per = -(-len(data) // pages)  # balanced pages of at most 40 classes
    span = max(max(d) for _, d in data) / max(min(min(d) for _, d in data), 1e-6)
    for k in range(0, len(data), per):
        part = data[k:k + per]
        fig = Figure(figsize=A4_LANDSCAPE)
        ax = fig.add_axes((0.18, 0.07, 0.78, 0.86))
        ax.boxplot([d for _, d in part], orientation="horizontal", widths=0.6, whis=(0, 100))
        ax.set_yticks(range(1, len(part) + 1), [c for c, _ in part], fontsize=5)
        ax.invert_yaxis()
        if span > 20:
            ax.set_xscale("log")
        ax.set_xlabel("detection delay [s] (raise time − onset; whiskers: min–max)")
        ax.set_title("Detection delays per fault class" + (" (continued)" if k else ""))
        ax.grid(axis="x", lw=0.3)
        pdf.savefig(fig)


def _sweep_page(pdf: Any, doc: dict[str, Any]) -> None:
    from matplotlib.figure import Figure

    sw = doc.get("sweep")
    if not sw:
        _text_page(pdf, "Detection against magnitude", ["no sweep in this campaign (run with --sweep)"])
        return
    targets: dict[str, list[str]] = {}
    for name in sw:  # one panel per target and kind, the wheels as its lines
        fault, _, kind = name.partition(":")
        stem, _, wheel = fault.rpartition("_")
        target = stem if wheel in WHEELS else fault
        targets.setdefault(f"{target} {kind}".strip(), []).append(name)
    keys = list(targets)
    ncol = 4
    per = 16
    for k in range(0, len(keys), per):
        part = keys[k:k + per]
        fig = Figure(figsize=A4_LANDSCAPE)
        nrow = (len(part) + ncol - 1) // ncol
        for i, t in enumerate(part):
            ax = fig.add_subplot(max(nrow, 1), ncol, i + 1)
            for name in targets[t]:
                s = sw[name]
                pts = [(abs(p["magnitude"] - s["neutral"]), p["tdr"]) for p in s["probes"]]
                pts.sort()
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=".", lw=0.8, ms=3, label=name)
            ax.set_title(t, fontsize=7)
            ax.set_ylim(-0.05, 1.05)
            ax.tick_params(labelsize=5)
            ax.legend(fontsize=4, loc="lower right")
            ax.set_xlabel("|magnitude − neutral|", fontsize=5)
        fig.suptitle("Detection rate against magnitude (--sweep probes)", fontsize=10)
        fig.subplots_adjust(hspace=0.6, wspace=0.3)
        pdf.savefig(fig)


def _confusion_page(pdf: Any, doc: dict[str, Any]) -> None:
    import numpy as np
    from matplotlib.figure import Figure

    conf = doc["metrics"]["confusion"]
    if not conf:
        _text_page(pdf, "Confusion", ["no faulty case"])
        return
    rows = list(conf)
    cols = sorted({c for v in conf.values() for c in v})
    mat = np.array([[conf[r].get(c, 0) for c in cols] for r in rows], dtype=float)
    fig = Figure(figsize=A4_LANDSCAPE)
    ax = fig.add_axes((0.12, 0.14, 0.8, 0.78))
    im = ax.imshow(mat, aspect="auto", cmap="Blues", interpolation="nearest")
    ax.set_xticks(range(len(cols)), cols, rotation=90, fontsize=4)
    ax.set_yticks(range(len(rows)), rows, fontsize=4)
    ax.set_xlabel("first candidate of the detecting alarm", fontsize=7)
    ax.set_ylabel("true fault", fontsize=7)
    ax.set_title("Confusion: true fault × first candidate (cases)")
    fig.colorbar(im, ax=ax, fraction=0.03)
    pdf.savefig(fig)


def _worst_page(pdf: Any, rows: Sequence[dict[str, Any]]) -> None:
    bad = [r for r in rows if r["outcome"] != "pass"]
    slow = sorted((r for r in rows if r["outcome"] == "pass" and r["delay_s"] is not None),
                  key=lambda r: -r["delay_s"])[:15]
    lines = [f"{len(bad)} failed case(s):"]
    for r in bad[:35]:
        lines.append(f"  {r['outcome']:<12} {r['fault_class']:<22} {Path(r['log']).name:<28} onset "
                     f"{_fmt(r['onset_s'], 2):>7} s  magnitude {_fmt(r['magnitude'], 4):>8}  first "
                     f"{r['first_residual'] or '-':<6} candidates {r['candidates'] or '-'}")
    if len(bad) > 35:
        lines.append(f"  … and {len(bad) - 35} more (cases.csv)")
    lines += ["", "longest delays of the detected cases:"]
    for r in slow:
        lines.append(f"  {r['delay_s']:7.3f} s  {r['fault_class']:<22} {Path(r['log']).name:<28} onset "
                     f"{_fmt(r['onset_s'], 2):>7} s")
    _text_page(pdf, "Worst cases", lines)


def write_evaluate_report(path: str | os.PathLike[str], rows: Sequence[dict[str, Any]],
                          doc: dict[str, Any]) -> Path:
    """Draw the campaign report into ``path`` (a PDF) from the case rows (the rows of cases.csv,
    :func:`bgfdi_cli.outputs.case_rows`) and the metrics.json document."""
    import matplotlib
    from matplotlib.backends.backend_pdf import PdfPages

    out = Path(path)
    classes = list(doc["metrics"]["classes"])
    with matplotlib.rc_context(IDENTIFY_RC), PdfPages(out, metadata=PDF_METADATA) as pdf:
        _summary_pages(pdf, doc)
        _delay_pages(pdf, rows, classes)
        _sweep_page(pdf, doc)
        _confusion_page(pdf, doc)
        _worst_page(pdf, rows)
    return out

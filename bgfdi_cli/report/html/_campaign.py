"""The self-contained HTML report of an evaluation campaign (``bgfdi evaluate --html``).

Reads only what ``report.pdf`` reads: the case rows (those of cases.csv,
:func:`bgfdi_cli.outputs.case_rows`) and the metrics.json document. Parts: the summary (overall
metrics, the gates, one row per fault class, provenance); detection against magnitude (one
plotly trace per fault class: the share of cases detected at each magnitude run — the catalogue's
magnitudes and, with ``--sweep``, its probes — on a log axis of |magnitude − neutral|, so classes
in Ω, m, A and N share one plot); the detection delays of each class (plotly box plots, every
case a point); the confusion table true fault × first candidate (an HTML heat map); the worst
cases (failed ones, then the longest delays). plotly.js is inlined as in the diagnosis report;
the figures' JSON is written by Python's encoder from rounded floats: the same campaign gives the
same bytes.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bgfdi_cli.report._style import C_RES
from bgfdi_cli.report.html._page import PLOT_CONFIG, figure_scripts, json_for_script
from bgfdi_cli.report.html._script import STYLE
from bgfdi_cli.report.html._summary import esc, fmt

#: rows of the failed-cases table (cases.csv has them all)
MAX_FAILED_ROWS = 200
#: the longest delays listed
SLOWEST = 15
MAGNITUDE_ID, DELAYS_ID = "bgfdi-eval-magnitude", "bgfdi-eval-delays"

_EXTRA_STYLE = """
td.pass { color: #2ca02c; } td.fail { color: #b00020; font-weight: bold; }
table.conf td { min-width: 22px; text-align: center; } table.conf td.diag { box-shadow: inset 0 0 0 2px #2ca02c; }
table.conf th.col { writing-mode: vertical-rl; transform: rotate(180deg); font-weight: normal; padding: 4px 1px; }
"""


def _neutral(kind: str | None, sweep: dict[str, Any] | None) -> float:
    """The magnitude that changes nothing: the sweep's, else 1 for a gain fault and 0 otherwise
    (the rule of the sweep, bgfdi_cli.evaluation)."""
    if sweep is not None and sweep.get("neutral") is not None:
        return float(sweep["neutral"])
    return 1.0 if kind == "gain" else 0.0


def magnitude_points(rows: Sequence[dict[str, Any]], doc: dict[str, Any]) -> dict[str, list[tuple[float, int, int]]]:
    """Per fault class, (magnitude, detected, cases) at each magnitude run, sorted by
    |magnitude − neutral|: the campaign's cases and the sweep's probes together."""
    sweeps = doc.get("sweep") or {}
    acc: dict[str, dict[float, list[int]]] = {}
    kinds: dict[str, str | None] = {}
    for r in rows:
        if r.get("magnitude") is None or r.get("onset_s") is None:
            continue  # a healthy case, or a ground-truth fault without a magnitude
        c = acc.setdefault(r["fault_class"], {}).setdefault(float(r["magnitude"]), [0, 0])
        c[0] += bool(r["detected"])
        c[1] += 1
        kinds[r["fault_class"]] = r.get("kind")
    for name, s in sweeps.items():
        for p in s.get("probes", ()):
            c = acc.setdefault(name, {}).setdefault(float(p["magnitude"]), [0, 0])
            c[0] += int(p["detected"])
            c[1] += int(p["cases"])
    out = {}
    for name in [*doc["metrics"]["classes"], *sorted(set(acc) - set(doc["metrics"]["classes"]))]:
        if name not in acc:
            continue
        neutral = _neutral(kinds.get(name), sweeps.get(name))
        pts = sorted(((m, d, n) for m, (d, n) in acc[name].items()), key=lambda p: (abs(p[0] - neutral), p[0]))
        out[name] = [p for p in pts if abs(p[0] - neutral) > 0]
    return {k: v for k, v in out.items() if v}


def _r(x: float) -> float:
    return float(f"{x:.9g}")


def magnitude_figure(rows: Sequence[dict[str, Any]], doc: dict[str, Any]) -> dict[str, Any] | None:
    """Detection rate against |magnitude − neutral|, one trace per fault class (None: no magnitude)."""
    pts = magnitude_points(rows, doc)
    if not pts:
        return None
    sweeps = doc.get("sweep") or {}
    data = []
    for name, p in pts.items():
        kind = next((r.get("kind") for r in rows if r["fault_class"] == name), None)
        neutral = _neutral(kind, sweeps.get(name))
        data.append({"type": "scatter", "mode": "lines+markers", "name": name,
                     "x": [_r(abs(m - neutral)) for m, _, _ in p], "y": [_r(d / n) for _, d, n in p],
                     "text": [f"{name}: magnitude {m:.6g}, {d}/{n} case(s) detected" for m, d, n in p],
                     "hovertemplate": "%{text}<extra></extra>", "meta": {"class": name}})
    layout = {"height": 520, "margin": {"l": 70, "r": 20, "t": 30, "b": 50}, "hovermode": "closest",
              "xaxis": {"type": "log", "title": {"text": "|magnitude − neutral| (the fault's own unit)"}},
              "yaxis": {"range": [-0.05, 1.05], "title": {"text": "cases detected"}, "tickformat": ".0%"},
              "legend": {"font": {"size": 10}}, "plot_bgcolor": "#ffffff",
              "font": {"family": "Helvetica, Arial, sans-serif", "size": 12}}
    return {"data": data, "layout": layout}


def delays_figure(rows: Sequence[dict[str, Any]], classes: Sequence[str]) -> dict[str, Any] | None:
    """Detection delays [s] per fault class: one horizontal box per class, every case a point."""
    per = [(c, [r for r in rows if r["fault_class"] == c and r["detected"] and r["delay_s"] is not None])
           for c in classes]
    per = [(c, d) for c, d in per if d]
    if not per:
        return None
    values = [r["delay_s"] for _, d in per for r in d]
    log = max(values) / max(min(values), 1e-6) > 20
    data = [{"type": "box", "orientation": "h", "name": c, "x": [_r(r["delay_s"]) for r in d],
             "boxpoints": "all", "jitter": 0.3, "pointpos": 0, "marker": {"color": C_RES, "size": 4},
             "line": {"color": C_RES, "width": 1}, "meta": {"class": c},
             "text": [f"{Path(r['log']).name}, onset {r['onset_s']:g} s, magnitude {fmt(r['magnitude'], 4)}"
                      for r in d],
             "hovertemplate": c + ": %{x:.3f} s<br>%{text}<extra></extra>"} for c, d in per]
    layout = {"height": max(260, 40 + 26 * len(per)), "margin": {"l": 170, "r": 20, "t": 20, "b": 50},
              "showlegend": False, "hovermode": "closest", "plot_bgcolor": "#ffffff",
              "xaxis": {"type": "log" if log else "linear", **({} if log else {"rangemode": "tozero"}),
                        "title": {"text": "detection delay [s] (raise time − onset)"}},
              "yaxis": {"autorange": "reversed", "automargin": True},
              "font": {"family": "Helvetica, Arial, sans-serif", "size": 12}}
    return {"data": data, "layout": layout}


def _summary(doc: dict[str, Any]) -> str:
    m, s = doc["metrics"], doc.get("settings", {})
    o, cat, prov = m["overall"], doc.get("catalogue") or {}, doc.get("provenance", {})
    kv = [("logs", f"{o['logs']} ({fmt(o['hours'], 4)} h)"), ("faulty cases", o["cases"]),
          ("catalogue", f"{cat.get('name', 'the ground truths (--truth)')} ({len(cat.get('classes', []))} classes)"),
          ("TDR", fmt(o["tdr"])), ("missed", fmt(o["missed_rate"])),
          ("delay median / p90 / max", f"{fmt(o['delay_median_s'])} / {fmt(o['delay_p90_s'])} / "
                                       f"{fmt(o['delay_max_s'])} s"),
          ("correct wheel", fmt(o["correct_wheel_rate"])), ("FIA", fmt(o["fia"])),
          ("mean candidates", fmt(o["mean_candidates"], 2)), ("ranked first", fmt(o["ranked_first_rate"])),
          ("false alarms", f"{o['false_alarms_healthy']} on the healthy logs ({fmt(o['false_alarms_per_hour'], 2)}/h), "
                           f"{o['false_alarms'] - o['false_alarms_healthy']} before an onset"),
          ("settings", f"mode {s.get('mode', '-')}, persistence {s.get('persistence_s')} s, hold {s.get('hold_s')} s, "
                       f"params {s.get('params', '-')}, configuration {s.get('config', '-')}"),
          ("tool", f"{prov.get('tool', {}).get('name', 'bgfdi')} {prov.get('tool', {}).get('version', '')}")]
    out = ['<section id="summary"><h1>bgfdi evaluate: campaign report</h1>', '<table class="kv">']
    out += [f"<tr><th>{esc(k)}</th><td>{esc(v)}</td></tr>" for k, v in kv]
    out.append("</table>")
    gates = doc.get("gates") or []
    if gates:
        out.append('<h3>Gates</h3><table class="grid" id="gates">')
        out += [f'<tr><td class="{"pass" if g["passed"] else "fail"}">{"PASS" if g["passed"] else "FAIL"}</td>'
                f"<td>{esc(g['message'])}</td></tr>" for g in gates]
        out.append("</table>")
    out.append('<h3>Fault classes</h3><table class="grid" id="classes"><tr><th>class</th><th>cases</th><th>TDR</th>'
               "<th>median s</th><th>p90 s</th><th>max s</th><th>wheel</th><th>FIA</th><th>candidates</th>"
               "<th>ranked 1st</th><th>false alarms</th></tr>")
    for name, c in m["classes"].items():
        out.append(f"<tr><td>{esc(name)}</td><td>{c['cases']}</td><td>{fmt(c['tdr'], 2)}</td>"
                   f"<td>{fmt(c['delay_median_s'])}</td><td>{fmt(c['delay_p90_s'])}</td><td>{fmt(c['delay_max_s'])}</td>"
                   f"<td>{fmt(c['correct_wheel_rate'], 2)}</td><td>{fmt(c['fia'], 2)}</td>"
                   f"<td>{fmt(c['mean_candidates'], 1)}</td><td>{fmt(c['ranked_first_rate'], 2)}</td>"
                   f"<td>{c['false_alarms']}</td></tr>")
    out.append("</table><h3>Logs</h3><table class=\"kv\">")
    out += [f"<tr><th>{esc(lg.get('path'))}</th><td>sha256 {esc(lg.get('sha256') or '—')}</td></tr>"
            for lg in prov.get("logs", [])]
    out.append("</table></section>")
    return "\n".join(out)


def confusion_html(doc: dict[str, Any]) -> str:
    """True fault × first candidate of the detecting alarm, cells shaded by their share of the row."""
    conf = doc["metrics"]["confusion"]
    out = ['<section id="confusion"><h2>Confusion: true fault × first candidate (cases)</h2>']
    if not conf:
        return out[0] + "<p>No faulty case.</p></section>"
    cols = sorted({c for v in conf.values() for c in v})
    out.append('<table class="grid conf" id="confusion-table"><tr><th>true fault</th>'
               + "".join(f'<th class="col">{esc(c)}</th>' for c in cols) + "</tr>")
    for true, cells in conf.items():
        total = max(sum(cells.values()), 1)
        tds = []
        for c in cols:
            n = cells.get(c, 0)
            shade = f' style="background: rgba(31,78,156,{0.08 + 0.6 * n / total:.3f})"' if n else ""
            cls = ' class="diag"' if c == true else ""
            tds.append(f"<td{cls}{shade}>{n or ''}</td>")
        out.append(f"<tr><th>{esc(true)}</th>{''.join(tds)}</tr>")
    out.append("</table></section>")
    return "\n".join(out)


def worst_html(rows: Sequence[dict[str, Any]]) -> str:
    """The failed cases (up to :data:`MAX_FAILED_ROWS`, then "+N more") and the longest delays."""
    bad = [r for r in rows if r["outcome"] != "pass"]
    slow = sorted((r for r in rows if r["outcome"] == "pass" and r["delay_s"] is not None),
                  key=lambda r: (-r["delay_s"], r["fault_class"], r["log"]))[:SLOWEST]
    head = ("<tr><th>outcome</th><th>class</th><th>log</th><th>onset s</th><th>magnitude</th><th>delay s</th>"
            "<th>first residual</th><th>candidates</th></tr>")

    def row(r: dict[str, Any]) -> str:
        return (f'<tr><td class="{"pass" if r["outcome"] == "pass" else "fail"}">{esc(r["outcome"])}</td>'
                f"<td>{esc(r['fault_class'])}</td><td>{esc(Path(r['log']).name)}</td><td>{fmt(r['onset_s'], 2)}</td>"
                f"<td>{fmt(r['magnitude'], 4)}</td><td>{fmt(r['delay_s'])}</td><td>{esc(r['first_residual'] or '—')}</td>"
                f"<td>{esc(r['candidates'] or '—')}</td></tr>")

    out = [f'<section id="worst"><h2>Worst cases</h2><h3>{len(bad)} failed case(s)</h3>']
    if bad:
        out += ['<table class="grid" id="failed">', head, *(row(r) for r in bad[:MAX_FAILED_ROWS]), "</table>"]
        if len(bad) > MAX_FAILED_ROWS:
            out.append(f"<p>+{len(bad) - MAX_FAILED_ROWS} more (cases.csv)</p>")
    out.append("<h3>Longest delays of the detected cases</h3>")
    out += (['<table class="grid" id="slowest">', head, *(row(r) for r in slow), "</table>"] if slow
            else ["<p>No case was detected.</p>"])
    out.append("</section>")
    return "\n".join(out)


def render_campaign_html(rows: Sequence[dict[str, Any]], doc: dict[str, Any]) -> str:
    """The page's text: the summary, the two figures, the confusion table, the worst cases."""
    classes = list(doc["metrics"]["classes"])
    mag, delays = magnitude_figure(rows, doc), delays_figure(rows, classes)
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           "<title>bgfdi evaluate report</title>", f"<style>{STYLE}{_EXTRA_STYLE}</style>", "</head><body>",
           '<nav><a href="#summary">summary</a><a href="#magnitude">detection vs magnitude</a>'
           '<a href="#delays">delays</a><a href="#confusion">confusion</a><a href="#worst">worst cases</a></nav>',
           _summary(doc)]
    figs = []
    for sid, fid, title, fig, none in (
            ("magnitude", MAGNITUDE_ID, "Detection against magnitude", mag,
             "No case with a magnitude (ground truths without one, or healthy logs only)."),
            ("delays", DELAYS_ID, "Detection delays per fault class", delays, "No fault was detected.")):
        out.append(f'<section id="{sid}"><h2>{title}</h2>')
        if fig is None:
            out.append(f"<p>{none}</p></section>")
            continue
        out.append(f'<div id="{fid}" class="plotly-graph-div" style="height:{fig["layout"]["height"]}px; '
                   'width:100%;"></div></section>')
        figs.append(f'bgfdiPlot("{fid}", {json_for_script(fig["data"])}, {json_for_script(fig["layout"])}, '
                    f"{json_for_script(PLOT_CONFIG)});")
    out += [confusion_html(doc), worst_html(rows)]
    out += figure_scripts(figs)
    out.append("</body></html>\n")
    return "\n".join(out)


def write_campaign_html(path: str | os.PathLike[str], rows: Sequence[dict[str, Any]], doc: dict[str, Any]) -> Path:
    """Write :func:`render_campaign_html` to ``path`` (UTF-8, atomically; deterministic bytes)."""
    from bgfdi_cli._atomic import atomic_path

    out = Path(path)
    text = render_campaign_html(rows, doc)
    with atomic_path(out) as tmp:
        Path(tmp).write_text(text, encoding="utf-8", newline="\n")
    return out

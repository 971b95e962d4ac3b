"""The self-contained HTML report of a diagnosis: one file, plotly.js inlined, deterministic.

Layout: the summary (verdict, conclusions, provenance, ground truth, alarms), one zoomable
figure per wheel (:mod:`._figures`), the fault signature matrix (:mod:`._summary`); then
plotly.js (the pinned "basic" bundle: scatter traces only), the figures' ``Plotly.newPlot`` calls,
and the finer zoom levels as one JSON document (:mod:`._levels`), read by the page's script
(:mod:`._script`) on the first zoom. The library comes after the text, so the summary and the
matrix show while it is parsed; a figure is drawn when it comes near the viewport (opening the
page draws the first screen's figures only). Div ids are fixed
(``bgfdi-wheel-<w>``), nothing carries a date, the JSON is written by Python's own encoder
(plotly's "json" engine: the same text whether or not orjson is installed) from base64 typed
arrays and rounded floats, so the same diagnosis gives the same bytes.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bgfdi_cli import WHEELS
from bgfdi_cli.report.html import _levels
from bgfdi_cli.report.html._figures import wheel_figure
from bgfdi_cli.report.html._script import PLOT_JS, STYLE, TARGET_BINS, ZOOM_JS
from bgfdi_cli.report.html._summary import esc, fsm_html, summary_html

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import Diagnosis

#: a User Timing mark as the page's head is parsed: where the page's own marks (``bgfdi-drawn:<id>``,
#: ``bgfdi-first-screen``) are measured from, in wall and in main-thread CPU time (bench_html.py)
START_MARK = '<script>performance.mark("bgfdi-start");</script>'

#: plotly's figure options: no link to a plotly server, no logo
PLOT_CONFIG: dict[str, Any] = {"displaylogo": False, "responsive": True, "showSendToCloud": False,
                               "modeBarButtonsToRemove": ["select2d", "lasso2d"]}


def div_id(wheel: str) -> str:
    """The fixed id of a wheel's figure."""
    return f"bgfdi-wheel-{wheel}"


def plotly_js(bundle: str = "cartesian") -> str:
    """The plotly.js bundle inlined in a page: the pinned partial bundle ``bundle`` of :mod:`._bundle`."""
    from bgfdi_cli.report.html._bundle import plotly_bundle

    return plotly_bundle(bundle)


def render_html(diag: Diagnosis, *, n_bins: int = _levels.OVERVIEW_BINS,
                level_budget: int = _levels.LEVEL_BUDGET, raw_budget: int = _levels.RAW_BUDGET) -> str:
    """The page's text (see the module docstring).

    Parameters
    ----------
    diag : Diagnosis
        The result read (residuals and thresholds shape (n, 3, 4), alarms, FSM, ground truth).
    n_bins : int
        Bins of the overview level.
    level_budget, raw_budget : int
        Base64 bytes the whole-log levels may take; samples the raw windows may take.
    """
    levels = _levels.whole_log_levels(diag, n_bins, level_budget)
    windows = _levels.raw_windows(diag, levels[-1].k if levels else 1, raw_budget)
    title = f"bgfdi report — {Path(diag.log.provenance.path).name}"
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           f"<title>{esc(title)}</title>", START_MARK, f"<style>{STYLE}</style>",
           "</head><body>",
           '<nav><a href="#summary">summary</a>' + "".join(
               f'<a href="#wheel-{w}">wheel {w}</a>' for w in WHEELS) + '<a href="#fsm">signature matrix</a></nav>',
           summary_html(diag)]
    plots = []
    for w in WHEELS:
        out.append(f'<section id="wheel-{w}"><h2>Wheel {w}: residuals inside their adaptive envelopes ±a</h2>')
        out.append(_wheel_note(diag, w))
        if not levels:
            out.append("<p>The log has no samples.</p></section>")
            continue
        lv0 = levels[0]
        fid = div_id(w)
        out.append(f'<p class="level" id="{fid}-level"></p>')
        fig = wheel_figure(diag, w, lv0)
        out.append(f'<div id="{fid}" class="plotly-graph-div" style="height:{fig["layout"]["height"]}px; '
                   'width:100%;"></div></section>')
        plots.append(f'bgfdiZoom.plot("{fid}", {_json(fig["data"])}, {_json(fig["layout"])}, '
                     f"{_json(PLOT_CONFIG)}, {lv0.k}, {len(lv0.t)});")
    out.append(fsm_html(diag))
    out += figure_scripts(plots, ZOOM_JS % {"target": TARGET_BINS}, bundle="basic", lazy=True)
    doc = {"levels": [_levels.encode_level(lv) for lv in levels],
           "windows": [_levels.encode_level(lv) for lv in windows]}
    out.append('<script type="application/json" id="bgfdi-levels">'
               + json.dumps(doc, separators=(",", ":"), sort_keys=True) + "</script>")
    out.append("</body></html>\n")
    return "\n".join(out)


def json_for_script(obj: Any) -> str:
    """``obj`` as JSON for an inline script (Python's encoder; ``</`` escaped)."""
    from plotly.io.json import to_json_plotly

    return to_json_plotly(obj, engine="json").replace("</", "<\\/")


_json = json_for_script


def figure_scripts(calls: list[str], extra_js: str = "", *, bundle: str = "cartesian", lazy: bool = False) -> list[str]:
    """The scripts at the end of a page: plotly.js (the pinned ``bundle``), ``bgfdiPlot``
    (:data:`._script.PLOT_JS`; ``lazy``: each figure drawn when it comes near the viewport) and
    ``extra_js``, then the figures' calls (``bgfdiPlot("id", data, layout, config);``)."""
    flag = "window.bgfdiLazy = true;" if lazy else ""
    return ['<script type="text/javascript">', plotly_js(bundle), "</script>",
            f'<script type="text/javascript">{flag}{PLOT_JS}{extra_js}</script>',
            *(f'<script type="text/javascript">{c}</script>' for c in calls)]


def _wheel_note(diag: Diagnosis, wheel: str) -> str:
    mine = [a for a in diag.alarms if a.wheel == wheel]
    if not mine:
        return "<p>No alarm on this wheel.</p>"
    parts = []
    for rk in ("r1", "r2", "r3"):
        eps = [a for a in mine if a.residual == rk]
        if eps:
            first = min(eps, key=lambda a: a.start_s)
            parts.append(f"{rk}: {len(eps)} alarm(s), first raised at {first.start_s:.3f} s (onset "
                         f"{first.onset_s:.3f} s) → {esc(' '.join(first.candidates) or '—')}")
    return '<p class="alarm-note">' + "; ".join(parts) + "</p>"


def write_html_report(diag: Diagnosis, path: str | os.PathLike[str], **kw: Any) -> None:
    """Write :func:`render_html` of ``diag`` to ``path`` (UTF-8, atomically; deterministic bytes).

    ``kw``: the budgets of :func:`render_html`. On error nothing is left behind.
    """
    from bgfdi_cli._atomic import atomic_path

    text = render_html(diag, **kw)
    with atomic_path(Path(path)) as tmp:
        Path(tmp).write_text(text, encoding="utf-8", newline="\n")

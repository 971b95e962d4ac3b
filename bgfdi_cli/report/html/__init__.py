"""The zoomable HTML report of a diagnosis (``report.html``): a consumer of
:class:`~bgfdi_cli.diagnosis.Diagnosis`, like the PDF pages of :mod:`bgfdi_cli.report`.

* :func:`write_html_report` — one self-contained, offline file (plotly.js inlined), deterministic
  bytes; :func:`render_html` its text;
* :data:`HTML_FILE` — its name in an output folder;
* :func:`write_campaign_html` — the report of an evaluation campaign (``evaluate --html``) from
  its case rows and metrics document, :func:`render_campaign_html` its text.

The page holds the summary (verdict, conclusions, provenance, ground truth scored, alarm table),
one figure per wheel with r1, r2, r3 inside their ±a envelopes (zoom and hover; alarm spans,
onsets and ground-truth onsets marked) and the fault signature matrix with the observed
signature highlighted. Residuals are kept at several resolutions (docs/design.md, "HTML
report"): a min/max envelope of ~1000 bins drawn on opening, finer whole-log levels and raw
windows around the onsets swapped in by the page's script as the time axis is zoomed.
Names are imported on first use (PEP 562): plotly loads when a page is rendered.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bgfdi_cli._lazy import lazy_attributes

HTML_FILE = "report.html"

_WHERE = {
    "render_html": "_page",
    "write_html_report": "_page",
    "render_campaign_html": "_campaign",
    "write_campaign_html": "_campaign",
}

if TYPE_CHECKING:
    from bgfdi_cli.report.html._campaign import render_campaign_html, write_campaign_html
    from bgfdi_cli.report.html._page import render_html, write_html_report


__getattr__, __dir__ = lazy_attributes(__name__, _WHERE, globals())


__all__ = ["HTML_FILE", "render_campaign_html", "render_html", "write_campaign_html", "write_html_report"]

"""Reports and plots: consumers of result objects, which they only read (docs/design.md §7).

* :func:`write_report` — the PDF report of a :class:`~bgfdi_cli.diagnosis.Diagnosis`
  (``report.pdf``), :func:`report_pages` its pages; :func:`warm_up` loads what it imports;
* :func:`write_identify_report` — the PDF of an
  :class:`~bgfdi_cli.identification.IdentificationResult` (``bgfdi identify --report``);
* :func:`write_trajectory_plot` — inject's healthy and faulty vehicle paths
  (``bgfdi inject --trajectory-plot``, paper Figs. 10, 12, 14);
* the min/max downsampling of long signals (:data:`DEFAULT_BINS`, :func:`minmax_downsample`,
  :func:`max_downsample`, :func:`any_downsample`).

The diagnosis report's pages: (1) summary — log, verdict, the ground truth scored
(:func:`bgfdi_cli.diagnosis.score`), alarm table with candidates, unavailable residuals, masked
intervals, parameter source; (2–5) one page per wheel — r1, r2, r3 inside their ±a envelopes as
in the paper's Figs. 8–13, alarms shaded, masked spans hatched, fault onsets from the ground
truth; (6) alarm timeline of the twelve residuals; (7) fault signature matrix and the candidates
of each alarm; (8) the vehicle trajectory, when the pose or speed with heading/yaw rate allows.
One module per page (``_page_*``), the style once (``_style``: metadata, matplotlib settings,
colours, fonts), the binning in ``_binning`` and ``_downsample``.

Long logs are drawn from a min/max envelope per pixel column, so a 1,000,000-sample log draws
quickly and no spike is lost. Text is set in DejaVu Sans and DejaVu Sans Mono, embedded as
TrueType subsets; every page is A4 landscape. Every file is written atomically
and its bytes are deterministic (no dates in the metadata, fixed compression and hash salt).
Names are imported on first use (PEP 562): matplotlib loads when something is drawn.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bgfdi_cli._lazy import lazy_attributes

_WHERE = {
    "DEFAULT_BINS": "_downsample",
    "any_downsample": "_downsample",
    "max_downsample": "_downsample",
    "minmax_downsample": "_downsample",
    "write_evaluate_report": "_evaluate",
    "write_identify_report": "_identify",
    "report_pages": "_pdf",
    "warm_up": "_pdf",
    "write_report": "_pdf",
    "write_trajectory_plot": "_trajectory_plot",
}

if TYPE_CHECKING:
    from bgfdi_cli.report._downsample import DEFAULT_BINS, any_downsample, max_downsample, minmax_downsample
    from bgfdi_cli.report._evaluate import write_evaluate_report
    from bgfdi_cli.report._identify import write_identify_report
    from bgfdi_cli.report._pdf import report_pages, warm_up, write_report
    from bgfdi_cli.report._trajectory_plot import write_trajectory_plot


__getattr__, __dir__ = lazy_attributes(__name__, _WHERE, globals())


__all__ = [
    "DEFAULT_BINS",
    "any_downsample",
    "max_downsample",
    "minmax_downsample",
    "report_pages",
    "warm_up",
    "write_evaluate_report",
    "write_identify_report",
    "write_report",
    "write_trajectory_plot",
]

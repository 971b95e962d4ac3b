"""The PDF report of a diagnosis: its pages in order, written atomically with deterministic bytes.

Text is set in DejaVu, embedded as TrueType subsets (:mod:`._style`). The four wheel pages are
drawn on one reused figure (:class:`._page_wheel.WheelCanvas`).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from bgfdi_cli.report._downsample import DEFAULT_BINS

if TYPE_CHECKING:
    from collections.abc import Callable

    from matplotlib.figure import Figure

    from bgfdi_cli.diagnosis import Diagnosis


def _has_trajectory_page(diagnosis: Diagnosis, path_xy: object) -> bool:
    return path_xy is not None or "speed" in diagnosis.log.vehicle


def report_pages(diagnosis: Diagnosis) -> list[str]:
    """Names of the pages :func:`write_report` writes for ``diagnosis``, in order."""
    from bgfdi_cli.report._page_trajectory import trajectory

    pages = ["summary", "wheel fl", "wheel fr", "wheel rl", "wheel rr", "timeline", "fsm"]
    if _has_trajectory_page(diagnosis, trajectory(diagnosis)):
        pages.append("trajectory")
    return pages


def write_report(diagnosis: Diagnosis, path: str | os.PathLike[str], *, n_bins: int = DEFAULT_BINS) -> None:
    """Write the PDF report of ``diagnosis`` to ``path`` (atomically; deterministic bytes).

    Parameters
    ----------
    diagnosis : Diagnosis
        The result object (residuals and thresholds shape (n, 3, 4), alarms, log, FSM, ground truth).
    path : path-like
        Destination ``.pdf``; its folder is created. On error nothing is left behind.
    n_bins : int
        Pixel columns of the min/max downsampling of each time plot.
    """
    import matplotlib

    from bgfdi_cli._atomic import atomic_path
    from bgfdi_cli._spill import release
    from bgfdi_cli.report._fonts import lean_font_subsets
    from bgfdi_cli.report._style import PDF_METADATA, REPORT_RC

    with matplotlib.rc_context(REPORT_RC), lean_font_subsets():
        from matplotlib.backends.backend_pdf import PdfPages

        from bgfdi_cli.report import _page_fsm, _page_summary, _page_timeline, _page_trajectory, _page_wheel
        from bgfdi_cli.report._binning import bin_diagnosis
        from bgfdi_cli.report._draw import pin_empty_axis_labels

        path_xy = _page_trajectory.trajectory(diagnosis)
        binned = bin_diagnosis(diagnosis, n_bins)
        wheels = _page_wheel.WheelCanvas()  # one figure for the four wheel pages (axes and ticks made once)
        # each page maker takes reuse=False to draw on a figure of its own
        figures: list[Callable[[bool], Figure]] = [lambda reuse: _page_summary.page_summary(diagnosis, binned.peak)]
        figures += [lambda reuse, i=i: _page_wheel.page_wheel(diagnosis, i, binned, wheels if reuse else None)
                    for i in range(4)]
        figures += [lambda reuse: _page_timeline.page_timeline(diagnosis, binned),
                    lambda reuse: _page_fsm.page_fsm(diagnosis)]
        if _has_trajectory_page(diagnosis, path_xy):
            figures.append(lambda reuse: _page_trajectory.page_trajectory(diagnosis, path_xy, n_bins))
        with atomic_path(Path(path)) as tmp:
            with PdfPages(tmp, metadata=PDF_METADATA) as pdf:
                for make in figures:
                    # a character beyond DejaVu (CJK in a file name) is drawn as an empty box;
                    # matplotlib's warning about it is not for the user's terminal
                    with warnings.catch_warnings():
                        warnings.filterwarnings("ignore", message=r"Glyph \d+ .* missing from font",
                                                category=UserWarning)
                        pdf.savefig(pin_empty_axis_labels(make(True)))
                    # a streamed diagnosis's memory maps: the pages one page read leave the resident set
                    release(diagnosis.residuals, diagnosis.thresholds, diagnosis.masked, *diagnosis.log.vehicle.values())


def warm_up() -> None:
    """Import matplotlib's PDF backend and the report's pages (what :func:`write_report` imports
    on its first call), e.g. on a thread while the residuals are computed. No state that affects
    any output."""
    import matplotlib.backends.backend_pdf  # noqa: F401
    import matplotlib.figure  # noqa: F401

    from bgfdi_cli.report import _page_fsm, _page_summary, _page_timeline, _page_trajectory, _page_wheel  # noqa: F401

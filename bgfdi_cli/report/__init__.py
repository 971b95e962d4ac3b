"""The PDF report of a diagnosis (DESIGN §7 ``report.pdf``); reads result objects only.

Pages: (1) summary — log, verdict, alarm table with candidates, unavailable residuals, masked
intervals, parameter source; (2–5) one page per wheel — r1, r2, r3 inside their ±a envelopes as
in the paper's Figs. 8–13, alarms shaded, masked spans hatched, fault onsets from the ground
truth; (6) alarm timeline of the twelve residuals; (7) fault signature matrix and the candidates
of each alarm; (8) the vehicle trajectory, when the pose or speed with heading/yaw rate allows.

Long logs are drawn from a min/max envelope per pixel column (:mod:`._downsample`), so a
1,000,000-sample log draws quickly and no spike is lost. The file is written atomically and its
bytes are deterministic (no dates in the PDF metadata, fixed compression and hash salt).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from bgfdi_cli.report._downsample import DEFAULT_BINS, any_downsample, minmax_downsample

if TYPE_CHECKING:  # no import cycle with bgfdi_cli.diagnosis, which calls write_report
    from bgfdi_cli.diagnosis._result import Diagnosis

__all__ = ["DEFAULT_BINS", "any_downsample", "minmax_downsample", "report_pages", "write_report"]

_METADATA = {"Creator": "bgfdi", "Producer": "bgfdi", "CreationDate": None, "ModDate": None}
_RC = {
    "pdf.compression": 1,  # zlib level: 3× faster than 6 for ~15 % more bytes
    "pdf.fonttype": 3,
    "svg.hashsalt": "bgfdi",
    "path.simplify": True,
    "font.family": "DejaVu Sans",
    "axes.titlesize": 9,
    "axes.titley": 1.0,  # fixed title position: no tight-bbox search per axes (costly)
    "axes.labelsize": 8,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "legend.fontsize": 7,
}


def report_pages(diagnosis: Diagnosis) -> list[str]:
    """Names of the pages :func:`write_report` writes for ``diagnosis``, in order."""
    from bgfdi_cli.report._pages import trajectory

    pages = ["summary", "wheel fl", "wheel fr", "wheel rl", "wheel rr", "timeline", "fsm"]
    if trajectory(diagnosis) is not None or "speed" in diagnosis.log.vehicle:
        pages.append("trajectory")
    return pages


def write_report(diagnosis: Diagnosis, path: str | os.PathLike[str], *, n_bins: int = DEFAULT_BINS) -> None:
    """Write the PDF report of ``diagnosis`` to ``path`` (atomically; deterministic bytes).

    Parameters
    ----------
    diagnosis : Diagnosis
        The result object (residuals and thresholds shape (n, 3, 4), alarms, log, FSM).
    path : path-like
        Destination ``.pdf``; its folder is created. On error nothing is left behind.
    n_bins : int
        Pixel columns of the min/max downsampling of each time plot.
    """
    import matplotlib

    from bgfdi_cli._atomic import atomic_path

    with matplotlib.rc_context(_RC):
        from matplotlib.backends.backend_pdf import PdfPages

        from bgfdi_cli.report import _pages as P

        path_xy = P.trajectory(diagnosis)
        binned = P.bin_diagnosis(diagnosis, n_bins)
        figures = [lambda: P.page_summary(diagnosis)]
        wheels = P.WheelCanvas()  # one figure for the four wheel pages (axes and ticks made once)
        figures += [lambda i=i: P.page_wheel(diagnosis, i, binned, wheels) for i in range(4)]
        figures += [lambda: P.page_timeline(diagnosis, binned), lambda: P.page_fsm(diagnosis)]
        if path_xy is not None or "speed" in diagnosis.log.vehicle:
            figures.append(lambda: P.page_trajectory(diagnosis, path_xy, n_bins))
        with atomic_path(Path(path)) as tmp:
            with PdfPages(tmp, metadata=_METADATA) as pdf:
                for make in figures:
                    fig = make()
                    pdf.savefig(fig)

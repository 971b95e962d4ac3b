"""The PDF report of a diagnosis (DESIGN §7 ``report.pdf``); reads result objects only.

Pages: (1) summary — log, verdict, alarm table with candidates, unavailable residuals, masked
intervals, parameter source; (2–5) one page per wheel — r1, r2, r3 inside their ±a envelopes as
in the paper's Figs. 8–13, alarms shaded, masked spans hatched, fault onsets from the ground
truth; (6) alarm timeline of the twelve residuals; (7) fault signature matrix and the candidates
of each alarm; (8) the vehicle trajectory, when the pose or speed with heading/yaw rate allows.

Long logs are drawn from a min/max envelope per pixel column (:mod:`._downsample`), so a
1,000,000-sample log draws quickly and no spike is lost. Text is set in the PDF core fonts
(Helvetica, Courier; a page with a character they lack, outside cp1252, embeds DejaVu instead),
and the four wheel pages are drawn on one reused figure. The file is written atomically and its
bytes are deterministic (no dates in the PDF metadata, fixed compression and hash salt).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from bgfdi_cli.report._downsample import DEFAULT_BINS, any_downsample, minmax_downsample

if TYPE_CHECKING:  # no import cycle with bgfdi_cli.diagnosis, which calls write_report
    from collections.abc import Callable

    from matplotlib.figure import Figure

    from bgfdi_cli.diagnosis._result import Diagnosis

__all__ = ["DEFAULT_BINS", "any_downsample", "minmax_downsample", "report_pages", "write_report"]

_METADATA = {"Creator": "bgfdi", "Producer": "bgfdi", "CreationDate": None, "ModDate": None}
#: Text in the PDF core fonts (Helvetica, Courier: not embedded, drawn by the viewer) costs a
#: fraction of embedded DejaVu glyphs (no glyph layout, no Type 3 font). A page with a character
#: the core fonts lack (outside cp1252: e.g. θ, →, a non-Latin log path) is drawn again with
#: the embedded DejaVu fonts (:data:`_RC_EMBEDDED`), so every label renders.
_RC = {
    "pdf.compression": 1,  # zlib level: 3× faster than 6 for ~15 % more bytes
    "pdf.fonttype": 3,
    "pdf.use14corefonts": True,
    "svg.hashsalt": "bgfdi",
    "path.simplify": True,
    "font.family": "sans-serif",
    "font.sans-serif": ["Helvetica", "DejaVu Sans"],  # core font first, its embedded stand-in next
    "font.monospace": ["Courier", "DejaVu Sans Mono"],
    # the core fonts' regular weight is "Medium" (500): asking for it finds them without a warning
    "font.weight": "medium",
    "axes.titleweight": "medium",
    "axes.labelweight": "medium",
    "figure.titleweight": "medium",
    "figure.labelweight": "medium",
    "axes.unicode_minus": False,  # U+2212 is not in cp1252: tick labels use the ASCII hyphen-minus
    "axes.titlesize": 9,
    "axes.titley": 1.0,  # fixed title position: no tight-bbox search per axes (costly)
    "axes.labelsize": 8,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "legend.fontsize": 7,
}
#: the page is drawn again with these on top of :data:`_RC` when the core fonts lack a character
_RC_EMBEDDED = {
    "pdf.use14corefonts": False,
    "axes.unicode_minus": True,
    **{k: "normal" for k in ("font.weight", "axes.titleweight", "axes.labelweight", "figure.titleweight",
                             "figure.labelweight")},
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
        wheels = P.WheelCanvas()  # one figure for the four wheel pages (axes and ticks made once)
        # each page maker takes reuse=False to draw on a figure of its own (see _RC_EMBEDDED)
        figures: list[Callable[[bool], Figure]] = [lambda reuse: P.page_summary(diagnosis)]
        figures += [lambda reuse, i=i: P.page_wheel(diagnosis, i, binned, wheels if reuse else None)
                    for i in range(4)]
        figures += [lambda reuse: P.page_timeline(diagnosis, binned), lambda reuse: P.page_fsm(diagnosis)]
        if path_xy is not None or "speed" in diagnosis.log.vehicle:
            figures.append(lambda reuse: P.page_trajectory(diagnosis, path_xy, n_bins))
        with atomic_path(Path(path)) as tmp:
            with PdfPages(tmp, metadata=_METADATA) as pdf:
                for make in figures:
                    fig = make(True)
                    if P.core_fonts_suffice(fig):
                        pdf.savefig(fig)
                        continue
                    # beyond DejaVu too (CJK in a file name): such a character is drawn as an
                    # empty box; matplotlib's warning about it is not for the user's terminal
                    with matplotlib.rc_context(_RC_EMBEDDED), warnings.catch_warnings():
                        warnings.filterwarnings("ignore", message=r"Glyph \d+ .* missing from font",
                                                category=UserWarning)
                        pdf.savefig(make(False))

"""The style of bgfdi's PDFs, once: metadata, matplotlib settings, page sizes, colours, fonts.

Three documents use it: the diagnosis report (:data:`REPORT_RC`), the identification report
(:data:`IDENTIFY_RC`) and inject's trajectory plot (:data:`TRAJECTORY_RC`). All are set in
DejaVu Sans / DejaVu Sans Mono (shipped with matplotlib, so the same on every machine),
embedded as TrueType subsets (``pdf.fonttype`` 42): the page shows the glyphs it was laid out
with, whatever fonts the viewer has. No dates in the metadata: identical inputs give identical
bytes.
"""

from __future__ import annotations

from typing import Any

#: PDF metadata of every document: no dates, so identical inputs give identical bytes
PDF_METADATA: dict[str, Any] = {"Creator": "bgfdi", "Producer": "bgfdi", "CreationDate": None, "ModDate": None}
#: metadata of the other formats of the trajectory plot (no software version, no date)
PNG_METADATA: dict[str, Any] = {"Software": None}
SVG_METADATA: dict[str, Any] = {"Date": None, "Creator": "bgfdi"}

#: page sizes [in]: every PDF page is A4 landscape
A4_LANDSCAPE = (11.69, 8.27)
TRAJECTORY_SIZE = A4_LANDSCAPE
TRAJECTORY_DPI = 150  # raster formats (png)

#: settings every document shares: embedded DejaVu, fixed hash salt, one font size scale
BASE_RC: dict[str, Any] = {
    "pdf.compression": 6,
    "pdf.fonttype": 42,  # TrueType subsets embedded (FontFile2), not Type 3 nor viewer fonts
    # matplotlib's PDF backend sizes its font subsets by ps.fonttype: with 3 (the default) every
    # character beyond code 255 (−, —, ±, σ) goes into a second embedded copy of its font
    "ps.fonttype": 42,
    "pdf.use14corefonts": False,
    "svg.hashsalt": "bgfdi",
    "path.simplify": True,
    "font.family": "sans-serif",
    "font.sans-serif": ["DejaVu Sans"],
    "font.monospace": ["DejaVu Sans Mono"],
    "font.weight": "normal",
    "axes.unicode_minus": True,
    "axes.titlesize": 9,
    "axes.titley": 1.0,  # fixed title position: no tight-bbox search per axes (costly)
    "axes.labelsize": 8,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "legend.fontsize": 7,
}

# -- the diagnosis report -----------------------------------------------------------------------
REPORT_RC: dict[str, Any] = dict(BASE_RC)
PAGE_SIZE = A4_LANDSCAPE
MONO: dict[str, Any] = {"family": "monospace", "size": 7.5}  # DejaVu Sans Mono
#: residual, envelope, alarm, masked, ground truth
C_RES, C_ENV, C_ALARM, C_MASK, C_TRUTH = "#1f4e9c", "#d98c1f", "#d62728", "#9a9a9a", "#2ca02c"
NICE_STEPS = [1, 2, 2.5, 5, 10]  # tick steps (as matplotlib's AutoLocator)

# -- the identification report and the trajectory plot -------------------------------------------
IDENTIFY_RC: dict[str, Any] = {**BASE_RC, "axes.titlesize": 8, "axes.labelsize": 7, "xtick.labelsize": 6,
                               "ytick.labelsize": 6, "legend.fontsize": 6}
TRAJECTORY_RC: dict[str, Any] = dict(BASE_RC)

"""Drawing helpers the report's pages share: number format, axes with the page's font weight,
rectangles as one collection, monospaced text blocks."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from bgfdi_cli.report._style import MONO

if TYPE_CHECKING:
    from matplotlib.figure import Figure

_T = TypeVar("_T")


def fmt(v: float | None, nd: int = 3) -> str:
    """``v`` with ``nd`` decimals; ``—`` for None or a non-finite value."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{nd}f}"


def axes(make: Callable[[], _T]) -> _T:
    """Axes made by ``make()`` with the font weight "normal", their offset and tick label texts
    then given the page's weight.

    A new axis's ScalarFormatter looks up a TrueType font with the current weight (a check for
    cmr10); DejaVu has no "medium" weight (see
    :data:`bgfdi_cli.report._style.REPORT_RC`), and matplotlib would log a warning for it.
    """
    import matplotlib

    weight = matplotlib.rcParams["font.weight"]
    with matplotlib.rc_context({"font.weight": "normal"}):
        made = make()
    for ax in np.atleast_1d(made).ravel():
        for axis in (ax.xaxis, ax.yaxis):
            axis.offsetText.set_fontweight(weight)
            # ticks made so far (sharex made some); later ones copy the first one's label font
            for tick in (*vars(axis).get("majorTicks", ()), *vars(axis).get("minorTicks", ())):
                tick.label1.set_fontweight(weight)
                tick.label2.set_fontweight(weight)
    return made


def rectangles(rects: Sequence[tuple[float, float, float, float]], **style: Any) -> Any:
    """One PolyCollection of the rectangles (x, width, y, height), in data coordinates."""
    from matplotlib.collections import PolyCollection

    verts = [((x, y), (x, y + h), (x + w, y + h), (x + w, y)) for x, w, y, h in rects]
    return PolyCollection(verts, **style)


def text_block(fig: Figure, x: float, y: float, lines: Sequence[str], **kw: Any) -> None:
    """Monospaced lines, the first one's top at (x, y), one text per line on baselines 1.2 em
    apart (DejaVu Sans Mono: 0.76 em ascent plus half its 0.2 em line gap above the first baseline, 1.2 em pitch)."""
    font = {**MONO, **kw.pop("font", {})}
    em = font["size"] / (72.0 * fig.get_figheight())  # one em as a fraction of the page height
    for i, line in enumerate(lines):
        if line:
            fig.text(x, y - (0.86 + 1.2 * i) * em, line, va="baseline", ha="left", fontdict=font, **kw)


def pin_empty_axis_labels(fig: Figure) -> Figure:
    """``fig`` with the axis labels that have no text pinned where they are, so that drawing
    the page does not place them.

    matplotlib moves every axis label clear of its tick labels when the axis is drawn, which
    lays the ticks out a second time (the tick labels' extents); for an empty label that
    changes nothing on the page (the insets, the upper panels of shared time axes), so the
    page's bytes are the same without it.
    """
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if not axis.label.get_text():
                axis.set_label_coords(*axis.label.get_position(), transform=axis.label.get_transform())
    return fig

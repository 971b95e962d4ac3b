"""Labels placed on levels so that no two on one level overlap: widths measured from the glyphs
(DejaVu's advances, as the PDF sets them), positions in points along a line."""

from __future__ import annotations

from collections.abc import Sequence


def text_width_pt(text: str, size: float) -> float:
    """Width [pt] of ``text`` set in the current sans-serif font at ``size`` pt."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextToPath

    w, _h, _d = TextToPath().get_text_width_height_descent(text, FontProperties(size=size), ismath=False)
    return float(w)


def levels(starts_pt: Sequence[float], widths_pt: Sequence[float], gap_pt: float = 3.0) -> list[int]:
    """Level (0, 1, …) of each label spanning ``[start, start + width]`` [pt]: the lowest level
    whose labels all end ``gap_pt`` before this one begins (labels taken left to right, ties by
    their index), so labels on one level never overlap."""
    order = sorted(range(len(starts_pt)), key=lambda i: (starts_pt[i], i))
    ends: list[float] = []  # right edge of the last label on each level
    out = [0] * len(starts_pt)
    for i in order:
        a = float(starts_pt[i])
        lev = next((k for k, end in enumerate(ends) if end + gap_pt <= a), len(ends))
        if lev == len(ends):
            ends.append(-float("inf"))
        ends[lev] = a + float(widths_pt[i])
        out[i] = lev
    return out

"""Font subsets for the PDFs without the OpenType layout tables, which no PDF viewer reads.

matplotlib embeds each font as a TrueType subset (``pdf.fonttype`` 42) made by fontTools'
subsetter from the whole font file. With the layout tables kept, most of that time goes into
subsetting GSUB, GPOS and GDEF (DejaVu Sans: ~0.07 of ~0.1 s per font): the glyph
substitutions and kerning that text layout has already applied when the page was laid out. A
PDF viewer draws each glyph at the position written in the page and never shapes text again,
so the embedded subset does not need them: :func:`lean_font_subsets` drops them, and the pages
show the same glyphs at the same places.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: OpenType layout tables: shaping data, used when text is laid out, not when a PDF is drawn
LAYOUT_TABLES = ("GSUB", "GPOS", "GDEF")

_LOCK = threading.Lock()
#: how many callers are inside lean_font_subsets, and the loader it replaced (while any is)
_STATE: dict[str, Any] = {"depth": 0}


@contextmanager
def lean_font_subsets() -> Iterator[None]:
    """While active, the fonts matplotlib's PDF backend subsets are loaded without
    :data:`LAYOUT_TABLES` (fontTools' ``subset.load_font``, which the backend calls).

    Other matplotlib versions that subset another way are left as they are. Re-entrant and
    safe with threads: the first caller installs the loader, the last one removes it.
    """
    from fontTools import subset

    with _LOCK:
        _STATE["depth"] += 1
        if _STATE["depth"] == 1:
            _STATE["original"] = subset.load_font
            subset.load_font = _loader(subset.load_font)
    try:
        yield
    finally:
        with _LOCK:
            _STATE["depth"] -= 1
            if _STATE["depth"] == 0:
                subset.load_font = _STATE.pop("original")


def _loader(load_font: Any) -> Any:
    def load_without_layout(*args: Any, **kwargs: Any) -> Any:
        font = load_font(*args, **kwargs)
        for tag in LAYOUT_TABLES:
            if tag in font:
                del font[tag]
        return font

    return load_without_layout

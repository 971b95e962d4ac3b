"""The PDFs' embedded fonts: TrueType subsets without the layout tables, one copy per font; the
wheel pages' insets: the residual's every extreme drawn around its first alarm."""

from __future__ import annotations

import re
import zlib

import numpy as np
from _support.diagnoses import synthetic_diagnosis

from bgfdi_cli.report import _binning, _page_wheel, write_report
from bgfdi_cli.report._fonts import LAYOUT_TABLES, lean_font_subsets


def _font_programs(pdf: bytes) -> list[bytes]:
    """The FontFile2 streams of a PDF (matplotlib writes them Flate-compressed, with /Length1)."""
    out = []
    for m in re.finditer(rb"<<([^>]*?/Length1[^>]*?)>>\s*stream\r?\n", pdf):
        length = int(re.search(rb"/Length (\d+)", m.group(1)).group(1))
        body = pdf[m.end():m.end() + length]
        out.append(zlib.decompress(body) if b"/FlateDecode" in m.group(1) else body)
    return out


def test_embedded_subsets_have_no_layout_tables_and_keep_their_glyphs(tmp_path):
    import io

    from fontTools.ttLib import TTFont

    d = synthetic_diagnosis(3000)
    out = tmp_path / "r.pdf"
    write_report(d, out)
    data = out.read_bytes()
    programs = _font_programs(data)
    assert len(programs) == data.count(b"/FontFile2") >= 3
    for prog in programs:
        font = TTFont(io.BytesIO(prog))
        assert not set(LAYOUT_TABLES) & set(font.keys()), sorted(font.keys())
        assert {"glyf", "loca", "head", "hmtx"} <= set(font.keys())
        assert len(font.getGlyphOrder()) > 1  # the subset kept the page's glyphs, not .notdef only
    # the text is still mapped back to Unicode: the title and a wheel name are in the ToUnicode maps
    names = {f.split(b"+")[-1] for f in re.findall(rb"/BaseFont /([A-Za-z0-9+-]+)", data)}
    assert names <= {b"DejaVuSans", b"DejaVuSans-Bold", b"DejaVuSansMono"}
    # one embedded copy per font for the characters beyond Latin-1 (−, —): DejaVu Sans Mono has
    # no ligature, so a second copy of it could only come from a split by character code
    mono = re.findall(rb"/FontName /[A-Z]{6}\+DejaVuSansMono\b", data)
    assert len(mono) == 1


def test_lean_subsets_restore_the_loader_and_nest():
    from fontTools import subset

    original = subset.load_font
    with lean_font_subsets():
        patched = subset.load_font
        assert patched is not original
        with lean_font_subsets():
            assert subset.load_font is patched
        assert subset.load_font is patched
    assert subset.load_font is original
    try:
        with lean_font_subsets():
            raise KeyError("boom")
    except KeyError:
        pass
    assert subset.load_font is original


def test_inset_envelope_holds_every_extreme_of_the_window():
    """The inset around the first alarm is a min/max envelope: the largest and smallest sample
    of the residual in its window are on the drawn line, at most INSET_BINS columns."""
    import matplotlib

    from bgfdi_cli.report._style import REPORT_RC

    d = synthetic_diagnosis(20_000)  # wheel rl: an alarm
    w = 2
    alarms = [a for a in d.alarms if a.wheel == "rl"]
    assert alarms
    with matplotlib.rc_context(REPORT_RC):
        fig = _page_wheel.page_wheel(d, w, _binning.bin_diagnosis(d))
    insets = fig.axes[3:]
    for k, ax in enumerate(insets):
        lines = [ln for ln in ax.get_lines() if np.size(ln.get_xdata()) > 2]
        if not lines:
            continue
        x, y = (np.asarray(v, float) for v in lines[0].get_data())
        assert x.size <= 2 * _page_wheel.INSET_BINS
        t0, t1 = ax.get_xlim()
        t = d.time
        sel = (t >= t0) & (t <= t1)
        r = d.residuals[sel, k, w]
        assert np.nanmax(y) == np.nanmax(r) and np.nanmin(y) == np.nanmin(r)

"""The PDF report's pages as a reader sees them: conclusions in words, fonts embedded, the same
bytes twice, every text inside its page."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
from _support.diagnoses import synthetic_diagnosis

from bgfdi_cli.report import _page_summary, write_report


def test_conclusion_names_residual_wheel_time_and_how_far_outside():
    d = synthetic_diagnosis(3000)
    said = _page_summary.conclusions(d)
    assert len(said) == len(d.alarms)
    first = min(d.alarms, key=lambda a: a.start_s)
    assert said[0].startswith(f"{first.residual}_{first.wheel} (")
    assert f"alarm at {first.start_s:.2f} s" in said[0] and f"peak {first.peak_ratio:.1f}×" in said[0]
    healthy = synthetic_diagnosis(3000, alarms=False, truth=False)
    assert _page_summary.conclusions(healthy)[0].startswith("No alarm")


def test_more_alarms_than_room_say_how_many_more():
    d = synthetic_diagnosis(3000)
    many = tuple(dataclasses.replace(d.alarms[0], start_s=float(k)) for k in range(11))
    said = _page_summary.conclusions(dataclasses.replace(d, alarms=many))
    assert len(said) == _page_summary.MAX_CONCLUSIONS + 1
    assert said[-1].startswith(f"+{11 - _page_summary.MAX_CONCLUSIONS} more")


def test_peak_ratios_leave_out_masked_samples():
    d = synthetic_diagnosis(3000)
    d.residuals[:10, 1, 0] = 100.0
    d.masked[:10, 1, 0] = True
    q = _page_summary.peak_ratios(d)
    ratio = np.abs(d.residuals[10:, 1, 0]) / d.thresholds[10:, 1, 0]
    assert q[1, 0] == ratio.max() and q[0, 2] > 1.0  # r1_rl out of its envelope


def test_report_deterministic_with_embedded_fonts(tmp_path):
    d = synthetic_diagnosis(3000)
    write_report(d, tmp_path / "a.pdf")
    write_report(d, tmp_path / "b.pdf")
    data = (tmp_path / "a.pdf").read_bytes()
    assert data == (tmp_path / "b.pdf").read_bytes()
    assert len(re.findall(rb"/Type\s*/Page\b", data)) == 8
    assert b"/FontFile2" in data and b"/Type3" not in data


def _texts_outside(fig) -> list[str]:
    """What of ``fig`` is drawn outside the page (1 px slack): each visible axes with its tick
    labels, title and labels (its tight bounding box), each figure text and legend."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    renderer = fig.canvas.get_renderer()
    fig.draw(renderer)  # ticks and their labels exist once drawn
    page = fig.bbox

    def outside(bb) -> bool:
        return bb.x0 < page.x0 - 1 or bb.x1 > page.x1 + 1 or bb.y0 < page.y0 - 1 or bb.y1 > page.y1 + 1

    out = [f"axes {ax.get_title(loc='left') or ax.get_ylabel()}" for ax in fig.axes
           if ax.get_visible() and outside(ax.get_tightbbox(renderer))]
    out += [t.get_text() for t in fig.texts if t.get_visible() and t.get_text().strip()
            and outside(t.get_window_extent(renderer))]
    out += ["legend" for leg in fig.legends if leg.get_visible() and outside(leg.get_window_extent(renderer))]
    return out


def test_no_text_runs_outside_its_page():
    import matplotlib

    from bgfdi_cli.report import _binning, _page_fsm, _page_timeline, _page_trajectory, _page_wheel
    from bgfdi_cli.report._style import REPORT_RC

    d = synthetic_diagnosis(4000)
    long_path = "/data/" + "very_long_folder_name/" * 12 + "drive.csv"
    d = dataclasses.replace(d, log=dataclasses.replace(
        d.log, provenance=dataclasses.replace(d.log.provenance, path=long_path)))
    with matplotlib.rc_context(REPORT_RC):
        b = _binning.bin_diagnosis(d)
        pages = [_page_summary.page_summary(d), *(_page_wheel.page_wheel(d, i, b) for i in range(4)),
                 _page_timeline.page_timeline(d, b), _page_fsm.page_fsm(d)]
        xy = _page_trajectory.trajectory(d)
        pages.append(_page_trajectory.page_trajectory(d, xy, 1200))
        for k, fig in enumerate(pages):
            assert _texts_outside(fig) == [], k


def test_fsm_page_marks_the_observed_signature_and_frames_the_candidates():
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Rectangle

    from bgfdi_cli import WHEELS
    from bgfdi_cli.model import RESIDUALS
    from bgfdi_cli.report import _page_fsm
    from bgfdi_cli.report._style import C_ALARM

    d = synthetic_diagnosis(3000)
    ax = _page_fsm.page_fsm(d).axes[0]
    rects = [p for p in ax.patches if isinstance(p, Rectangle)]
    filled = sorted(int(round(p.get_x() + 0.5)) for p in rects if p.get_facecolor() == to_rgba(C_ALARM))
    cols = [f"{rk}_{w}" for w in WHEELS for rk in RESIDUALS]
    assert filled == sorted(cols.index(f"{a.residual}_{a.wheel}") for a in d.alarms)
    framed = [p for p in rects if p.get_facecolor()[3] == 0]
    assert len(framed) == len({c for a in d.alarms for c in a.candidates})  # one frame per candidate
    healthy = _page_fsm.page_fsm(synthetic_diagnosis(3000, alarms=False, truth=False))
    assert not healthy.axes[0].patches and any("no alarm" in t.get_text() for t in healthy.texts)

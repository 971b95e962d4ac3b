"""Where the report's pages put things: ground-truth labels that do not overlap, the trajectory
page's panels."""

from __future__ import annotations

import dataclasses
import itertools

from _support.diagnoses import ground_truth, synthetic_diagnosis, truth_fault


def _close_faults(n: int = 20_000):
    """A 100 s diagnosis with three faults starting within one second (and one late, near the end)."""
    d = synthetic_diagnosis(n)
    gt = ground_truth(truth_fault("rho_rl", 50.0), truth_fault("current_fr", 50.5),
                      truth_fault("R_fl", 50.8), truth_fault("voltage_rr", 99.0), span=(0.0, 100.0))
    return dataclasses.replace(d, ground_truth=gt)


def _extents(fig, gid: str):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    renderer = fig.canvas.get_renderer()
    fig.draw(renderer)
    return [t.get_window_extent(renderer) for ax in fig.axes for t in ax.texts if t.get_gid() == gid], fig.bbox


def test_truth_labels_of_faults_starting_close_together_do_not_overlap():
    import matplotlib

    from bgfdi_cli.report import _binning, _page_timeline
    from bgfdi_cli.report._style import REPORT_RC

    d = _close_faults()
    with matplotlib.rc_context(REPORT_RC):
        fig = _page_timeline.page_timeline(d, _binning.bin_diagnosis(d))
        for gid in ("truth label", "onset label"):
            boxes, page = _extents(fig, gid)
            assert len(boxes) == 4, gid
            for a, b in itertools.combinations(boxes, 2):
                assert not a.overlaps(b), (gid, a, b)
            assert all(page.x0 <= bb.x0 and bb.x1 <= page.x1 and bb.y1 <= page.y1 for bb in boxes), gid
        # four faults active together: four truth lanes
        ticks = [t.get_text() for t in fig.axes[0].get_yticklabels()]
        assert ticks[-4:] == ["truth", "", "", ""] and len(ticks) == 16


def test_one_truth_lane_when_the_faults_are_apart():
    import matplotlib

    from bgfdi_cli.report import _binning, _page_timeline
    from bgfdi_cli.report._style import REPORT_RC

    d = synthetic_diagnosis(20_000)
    d = dataclasses.replace(d, ground_truth=ground_truth(truth_fault("rho_rl", 20.0, end_s=40.0),
                                                           truth_fault("R_fl", 60.0)))
    with matplotlib.rc_context(REPORT_RC):
        fig = _page_timeline.page_timeline(d, _binning.bin_diagnosis(d))
    ticks = [t.get_text() for t in fig.axes[0].get_yticklabels()]
    assert ticks[-1] == "truth" and len(ticks) == 13

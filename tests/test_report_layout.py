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


def _straight_drift(n: int = 20_000):
    """A straight 360 m drive along x; after 50 s (two fault onsets half a second apart) the
    vehicle drifts 4.3 m to the left."""
    import numpy as np

    d = synthetic_diagnosis(n)
    t = d.time
    x = -180.0 + 3.6 * t
    y = np.where(t < 50.0, 0.0, 4.3 * ((t - 50.0) / 50.0) ** 2)
    gt = ground_truth(truth_fault("rho_rl", 50.0), truth_fault("current_fr", 50.5), span=(0.0, 100.0))
    veh = {"speed": np.full(n, 3.6), "x": x, "y": y}
    return dataclasses.replace(d, ground_truth=gt, log=dataclasses.replace(d.log, vehicle=veh))


def test_trajectory_page_has_path_deviation_heading_and_speed_panels():
    import matplotlib
    import numpy as np

    from bgfdi_cli.report import _page_trajectory
    from bgfdi_cli.report._style import REPORT_RC

    d = _straight_drift()
    with matplotlib.rc_context(REPORT_RC):
        fig = _page_trajectory.page_trajectory(d, _page_trajectory.trajectory(d), 1200)
        path_ax, dev_ax, psi_ax, v_ax = fig.axes
        assert [a.get_ylabel() for a in fig.axes] == ["y [m]", "lateral deviation [m]", "heading [°]", "speed [m/s]"]
        legend = [t.get_text() for t in path_ax.get_legend().get_texts()]
        assert legend[:2] == ["healthy (before the rho_rl onset)", "faulty (after it)"]
        # not equal aspect: the 4.3 m drift spans most of the path's height
        lo, hi = path_ax.get_ylim()
        assert path_ax.get_aspect() == "auto" and hi - lo < 5.0
        # the deviation is measured from the healthy course: it is y itself here
        dev, how = _page_trajectory.lateral_deviation(d.log.vehicle["x"], d.log.vehicle["y"], d.time, 50.0)
        np.testing.assert_allclose(dev, d.log.vehicle["y"], atol=1e-9)
        assert "healthy course" in how and "healthy course" in dev_ax.get_title(loc="left")
        assert max(np.max(line.get_ydata()) for line in dev_ax.get_lines() if len(line.get_ydata()) > 2) > 4.2
        psi, _ = _page_trajectory.heading(d, _page_trajectory.trajectory(d))
        assert abs(psi[0]) < 1e-9 and 0.03 < psi[-1] < 0.06  # drifting left: atan(2·4.3/180) ≈ 0.048 rad


def test_trajectory_markers_do_not_overlap():
    import itertools

    import matplotlib
    import numpy as np

    from bgfdi_cli.report import _page_trajectory
    from bgfdi_cli.report._style import REPORT_RC

    d = _straight_drift()
    with matplotlib.rc_context(REPORT_RC):
        fig = _page_trajectory.page_trajectory(d, _page_trajectory.trajectory(d), 1200)
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig)
        fig.draw(fig.canvas.get_renderer())
        ax = fig.axes[0]
        marks = [ln for ln in ax.get_lines() if ln.get_gid() == "event marker"]
        pts = [ax.transData.transform((ln.get_xdata()[0], ln.get_ydata()[0])) for ln in marks]
    # onsets at 50 and 50.5 s share one marker; r2_fl at 20 s and r1_rl at 60.2 s get their own
    assert len(marks) == 3
    pt = 72.0 / fig.dpi
    for a, b in itertools.combinations(pts, 2):
        assert np.hypot(*(a - b)) * pt >= 12.0
    key = [t.get_text() for t in fig.texts if t.get_text().startswith(("1:", "2:", "3:"))]
    assert any("rho_rl onset 50.00 s, current_fr onset 50.50 s" in k for k in key)

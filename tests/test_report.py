"""The PDF report: pages, determinism, atomicity; min/max downsampling keeps every spike."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from _support.diagnoses import ground_truth, synthetic_diagnosis, truth_fault

from bgfdi_cli.diagnosis import score
from bgfdi_cli.report import (
    _binning,
    _marks,
    _page_fsm,
    _page_summary,
    _page_timeline,
    _page_trajectory,
    _page_wheel,
    report_pages,
    write_report,
)
from bgfdi_cli.report._downsample import (
    any_downsample,
    decimate_path,
    interleave,
    max_downsample,
    minmax_downsample,
    runs,
)
from bgfdi_cli.report._style import PDF_METADATA, REPORT_RC


def _page_count(pdf: bytes) -> int:
    return len(re.findall(rb"/Type\s*/Page\b(?!s)", pdf))


# -- downsampling ------------------------------------------------------------------------------
def test_single_sample_spike_survives_1m_rows():
    rng = np.random.default_rng(7)
    n = 1_000_003  # not a multiple of the bin size: a shorter last bin
    y = rng.normal(0.0, 1.0, n)
    t = np.arange(n) * 1e-3
    for idx in (0, 123_457, n - 1):
        z = y.copy()
        z[idx] = 50.0
        z[(idx + 500_000) % n] = -60.0
        t_bin, lo, hi = minmax_downsample(t, z, 1500)
        assert t_bin.shape == lo.shape == hi.shape and t_bin.size <= 1500
        k = -(-n // 1500)
        assert hi[idx // k] == 50.0 and hi.max() == 50.0
        assert lo[((idx + 500_000) % n) // k] == -60.0 and lo.min() == -60.0


def test_downsampling_exact_per_bin_against_loop_oracle():
    rng = np.random.default_rng(3)
    n, bins = 10_007, 97
    y = rng.normal(size=(n, 3, 4))
    y[:, 2, 1] = np.nan  # an unavailable residual
    y[500:520, 0, 0] = np.nan  # a gap
    t = np.linspace(0.0, 10.0, n)
    t_bin, lo, hi = minmax_downsample(t, y, bins)
    k = -(-n // bins)
    assert lo.shape == (t_bin.size, 3, 4)
    for b in range(t_bin.size):  # oracle: plain slicing per bin
        blk = y[b * k:(b + 1) * k]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # the all-NaN column
            want_lo, want_hi = np.nanmin(blk, axis=0), np.nanmax(blk, axis=0)
        np.testing.assert_array_equal(lo[b], want_lo)  # NaN where the whole bin is NaN
        np.testing.assert_array_equal(hi[b], want_hi)
        assert t_bin[b] == t[b * k]
    assert np.isnan(lo[:, 2, 1]).all()
    np.testing.assert_array_equal(max_downsample(y, bins), hi)
    assert np.nanmax(hi[:, 0, 0]) == np.nanmax(y[:, 0, 0])


def test_short_inputs_pass_through():
    t = np.arange(10.0)
    y = np.arange(10.0) ** 2
    t_bin, lo, hi = minmax_downsample(t, y, 1500)
    np.testing.assert_array_equal(lo, y)
    np.testing.assert_array_equal(hi, y)
    e = minmax_downsample(np.empty(0), np.empty((0, 3)), 10)
    assert e[1].shape == (0, 3)
    with pytest.raises(ValueError):
        minmax_downsample(t, y[:5])


def test_any_downsample_runs_interleave_decimate():
    m = np.zeros(1001, dtype=bool)
    m[333] = True  # a one-sample mask survives
    b = any_downsample(m, 100)
    assert b.sum() == 1 and b[333 // 11]
    lo, hi = runs(np.array([1, 1, 0, 0, 1, 0, 1], dtype=bool))
    assert lo.tolist() == [0, 4, 6] and hi.tolist() == [2, 5, 7]
    x, y = interleave(np.array([0.0, 1.0, 2.0]), np.array([-1.0, -2, -3]), np.array([1.0, 2, 3]), 3.0)
    assert x.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0, 2.5] and y.tolist() == [-1, 1, -2, 2, -3, 3]
    px, py = decimate_path(np.arange(10_001.0), np.arange(10_001.0), 1000)
    assert px.size <= 1002 and px[0] == 0 and px[-1] == 10_000


# -- ground truth, trajectory, patterns --------------------------------------------------------
def test_truth_onsets_sorted_with_their_wheel():
    assert _marks.truth_onsets(None) == []
    gt = ground_truth(truth_fault("fe_fl", 58.0), truth_fault("speed", 70.0), truth_fault("R_rl", 50))
    assert _marks.truth_onsets(gt) == [("R_rl", 50.0, "rl"), ("fe_fl", 58.0, "fl"), ("speed", 70.0, None)]


def test_dead_reckoning_circle():
    d = synthetic_diagnosis(4000, rate_hz=100.0, pose="yaw")
    v = d.log.vehicle["speed"]
    assert "x" not in d.log.vehicle
    x, y, how = _page_trajectory.trajectory(d)
    assert "yaw rate" in how
    # oracle: integrate the same ODE (docs/design.md §2) with a much finer step using the exact psi = r·t
    t = d.time
    psi = 0.05 * t
    fine = np.linspace(0, t[-1], 40 * t.size)
    vf = np.interp(fine, t, v)
    xf = np.concatenate([[0], np.cumsum(0.5 * (vf[1:] * np.cos(0.05 * fine[1:]) + vf[:-1] * np.cos(0.05 * fine[:-1]))
                                    * np.diff(fine))])
    np.testing.assert_allclose(x[-1], xf[-1], atol=2e-3)
    assert abs(np.arctan2(np.diff(y), np.diff(x))[-1] - ((psi[-1] + np.pi) % (2 * np.pi) - np.pi)) < 1e-2
    assert _page_trajectory.trajectory(synthetic_diagnosis(100, pose="none")) is None


def test_alarm_patterns_name_candidates():
    d = synthetic_diagnosis(2000)
    pats = _page_fsm.alarm_patterns(d)
    assert pats == [(("r2_fl",), ("Je_fl", "fe_fl"), 1, d.alarms[1].start_s),
                    (("r1_rl",), ("L_rl", "R_rl", "voltage_rl"), 1, d.alarms[0].start_s)]


# -- the PDF -----------------------------------------------------------------------------------
def test_report_pages_deterministic_and_atomic(tmp_path, monkeypatch):
    d = synthetic_diagnosis(20_000)
    a, b = tmp_path / "a" / "report.pdf", tmp_path / "report.pdf"
    write_report(d, a)
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1234567890")
    write_report(d, b)
    data = a.read_bytes()
    assert data.startswith(b"%PDF")
    assert data == b.read_bytes()  # byte-identical, whatever SOURCE_DATE_EPOCH says
    assert _page_count(data) == 8 == len(report_pages(d))
    assert b"CreationDate" not in data and b"/Producer (bgfdi)" in data
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["report.pdf", "report.pdf"]


def test_no_file_left_on_error(tmp_path, monkeypatch):
    d = synthetic_diagnosis(2000)
    out = tmp_path / "report.pdf"

    def boom(*args, **kwargs):
        raise RuntimeError("drawing failed")

    monkeypatch.setattr(_page_wheel, "page_wheel", boom)  # fails after the summary page was written
    with pytest.raises(RuntimeError):
        write_report(d, out)
    assert list(tmp_path.iterdir()) == []
    out.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        write_report(d, out)
    assert out.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["report.pdf"]


@pytest.mark.parametrize(("pose", "speed", "pages"), [("none", True, 8), ("none", False, 7), ("yaw", True, 8)])
def test_pages_depend_on_pose_and_speed(tmp_path, pose, speed, pages):
    d = synthetic_diagnosis(3000, pose=pose, speed=speed, alarms=speed, truth=not speed)
    out = tmp_path / "r.pdf"
    write_report(d, out)
    assert _page_count(out.read_bytes()) == pages == len(report_pages(d))


def test_healthy_log_without_truth(tmp_path):
    d = synthetic_diagnosis(3000, alarms=False, truth=False)
    assert d.verdict == "healthy" and _page_fsm.alarm_patterns(d) == []
    write_report(d, tmp_path / "r.pdf")
    assert _page_count((tmp_path / "r.pdf").read_bytes()) == 8


def test_wheel_page_limits_ignore_masked_edges_and_mark_clipped_spikes():
    d = synthetic_diagnosis(50_000, alarms=False, truth=False)
    d.residuals[:100, 1, 0] = 1e4  # differentiator edge transient, inside the masked edge
    d.residuals[30_000, 2, 0] = 7.5  # a one-sample spike in the valid part
    fig = _page_wheel.page_wheel(d, 0, _binning.bin_diagnosis(d, 1200))
    ax_r1, ax_r2, ax_r3 = fig.axes[:3]
    assert ax_r2.get_ylim()[1] < 5.0  # the masked 1e4 does not flatten r2
    # the spike (12 a) is beyond 2.5 a: clipped at the plot's edge and marked there at its time
    top = ax_r3.get_ylim()[1]
    assert top < 7.5
    marks = [ln for ln in ax_r3.lines if ln.get_marker() == "^"]
    assert len(marks) == 1 and abs(marks[0].get_xdata()[0] - d.time[30_000]) < 0.1
    assert np.all(marks[0].get_ydata() == top)
    assert any("clipped" in t.get_text() and "7.5" in t.get_text() for t in ax_r3.texts)
    lo, hi = ax_r1.get_ylim()
    assert lo < -0.6 and hi > 0.6  # the ±a envelope is visible


def test_truth_intervals():
    gt = ground_truth(
        truth_fault("R_rl", 50.0),
        truth_fault("Fx_fl", 10.0, active=((10.0, 12.0), (20.0, 22.5))),  # intermittent
        truth_fault("speed", 30.0, end_s=40.0),
        truth_fault("K_fr", 5.0),  # still active at the end
        truth_fault("L_rr", 90.0),  # after the end of this log: left out
    )
    assert _marks.truth_intervals(gt, 80.0) == [("K_fr", 5.0, 80.0), ("Fx_fl", 10.0, 12.0), ("Fx_fl", 20.0, 22.5),
                                                ("speed", 30.0, 40.0), ("R_rl", 50.0, 80.0)]
    assert _marks.truth_intervals(None, 1.0) == []


def test_degenerate_diagnoses_still_give_a_report(tmp_path):
    import dataclasses

    tiny = synthetic_diagnosis(1, alarms=False)
    write_report(tiny, tmp_path / "tiny.pdf")
    assert _page_count((tmp_path / "tiny.pdf").read_bytes()) == 8
    d = synthetic_diagnosis(500)
    nothing = dataclasses.replace(d, residuals=np.full_like(d.residuals, np.nan),
                                  thresholds=np.full_like(d.thresholds, np.nan), alarms=(),
                                  ground_truth=ground_truth(truth_fault("R_rl", 1e9)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        write_report(nothing, tmp_path / "nothing.pdf")
    assert _page_count((tmp_path / "nothing.pdf").read_bytes()) == 8


def test_truth_outcomes_in_words():
    d = synthetic_diagnosis(2000)  # R_rl from 6 s; r1_rl raised at 6.2 s; r2_fl at 2 s
    out = _page_summary.truth_outcomes(score(d))
    assert out[0][0] == "R_rl" and out[0][2].startswith("isolated at 6.20 s (delay 0.20 s, r1_rl, among 3")
    assert out[1] == ("(false alarms)", 6.0, "1 alarm(s) raised before the first onset")
    wrong = score(d, ground_truth(truth_fault("K_fr", 5.0)))
    assert _page_summary.truth_outcomes(wrong)[0][2] == "detected at 6.20 s by r1_rl, but not among the candidates"
    late = score(d, ground_truth(truth_fault("K_fr", 9.0)))
    assert _page_summary.truth_outcomes(late)[0][2] == "missed (no alarm after the onset)"
    assert _page_summary.truth_outcomes(score(d, ground_truth())) == []  # no fault: no false-alarm line
    assert _page_summary.truth_outcomes(None) == []


def test_identical_bytes_across_processes(tmp_path):
    """Hash randomization (set/dict order of strings) must not reach the PDF."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys; sys.path.insert(0, sys.argv[2]);"
            "from _support.diagnoses import synthetic_diagnosis;"
            "from bgfdi_cli.report import write_report;"
            "write_report(synthetic_diagnosis(2000), sys.argv[1])")
    seed = "2" if os.environ.get("PYTHONHASHSEED") == "1" else "1"  # differs from this process's
    env = {**os.environ, "PYTHONHASHSEED": seed}
    subprocess.run([sys.executable, "-c", code, str(tmp_path / "child.pdf"), str(Path(__file__).parent)],
                   check=True, env=env, cwd=tmp_path)
    write_report(synthetic_diagnosis(2000), tmp_path / "here.pdf")
    assert (tmp_path / "child.pdf").read_bytes() == (tmp_path / "here.pdf").read_bytes()


def test_merge_spans_against_loop_oracle():
    assert _binning.merge_spans(np.array([5.0, 0.0, 1.0]), np.array([6.0, 2.0, 1.5]), 0.0) == [(0.0, 2.0), (5.0, 1.0)]
    assert _binning.merge_spans(np.array([0.0, 2.5]), np.array([2.0, 3.0]), 0.5) == [(0.0, 3.0)]
    assert _binning.merge_spans(np.empty(0), np.empty(0), 1.0) == []
    rng = np.random.default_rng(11)
    s = rng.uniform(0, 100, 500)
    e = s + rng.exponential(0.3, 500)
    gap = 0.05
    want = []  # oracle: sorted sweep in plain Python
    for a, b in sorted(zip(s.tolist(), e.tolist(), strict=True)):
        if want and a <= want[-1][1] + gap:
            want[-1][1] = max(want[-1][1], b)
        else:
            want.append([a, b])
    got = _binning.merge_spans(s, e, gap)
    assert len(got) == len(want)
    np.testing.assert_allclose([g[0] for g in got], [w[0] for w in want], rtol=0, atol=0)
    np.testing.assert_allclose([g[0] + g[1] for g in got], [w[1] for w in want], rtol=0, atol=1e-12)


def test_many_short_alarms_draw_as_few_rectangles():
    import dataclasses

    from bgfdi_cli.diagnosis import AlarmEpisode

    d = synthetic_diagnosis(20_000)
    eps = tuple(AlarmEpisode("rl", "r1", float(s) + 0.2, float(s) + 0.25, float(s), 1.5, ("R_rl",))
                for s in np.arange(0.0, 99.0, 0.01))  # 9900 episodes, 0.01 s apart, 0.05 s long
    fig = _page_wheel.page_wheel(dataclasses.replace(d, alarms=eps), 2, _binning.bin_diagnosis(d, 1200))
    sizes = [len(c.get_paths()) for c in fig.axes[0].collections]
    assert sizes and max(sizes) <= 3  # merged at pixel resolution, not 9900 rectangles


# -- fonts and the reused wheel figure ---------------------------------------------------------
def _no_font_warnings(caplog, record) -> None:
    assert [r.getMessage() for r in caplog.records if r.name.startswith("matplotlib")] == []
    assert [str(w.message) for w in record] == []


def test_every_font_is_embedded_truetype(tmp_path, caplog):
    import dataclasses

    d = synthetic_diagnosis(3000)
    # a path and a truth name outside Latin-1: drawn from the same embedded fonts
    d = dataclasses.replace(d, log=dataclasses.replace(
        d.log, provenance=dataclasses.replace(d.log.provenance, path="/data/θρ→run.csv")),
        ground_truth=ground_truth(truth_fault("R_rl", 9.0), truth_fault("θ_fl", 12.0)))
    out = tmp_path / "r.pdf"
    with caplog.at_level("WARNING"), warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        write_report(d, out)
    _no_font_warnings(caplog, record)
    data = out.read_bytes()
    assert _page_count(data) == 8
    fonts = set(re.findall(rb"/BaseFont /([A-Za-z0-9+-]+)", data))
    assert fonts and all(f.split(b"+")[-1] in (b"DejaVuSans", b"DejaVuSansMono", b"DejaVuSans-Bold")
                         for f in fonts), fonts
    # every font program is embedded as TrueType: no Type 3, no viewer (base-14) fonts
    assert data.count(b"/FontFile2") == len(re.findall(rb"/Type /FontDescriptor", data)) >= 2
    assert b"/Subtype /Type3" not in data and b"/Helvetica" not in data and b"/Courier" not in data


def _one_page_pdf(fig) -> bytes:
    import io

    import matplotlib
    from matplotlib.backends.backend_pdf import PdfPages

    buf = io.BytesIO()
    with matplotlib.rc_context(REPORT_RC), PdfPages(buf, metadata=PDF_METADATA) as pdf:
        pdf.savefig(fig)
    return buf.getvalue()


def test_wheel_page_on_a_used_canvas_is_the_page_on_a_fresh_one():
    import matplotlib

    d = synthetic_diagnosis(5000)  # rl: an alarm and the R_rl onset
    other = synthetic_diagnosis(3000, speed=False, truth=False, seed=4)  # r3 unavailable, no truth
    with matplotlib.rc_context(REPORT_RC):
        b, b_other = _binning.bin_diagnosis(d), _binning.bin_diagnosis(other)
        fresh = _one_page_pdf(_page_wheel.page_wheel(d, 2, b))
        canvas = _page_wheel.WheelCanvas()
        pages = [_one_page_pdf(_page_wheel.page_wheel(other, i, b_other, canvas)) for i in (0, 3)]
        reused = _one_page_pdf(_page_wheel.page_wheel(d, 2, b, canvas))
        lone_other = _one_page_pdf(_page_wheel.page_wheel(other, 3, b_other))
    assert reused == fresh
    assert pages[1] == lone_other and pages[0] != pages[1]
    assert len(canvas.fig.axes) == 6 and sum(leg.get_visible() for leg in canvas.fig.legends) == 1


def test_envelope_band_is_plus_minus_the_column_max_of_a():
    from matplotlib.collections import FillBetweenPolyCollection
    from matplotlib.patches import Polygon

    d = synthetic_diagnosis(30_001, alarms=False, truth=False)
    b = _binning.bin_diagnosis(d, 1200)
    fig = _page_wheel.page_wheel(d, 1, b)
    for k, ax in enumerate(fig.axes[:3]):
        bands = [p for p in ax.patches if isinstance(p, Polygon)]
        assert len(bands) == 1 and not ax.collections[1:] and len(ax.lines) == 1  # band + residual
        xy = bands[0].get_xy()
        m = b.t_bin.size
        # oracle: the max of a over each column of k samples, by slicing the raw thresholds
        step = -(-d.time.size // 1200)
        a_col = np.array([d.thresholds[i:i + step, k, 1].max() for i in range(0, d.time.size, step)])
        # a masked column (the differentiator's edges) shows the nearest unmasked column before it
        ok = [not d.masked[i:i + step, k, 1].any() for i in range(0, d.time.size, step)]
        first_ok = ok.index(True)
        held = a_col.copy()
        for j in range(a_col.size):
            if not ok[j]:
                prev = [i for i in range(j) if ok[i]]
                held[j] = a_col[prev[-1]] if prev else a_col[first_ok]
        a_col = held
        np.testing.assert_array_equal(xy[:m, 1], a_col)
        top = np.append(a_col, a_col[-1])  # the last column drawn to the last sample
        np.testing.assert_array_equal(xy[m + 1:2 * m + 2, 1], -top[::-1])
        assert xy[0, 0] == d.time[0] and xy[m, 0] == d.time[-1] and xy[m, 1] == a_col[-1]
        np.testing.assert_array_equal(xy[m + 1:2 * m + 2, 0], xy[:m + 1, 0][::-1])
    d.thresholds[10_000:12_000, :, 1] = np.nan  # a gap in a: a band and two lines that break there
    fig = _page_wheel.page_wheel(d, 1, _binning.bin_diagnosis(d, 1200))
    ax = fig.axes[0]
    assert not [p for p in ax.patches if isinstance(p, Polygon)]
    assert isinstance(ax.collections[0], FillBetweenPolyCollection) and len(ax.lines) == 3


def test_timeline_rectangles_one_collection_per_kind():
    d = synthetic_diagnosis(5000)
    fig = _page_timeline.page_timeline(d, _binning.bin_diagnosis(d))
    ax = fig.axes[0]
    # the masked edge of each of the 12 rows, persistence (onset → raised) and raised spans of the
    # two alarms, the truth row
    assert [len(c.get_paths()) for c in ax.collections] == [12, 2, 2, 1]
    raised = sorted((float(p.vertices[:, 1].min()), float(p.vertices[:, 0].min()), float(p.vertices[:, 0].max()))
                    for p in ax.collections[2].get_paths())
    r1_rl, r2_fl = d.alarms  # rows from the top: fl r1 r2 r3, fr …, rl r1 (row 6) …; y = 11 - row
    assert raised == [(11 - 6 - 0.35, r1_rl.start_s, float(d.time[-1])),
                      (11 - 1 - 0.35, r2_fl.start_s, r2_fl.end_s)]
    pre = sorted((float(p.vertices[:, 0].min()), float(p.vertices[:, 0].max())) for p in ax.collections[1].get_paths())
    assert pre == sorted([(r1_rl.onset_s, r1_rl.start_s), (r2_fl.onset_s, r2_fl.start_s)])
    truth = ax.collections[3].get_paths()[0].vertices
    assert truth[:, 0].min() == d.ground_truth.faults[0].onset_s and truth[:, 1].min() == 12 - 0.4


# -- the public face -----------------------------------------------------------------------------
def test_warm_up_loads_what_the_report_imports(tmp_path):
    import subprocess
    import sys

    code = ("import sys; import bgfdi_cli.report as r; r.warm_up();"
            "print(all(m in sys.modules for m in ('matplotlib.backends.backend_pdf', 'bgfdi_cli.report._page_wheel',"
            " 'bgfdi_cli.report._page_summary', 'bgfdi_cli.report._page_fsm')))")
    cp = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp_path)
    assert cp.stdout.strip() == "True"

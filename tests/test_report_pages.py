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

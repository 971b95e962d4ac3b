"""The identification report's comparison with a ground truth."""

from __future__ import annotations

import dataclasses
import re
from types import SimpleNamespace

import numpy as np
from _support.diagnoses import ground_truth
from _support.synthetic_lift import lift_run
from click.testing import CliRunner

from bgfdi_cli import WHEELS
from bgfdi_cli.cli import main
from bgfdi_cli.config import CHAIN_KEYS, load_config
from bgfdi_cli.logs import write_log
from bgfdi_cli.truth import write_truth

CFG = load_config()


def _result(scale: float):
    """An identification result (duck-typed: what the page reads) whose every value is
    ``scale`` × the nominal one, δ̄ 2 % everywhere."""
    nominal = CFG.chain
    params = nominal.from_array(nominal.as_array() * scale)
    delta = nominal.from_array(np.full(8, 0.02))
    wheels = {w: SimpleNamespace(params=params, delta=delta, rho=None, delta_rho=None) for w in WHEELS}
    return SimpleNamespace(wheels=wheels)


def test_truth_rows_and_page_say_which_true_values_lie_inside_the_band():
    import matplotlib

    from bgfdi_cli.report._identify_truth import page_truth, truth_rows
    from bgfdi_cli.report._style import IDENTIFY_RC

    true = {w: {k: float(getattr(CFG.chain, k)) for k in CHAIN_KEYS} for w in WHEELS}
    rows = truth_rows(_result(1.01), true)
    assert len(rows) == 32 and all(abs(e - 1.0) < 1e-9 and d == 2.0 for *_, e, d in rows)
    rows = truth_rows(_result(1.03), true)
    assert all(abs(e - 3.0) < 1e-9 for *_, e, _d in rows)
    with matplotlib.rc_context(IDENTIFY_RC):
        fig = page_truth(_result(1.03), true, "lift.truth.json")
    texts = [t.get_text() for t in fig.texts]
    assert any(t.startswith("0 of 32 true values inside") for t in texts)
    assert sum("OUTSIDE" in t for t in texts) == 32
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == list(CHAIN_KEYS)
    assert ax.get_ylabel().startswith("(identified − true)")


def test_identify_report_compares_with_the_truth_beside_the_lift_log(tmp_path):
    rng = np.random.default_rng(7)
    true = {w: CFG.chain.from_array(CFG.chain.as_array() * (1 + rng.uniform(-0.1, 0.1, 8))) for w in WHEELS}
    lift = tmp_path / "lift.csv"
    write_log(lift_run(CFG, true, duration=8.0, seed=3), lift)
    gt = dataclasses.replace(ground_truth(), true_parameters={
        w: {k: float(getattr(true[w], k)) for k in CHAIN_KEYS} for w in WHEELS})
    write_truth(lift, gt.to_json())
    r = CliRunner().invoke(main, ["identify", str(lift), "-o", str(tmp_path / "b.toml"), "--report",
                                  str(tmp_path / "b.pdf")], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    # summary, four wheels, and the comparison (five pages without a ground truth)
    assert len(re.findall(rb"/Type\s*/Page\b", (tmp_path / "b.pdf").read_bytes())) == 6


def test_road_page_names_the_drive_and_each_estimate_with_the_truth():
    import matplotlib

    from bgfdi_cli.report._identify_road import has_road, page_road
    from bgfdi_cli.report._style import IDENTIFY_RC

    res = _result(1.0)
    for j, w in enumerate(WHEELS):
        res.wheels[w].rho, res.wheels[w].delta_rho = 0.28 + 0.001 * j, 0.004
    res.sources = (("lift", "/d/lift.csv", "a" * 64), ("road", "/d/road.csv.gz", "b" * 64))
    res.speed_uncertainty, res.speed_latency = 0.02, 0.05
    assert has_road(res) and not has_road(SimpleNamespace(sources=res.sources[:1]))
    true = {w: {"rho": 0.28} for w in WHEELS}
    with matplotlib.rc_context(IDENTIFY_RC):
        fig = page_road(res, true)
    texts = [t.get_text() for t in fig.texts]
    assert any("road.csv.gz  sha256 bbbbbbbbbbbb" in t for t in texts)
    assert any(t.strip().startswith("ρ_rr = 283.000 mm  ± 0.40 %   true 280.000 mm, error +1.071 %") for t in texts)
    assert any("δv = 0.0200 m/s" in t for t in texts) and any("L = 50.0 ms" in t for t in texts)
    ax = fig.axes[0]
    assert ax.get_ylabel() == "rolling radius ρ [mm]"
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["true ρ (ground truth)", "ρw ± δ̄ρ·ρw"]


def test_window_estimates_outside_the_band_are_marked_and_none_is_clipped():
    from matplotlib.figure import Figure

    from bgfdi_cli.report._identify import _windows

    ax = Figure().add_subplot()
    est = 2.0 * np.array([1.0, 1.01, 1.05, 1.5, 0.7])
    _windows(ax, est, 2.0, 0.02, (2.0 * 0.92, 2.0 * 1.08))
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert list(lines["window LS, inside ±δ̄"].get_xdata()) == [0, 1]
    assert list(lines["window outside ±δ̄"].get_xdata()) == [2]
    beyond = [ln for ln in ax.get_lines() if ln.get_label() == "window outside ±δ̄, beyond the axis"]
    assert sorted((int(ln.get_xdata()[0]), float(ln.get_ydata()[0])) for ln in beyond) == [(3, 2.16), (4, 1.84)]
    assert all(not ln.get_clip_on() for ln in beyond)


def test_summary_page_gives_units_and_the_bounds_as_a_heat_map():
    import matplotlib

    from bgfdi_cli.report._identify import _summary
    from bgfdi_cli.report._style import IDENTIFY_RC

    res = _result(1.0)
    for w in WHEELS:
        r = res.wheels[w]
        r.rel_se, r.unstructured = r.delta, (0.1, 0.02, 0.2)
        r.w_observer = r.w_residual = r.w_quantization = (0.0, 0.0, 0.0)
    res.method, res.sigma_s, res.settings, res.notes = "ls", 0.0125, SimpleNamespace(margin=1.5), ()
    res.sources, res.speed_uncertainty, res.speed_latency = (("lift", "/d/lift.csv", "a" * 64),), None, None
    with matplotlib.rc_context(IDENTIFY_RC):
        fig = _summary(res)
    texts = [t.get_text() for t in fig.texts]
    assert any(t.startswith("R") and "Ω" in t and "± 2.00%" in t for t in texts)
    assert any(t.startswith("Je") and "kg·m²" in t for t in texts)
    (heat,) = fig.axes
    assert heat.get_title(loc="left") == "structured bounds δ̄ [%]" and len(heat.texts) == 32

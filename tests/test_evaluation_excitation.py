"""Campaigns: onsets where a log excites each fault (evaluation._excitation, docs/design.md §9.1), the
FSM column counts, the cases of dead local workers."""

from __future__ import annotations

import csv
import multiprocessing
import os
from pathlib import Path

import numpy as np
import pytest
from _support.logs import synthetic_log
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.config import load_config
from bgfdi_cli.evaluation import (
    HEALTHY,
    METRIC_NAMES,
    CampaignRunner,
    Case,
    CaseResult,
    CasesLost,
    RunSpec,
    campaign_metrics,
    default_catalogue,
    generate_cases,
    parse_catalogue,
    parse_gate,
    run_cases,
)
from bgfdi_cli.evaluation._excitation import excitation, excited_onsets
from bgfdi_cli.params import ParameterSet

ROOT = Path(__file__).resolve().parents[1]
NORMAL = ROOT / "sample_logs" / "normal.csv.gz"


def test_onsets_at_fractions_of_the_excited_time() -> None:
    t = np.arange(0, 10, 0.01)
    s = np.where(((t >= 2) & (t < 4)) | ((t >= 6) & (t < 8)), 5.0, 0.0)
    # 4 s excited: 40 % (1.6 s) falls in the first stretch, 65 % (2.6 s) 0.6 s into the second
    assert excited_onsets(t, s, (0.4, 0.65)) == pytest.approx((3.6, 6.6), abs=0.011)
    assert excited_onsets(t, np.ones_like(t), (0.4,)) is None  # excited everywhere: the span's fractions
    assert excited_onsets(t, np.zeros_like(t), (0.4,)) is None  # nowhere: likewise
    noisy = s + np.random.default_rng(3).normal(0, 0.05, t.size)  # noise below 10 % of the transients
    assert excited_onsets(t, np.abs(noisy), (0.4, 0.65)) == pytest.approx((3.6, 6.6), abs=0.02)


def test_excitation_follows_the_term_the_fault_enters() -> None:
    n, rate = 2000, 200.0
    t = np.arange(n) / rate
    ramp = np.clip(t - 4.0, 0.0, 2.0)  # the current ramps over 4–6 s, steady elsewhere
    log = synthetic_log(n, rate, current=np.repeat((10.0 + 5.0 * ramp)[:, None], 4, axis=1))
    di = excitation(log, "L", None, 2)
    assert di is not None and np.all(di[(t > 4.3) & (t < 5.7)] > 4.0) and np.all(di[(t < 3) | (t > 7)] < 0.1)
    assert excitation(log, "current", "bias", 2) is None and excitation(log, "current", "drift", 0) is None
    assert np.allclose(excitation(log, "R", None, 1), np.abs(log.current[:, 1]), atol=0.1)
    stuck = excitation(log, "current", "stuck", 0)
    assert stuck is not None and np.allclose(stuck, di)
    assert excitation(synthetic_log(100, vehicle=None), "speed", "stuck", None) is None


def test_catalogue_onset_basis() -> None:
    doc = {"onset_fractions": [0.5], "onset_basis": "excitation", "fault": [{"target": "L", "wheel": "rl", "value": 0.03}]}
    cat = parse_catalogue(doc, "c.toml")
    cls = cat.classes[0]
    assert cat.onset_basis == "excitation" and cat.to_json()["onset_basis"] == "excitation"
    assert cat.onsets_for(cls, (0.0, 10.0)) == (5.0,)  # no excitation given: the span's fraction
    assert cat.onsets_for(cls, (0.0, 10.0), {cls.name: (2.5,)}) == (2.5,)
    assert [c.onset_s for c in generate_cases(cat, [(0.0, 10.0)], [{cls.name: (2.5,)}])] == [None, 2.5]
    timed = parse_catalogue({**doc, "onset_basis": "time"}, "c.toml")
    assert timed.onsets_for(timed.classes[0], (0.0, 10.0), {cls.name: (2.5,)}) == (5.0,)
    with pytest.raises(Exception, match=r"c.toml.*onset_basis: must be one of time, excitation"):
        parse_catalogue({**doc, "onset_basis": "transients"}, "c.toml")
    with pytest.raises(Exception, match=r"onset_basis: applies to onset_fractions"):
        parse_catalogue({"onsets": [3.0], "onset_basis": "excitation", "fault": doc["fault"]}, "c.toml")


def test_default_catalogue_meets_the_cruise_drives_transients() -> None:
    cfg = load_config()
    params = ParameterSet.from_config(cfg)
    cat = default_catalogue(params)
    runner = CampaignRunner([str(NORMAL)], params, cfg, None, cat)
    exc = runner.excited(0)
    span = runner.span(0)
    by = {c.name: c for c in cat.classes}
    # 0 → 4 m/s over about 2–10 s, then a steady cruise: the faults that act through a derivative
    # or a moving signal get onsets in the acceleration, a bias keeps the span's fractions
    for name in ("L_rl", "Je_fl", "Js_rr", "speed:stuck", "current_fr:stuck", "voltage_rl:stuck"):
        assert all(1.5 < t < 12.5 for t in cat.onsets_for(by[name], span, exc)), name
    assert cat.onsets_for(by["current_rl:bias"], span, exc) == (31.2, 50.7)
    r = cat.onsets_for(by["R_rl"], span, exc)  # the current flows while driving: the cruise
    assert all(abs(a - b) < 3.0 for a, b in zip(r, (31.2, 50.7), strict=True))


def test_stuck_speed_missed_in_the_cruise_is_caught_at_the_excited_onsets(tmp_path: Path) -> None:
    fault = '[[fault]]\ntarget = "speed"\nkind = "stuck"\n'
    rows = {}
    for basis, head in (("time", "onsets = [50.0]\n"), ("excitation", 'onset_basis = "excitation"\n')):
        (tmp_path / f"{basis}.toml").write_text(head + fault, encoding="utf-8")
        out = tmp_path / basis
        r = CliRunner().invoke(main, ["evaluate", str(NORMAL), "-o", str(out), "--catalogue",
                                      str(tmp_path / f"{basis}.toml"), "--no-report", "-q"], catch_exceptions=False)
        assert r.exit_code == 0, r.output
        with (out / "cases.csv").open(encoding="utf-8") as f:
            rows[basis] = [row for row in csv.DictReader(f) if row["fault_class"] != "healthy"]
    assert [row["detected"] for row in rows["time"]] == ["false"]  # frozen at the value it reads anyway
    assert len(rows["excitation"]) == 2
    assert all(row["detected"] == "true" and float(row["onset_s"]) < 12.0 for row in rows["excitation"])


def _row(cls: str, **kw: object) -> CaseResult:
    base = dict(log="a.csv", fault_class=cls, fault=cls.split(":")[0], target="R", kind=None, wheel="rl",
                magnitude=0.1, onset_s=10.0, detected=True, delay_s=1.0, first_residual="r1_rl", right_wheel=True,
                candidates=("R_rl",), isolated=True, rank=1, n_candidates=1, false_alarms=0, duration_s=72.0)
    base.update(kw)
    return CaseResult(**base)  # type: ignore[arg-type]


def test_columns_detected_count_the_right_wheel_only() -> None:
    rows = [_row("R_rl"), _row("R_rl", detected=False, delay_s=None),           # R_rl: detected once
            _row("L_rl", detected=False, delay_s=None),                         # L_rl: missed
            _row("Js_rl", right_wheel=False),                                   # Js_rl: another wheel
            _row("speed:stuck", wheel=None), _row("speed:bias", wheel=None)]    # speed: one column
    o = campaign_metrics(rows, [])["overall"]
    assert (o["columns"], o["columns_detected"], o["columns_missed"]) == (4, 2, 2)
    assert parse_gate("columns_missed==0", METRIC_NAMES).check(campaign_metrics(rows, [])).passed is False


def _die(spec: object, cases: object) -> None:
    os._exit(3)  # a worker killed outright (out of memory, kill -9)


@pytest.mark.skipif(multiprocessing.get_start_method() != "fork", reason="the patched task reaches the workers by fork")
def test_cases_of_dead_local_workers_are_lost_not_written(monkeypatch: pytest.MonkeyPatch) -> None:
    from bgfdi_cli.evaluation import _run

    monkeypatch.setattr(_run, "dask_cases", _die)
    spec = RunSpec(("a.csv", "b.csv"), None, None, None, None)
    with pytest.raises(CasesLost, match=r"the cases of healthy on a\.csv: the worker process .* died \(twice\)"):
        run_cases(None, spec, [Case(0, HEALTHY), Case(1, HEALTHY)], jobs=2)  # type: ignore[arg-type]

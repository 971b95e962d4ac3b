"""Epoch time bases: stamps near 1.8e9 s give the same alarms as the same log from 0 s."""

from __future__ import annotations

import numpy as np
import pytest
from _support.field_logs import EPOCH_NS, EPOCH_S, scenario_window, write_epoch_csv
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.config import load_config
from bgfdi_cli.diagnosis import diagnose
from bgfdi_cli.diagnosis._alarms import episodes
from bgfdi_cli.logs import read_log, write_log
from bgfdi_cli.params import ParameterSet

CFG = load_config()
PARAMS = ParameterSet.from_config(CFG)


def _times(d):
    return [(a.wheel, a.residual, a.onset_s, a.start_s) for a in d.alarms]


def test_alarm_logic_on_absolute_epoch_stamps():
    """The persistence timer is the same on stamps offset by 1.8e9 s (its rounding tolerance
    scaled with the stamps' magnitude: 1.8 s early, longer than the 0.2 s persistence)."""
    rng = np.random.default_rng(3)
    t = np.arange(4000) / 200.0
    r = rng.normal(0, 0.3, t.size)
    r[2000:2400] += 3.0
    a = np.ones_like(t)
    rel = episodes(t, r, a, np.zeros(t.size, bool), 0.2, 0.5)
    ab = episodes(t + float(EPOCH_S), r, a, np.zeros(t.size, bool), 0.2, 0.5)
    assert len(rel) == len(ab) >= 1
    assert [(e.onset, e.start, e.end) for e in rel] == [(e.onset, e.start, e.end) for e in ab]
    assert rel[0].start_s - rel[0].onset_s == pytest.approx(0.2, abs=1e-9)


def test_epoch_csv_same_alarms_as_from_zero(tmp_path):
    log = scenario_window("puncture_rl", 40.0, 56.0)
    plain = tmp_path / "plain.csv"
    write_log(log, plain)
    epoch = write_epoch_csv(log, tmp_path / "epoch.csv", EPOCH_S)
    a, b = read_log(plain), read_log(epoch)
    assert not a.provenance.epoch and a.provenance.start_ns is None
    assert b.provenance.epoch and b.provenance.start_ns == EPOCH_NS
    assert any("epoch" in n for n in b.provenance.notes)
    np.testing.assert_array_equal(a.time, b.time)  # exact decimal parsing, rebased on the first stamp
    da, db = diagnose(a, PARAMS), diagnose(b, PARAMS)
    assert da.verdict == db.verdict == "fault"
    assert _times(da) == _times(db)
    assert da.alarms[0].start_s == pytest.approx(10.205, abs=0.01)  # fault at 50 s of the scenario


def test_epoch_csv_outputs_name_the_utc_start(tmp_path):
    log = scenario_window("puncture_rl", 44.0, 56.0)
    src = write_epoch_csv(log, tmp_path / "epoch.csv", EPOCH_S)
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["diagnose", str(src), "-o", str(out), "--no-report", "--exit-zero"],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    head, *rows = (out / "alarms.csv").read_text().splitlines()
    assert head.split(",")[-1] == "start_utc"
    first = rows[0].split(",")
    start_s = float(first[3])
    assert first[-1] == f"2027-01-15T08:00:{start_s:09.6f}Z"
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert summary["log"]["start_utc"] == "2027-01-15T08:00:00.000000Z"


def test_counter_keeps_its_origin(tmp_path):
    """A counter starting at 5 s is read as logged (``epoch = false``: tests/test_logs_units.py)."""
    log = scenario_window("normal", 0.0, 2.0)
    src = write_epoch_csv(log, tmp_path / "c.csv", 5)
    back = read_log(src)
    assert not back.provenance.epoch
    assert back.time[0] == pytest.approx(5.0)


def test_mcap_log_time_is_an_epoch():
    from _support.field_logs import SAMPLE_LOGS

    log = read_log(SAMPLE_LOGS / "normal.mcap")
    assert log.provenance.epoch and log.provenance.start_ns == 1_767_225_600_000_000_000
    assert log.provenance.utc(50.205) == "2026-01-01T00:00:50.205000Z"
    assert any(n.startswith("time base is an epoch (log_time") for n in log.provenance.notes)
    assert read_log(SAMPLE_LOGS / "normal.csv.gz").provenance.utc(1.0) is None

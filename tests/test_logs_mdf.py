"""ASAM MDF 4 and 3 logs, written by asammdf's own writer: units from the file, groups at
different rates, the file's start time as the epoch."""

from __future__ import annotations

import numpy as np
import pytest
from _support.field_logs import EPOCH_NS, config_with, mdf_map, scenario_window, write_mdf

from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import read_log

CFG = config_with({"mdf": mdf_map()})


@pytest.mark.parametrize("version", ["4.10", "3.30"])
def test_mdf_reads_back_in_si(tmp_path, version):
    log = scenario_window("normal", 20.0, 24.0)
    p = write_mdf(log, tmp_path / ("run.mf4" if version[0] == "4" else "run.mdf"), version=version)
    got = read_log(p, CFG)
    assert got.provenance.format == p.suffix[1:]
    assert got.provenance.epoch and got.provenance.start_ns == EPOCH_NS
    np.testing.assert_allclose(got.time, log.time, atol=1e-9)
    np.testing.assert_allclose(got.current, log.current, atol=1e-9)
    np.testing.assert_allclose(got.motor_angle, log.motor_angle, atol=1e-9)
    np.testing.assert_allclose(got.wheel_angle, log.wheel_angle, atol=1e-9)
    np.testing.assert_allclose(got.voltage, log.voltage, atol=1e-9)
    # speed: 50 Hz in its own group, km/h in the file, interpolated onto the 200 Hz time base
    inside = got.time <= log.time[::4][-1]
    np.testing.assert_allclose(got.vehicle["speed"][inside], log.vehicle["speed"][inside], atol=2e-3)
    notes = " ".join(got.provenance.notes)
    assert "current_fl (mA → A)" in notes and "motor_angle_fl (deg → rad)" in notes
    assert "speed, yaw_rate from group 1" in notes


def test_mdf_map_unit_overrides_and_repeated_names(tmp_path):
    log = scenario_window("normal", 20.0, 22.0)
    p = write_mdf(log, tmp_path / "run.mf4")
    # the map's scale applies after the file's unit
    m = mdf_map()
    m["current_fl"] = {"channel": "INV_FL_IDC", "scale": -1}
    got = read_log(p, config_with({"mdf": m}))
    np.testing.assert_allclose(got.current[:, 0], -log.current[:, 0], atol=1e-9)
    # a channel name in two groups must be given its group
    from asammdf import MDF, Signal

    mdf = MDF(p)
    mdf.append([Signal(np.zeros(3), np.arange(3.0), name="INV_FL_UDC", unit="V")])
    q = tmp_path / "twice.mf4"
    mdf.save(q, overwrite=True)
    mdf.close()
    with pytest.raises(LogError, match=r"'INV_FL_UDC' \(voltage_fl\) is in several channel groups \(0, 2\)"):
        read_log(q, CFG)
    m = mdf_map()
    m["voltage_fl"] = {"channel": "INV_FL_UDC", "group": 0}
    got = read_log(q, config_with({"mdf": m}))
    np.testing.assert_allclose(got.voltage[:, 0], log.voltage[:, 0], atol=1e-9)
    m["voltage_fl"] = {"channel": "INV_FL_UDC", "group": 1}
    with pytest.raises(LogError, match=r"no channel 'INV_FL_UDC' in channel group 1 \(it is in groups 0, 2\)"):
        read_log(q, config_with({"mdf": m}))


def test_mdf_wrong_unit_and_missing_channel(tmp_path):
    log = scenario_window("normal", 20.0, 21.0)
    p = write_mdf(log, tmp_path / "run.mf4")
    m = mdf_map()
    m["voltage_fl"] = "INV_FL_IDC"  # a current (mA) as a voltage
    with pytest.raises(LogError, match=r"channel 'INV_FL_IDC' of group 0 \(voltage_fl\): unit 'mA' cannot be"):
        read_log(p, config_with({"mdf": m}))
    m = mdf_map()
    m["voltage_rr"] = "NOPE"
    with pytest.raises(LogError, match=r"missing required signal: voltage_rr \(channel 'NOPE'\)"):
        read_log(p, config_with({"mdf": m}))
    (tmp_path / "bad.mf4").write_bytes(b"MDF     4.10    " + bytes(100))
    with pytest.raises(LogError, match="cannot read MDF file"):
        read_log(tmp_path / "bad.mf4", CFG)


def test_samples_the_file_marks_invalid_are_read_as_missing(tmp_path):
    """An int16 channel with a linear conversion and invalidation bits (asammdf's writer): the
    converted values, except where the file marks them invalid, which are filled as missing."""
    from asammdf import MDF, Signal

    log = scenario_window("normal", 20.0, 24.0)
    p = write_mdf(log, tmp_path / "run.mf4")
    raw = np.round(log.voltage[:, 0] / 0.01).astype(np.int16)
    bad = np.zeros(raw.shape[0], dtype=bool)
    bad[300:305] = True
    mdf = MDF(p)
    mdf.append([Signal(raw + np.where(bad, 9000, 0).astype(np.int16), log.time, name="VOLT_FL_RAW", unit="V",
                       conversion={"a": 0.01, "b": 0.0}, invalidation_bits=bad)])
    q = tmp_path / "invalid.mf4"
    mdf.save(q, overwrite=True)
    mdf.close()
    m = mdf_map()
    m["voltage_fl"] = {"channel": "VOLT_FL_RAW", "group": 2}
    got = read_log(q, config_with({"mdf": m}))
    ok = ~bad
    np.testing.assert_allclose(got.voltage[ok, 0], raw[ok] * 0.01, atol=1e-9)
    # the invalid samples (+90 V in the file) are filled from their neighbours, not read
    np.testing.assert_allclose(got.voltage[bad, 0], log.voltage[bad, 0], atol=0.2)
    assert "samples the file marks invalid, read as missing: voltage_fl 5" in got.provenance.warnings

"""Units, scaling and time units in the signal map, through the CSV and Parquet readers."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from _support.field_logs import EPOCH_NS, EPOCH_S, config_with, scenario_window, write_epoch_csv

from bgfdi_cli import WHEELS
from bgfdi_cli.errors import ConfigError, LogError
from bgfdi_cli.logs import read_log, write_log
from bgfdi_cli.units import affine, to_si


def test_affine_conversions():
    assert affine("deg", "motor_angle_fl") == (0.0, pytest.approx(np.pi / 180))
    assert affine("mA", "current_rr") == (0.0, pytest.approx(1e-3))
    assert affine("km/h", "speed") == (0.0, pytest.approx(1 / 3.6))
    assert affine("rpm", "yaw_rate")[1] == pytest.approx(2 * np.pi / 60)
    with pytest.raises(ValueError, match="another dimension"):
        affine("mA", "wheel_angle_fl")
    with pytest.raises(ValueError, match="unknown unit"):
        affine("furlongs per fortnight per", "speed")
    # unit first, then scale and offset (offset in the SI unit)
    np.testing.assert_allclose(to_si(np.array([1000.0, -500.0]), "current_fl", "mA", -1.0, 0.5),
                               [-0.5, 1.0])


@pytest.mark.parametrize(("entry", "match"), [
    ({"column": "I", "unit": "mA", "scale": 0}, r"signals\.csv\.current_fl\.scale must not be 0"),
    ({"column": "I", "unit": "deg"}, r"signals\.csv\.current_fl: unit 'deg' cannot be converted to A"),
    ({"column": "I", "unit": "parsec per wombat"}, r"signals\.csv\.current_fl: unknown unit"),
    ({"column": "I", "gain": 2}, r"unknown key signals\.csv\.current_fl\.gain"),
    ({"column": "I", "offset": "x"}, r"signals\.csv\.current_fl\.offset must be a finite number"),
])
def test_bad_entries_name_the_entry(entry, match):
    with pytest.raises(ConfigError, match=match):
        config_with({"csv": {"time": "time", "current_fl": entry}})


def test_bad_time_entry():
    with pytest.raises(ConfigError, match=r"signals\.csv\.time\.unit must be"):
        config_with({"csv": {"time": {"column": "t", "unit": "min"}}})
    with pytest.raises(ConfigError, match=r"signals\.csv\.time\.epoch must be true or false"):
        config_with({"csv": {"time": {"column": "t", "epoch": "yes"}}})


def _field_columns(log, t):
    """The log as a field logger writes it: renamed, currents in mA with the other sign, motor
    angles in degrees, speed in km/h."""
    cols = {"t": t}
    for j, w in enumerate(WHEELS):
        cols[f"U_{w}"] = log.voltage[:, j]
        cols[f"I_{w}"] = -1000.0 * log.current[:, j]
        cols[f"TH_{w}"] = np.degrees(log.motor_angle[:, j])
        cols[f"WA_{w}"] = log.wheel_angle[:, j]
    cols["v_kmh"] = 3.6 * log.vehicle["speed"]
    return cols


def _field_map(time_entry):
    m = {"time": time_entry, "speed": {"column": "v_kmh", "unit": "km/h"}}
    for w in WHEELS:
        m[f"voltage_{w}"] = f"U_{w}"
        m[f"current_{w}"] = {"column": f"I_{w}", "unit": "mA", "scale": -1}
        m[f"motor_angle_{w}"] = {"column": f"TH_{w}", "unit": "deg"}
        m[f"wheel_angle_{w}"] = f"WA_{w}"
    return config_with({"csv": m})


def _same(a, b, *, time=True):
    if time:
        np.testing.assert_array_equal(a.time, b.time)
    np.testing.assert_allclose(a.current, b.current, atol=1e-12)
    np.testing.assert_allclose(a.motor_angle, b.motor_angle, atol=1e-12)
    np.testing.assert_allclose(a.voltage, b.voltage, atol=0)
    np.testing.assert_allclose(a.vehicle["speed"], b.vehicle["speed"], atol=1e-12)


def test_csv_units_scale_and_ms_counter(tmp_path):
    log = scenario_window("normal", 10.0, 12.0)
    ms = np.round(log.time * 1000.0, 3) + 5000.0  # a ms counter from 5 s
    cols = _field_columns(log, ms)
    p = tmp_path / "field.csv"
    names = list(cols)
    rows = np.column_stack([cols[c] for c in names])
    np.savetxt(p, rows, delimiter=",", header=",".join(names), comments="", fmt="%.12g")
    got = read_log(p, _field_map({"column": "t", "unit": "ms"}))
    np.testing.assert_allclose(got.time, log.time + 5.0, atol=1e-12)
    assert not got.provenance.epoch
    _same(log, got, time=False)
    assert any("current_fl (mA → A, ·-1)" in n for n in got.provenance.notes)


def test_parquet_with_units_and_row_groups(tmp_path):
    log = scenario_window("normal", 10.0, 14.0)
    cols = _field_columns(log, pa.array(EPOCH_NS + np.round(log.time * 1e9).astype(np.int64),
                                        pa.timestamp("ns", "UTC")))
    p = tmp_path / "field.parquet"
    pq.write_table(pa.table(cols), p, row_group_size=300)  # 800 rows: 3 row groups
    assert pq.ParquetFile(p).metadata.num_row_groups == 3
    got = read_log(p, _field_map("t"))
    assert got.provenance.epoch and got.provenance.start_ns == EPOCH_NS
    _same(log, got)


def test_parquet_epoch_seconds_and_iso_csv(tmp_path):
    log = scenario_window("normal", 10.0, 11.0)
    ref = tmp_path / "ref.csv"
    write_log(log, ref)
    base = read_log(ref)
    # float epoch seconds in Parquet (as pandas writes them), ms integers, ISO text in a CSV
    for name, t, tentry in [
        ("f.parquet", EPOCH_S + log.time, "t"),
        ("ms.parquet", pa.array(EPOCH_S * 1000 + np.round(log.time * 1000).astype(np.int64)),
         {"column": "t", "unit": "ms"}),
    ]:
        p = tmp_path / name
        pq.write_table(pa.table(_field_columns(log, t)), p)
        got = read_log(p, _field_map(tentry))
        assert got.provenance.epoch, name
        np.testing.assert_allclose(got.time, base.time, atol=1e-6)
    iso = pa.array(EPOCH_NS + np.round(log.time * 1e9).astype(np.int64), pa.timestamp("ns", "UTC"))
    text = pa.compute.strftime(iso, "%Y-%m-%dT%H:%M:%S").to_pylist()  # "…T08:00:00.995000000"
    p = tmp_path / "iso.csv"
    cols = _field_columns(log, None)
    names = [c for c in cols if c != "t"]
    lines = ["t," + ",".join(names)] + [
        f"{s}Z," + ",".join(repr(float(cols[c][i])) for c in names) for i, s in enumerate(text)]
    p.write_text("\n".join(lines) + "\n")
    got = read_log(p, _field_map("t"))
    assert got.provenance.epoch and got.provenance.start_ns == EPOCH_NS
    np.testing.assert_array_equal(got.time, base.time)


def test_epoch_false_keeps_a_large_counter(tmp_path):
    log = scenario_window("normal", 0.0, 1.0)
    p = write_epoch_csv(log, tmp_path / "e.csv", EPOCH_S)
    cfg = config_with({"csv": {"time": {"column": "time", "epoch": False}}})
    got = read_log(p, cfg)
    assert not got.provenance.epoch
    assert got.time[0] == pytest.approx(EPOCH_S)


def test_parquet_errors(tmp_path):
    p = tmp_path / "x.parquet"
    pq.write_table(pa.table({"time": [0.0, 0.1, 0.1], "voltage_fl": ["a", "b", "c"]}), p)
    with pytest.raises(LogError, match="column 'voltage_fl' holds string, not numbers"):
        read_log(p)
    pq.write_table(pa.table({"tt": [0.0]}), p)
    with pytest.raises(LogError, match=r"no time column 'time' \(columns: 'tt'\)"):
        read_log(p)
    p.write_bytes(b"PAR1 not really")
    with pytest.raises(LogError, match="cannot read Parquet file"):
        read_log(p)


def test_inject_refuses_what_it_cannot_rewrite(tmp_path):
    """inject rewrites logged cells as they are: a map with units/scaling, or a Parquet input, is
    refused in one line (exit 2) rather than injecting amps into milliamps."""
    from click.testing import CliRunner

    from bgfdi_cli.cli import main

    log = scenario_window("normal", 10.0, 12.0)
    src = tmp_path / "run.csv"
    write_log(log, src)
    cfg = tmp_path / "scaled.toml"
    from _support.field_logs import DEFAULT_CONFIG

    cfg.write_text(DEFAULT_CONFIG.read_text(encoding="utf-8").replace(
        'current_fl = "current_fl"', 'current_fl = { column = "current_fl", unit = "mA" }'), encoding="utf-8")
    fault = "current:fr:bias:start=1,value=3"
    r = CliRunner().invoke(main, ["inject", str(src), "--fault", fault, "-o", str(tmp_path / "o.csv"),
                                  "--config", str(cfg)])
    assert r.exit_code == 2 and "cannot apply the signal map's units or scaling ([signals.csv]: current_fl)" in r.output
    pq_src = tmp_path / "run.parquet"
    write_log(log, pq_src)
    r = CliRunner().invoke(main, ["inject", str(pq_src), "--fault", fault, "-o", str(tmp_path / "o.parquet")])
    assert r.exit_code == 2 and "inject rewrites CSV and MCAP logs, not parquet" in r.output
    assert not (tmp_path / "o.csv").exists() and not (tmp_path / "o.parquet").exists()


@pytest.mark.parametrize(("signals", "match"), [
    ({"mdf": {"speed": {"channel": "V", "group": -1}}}, r"signals\.mdf\.speed\.group must be a channel group index"),
    ({"mdf": {"speed": {"group": 1}}}, r"signals\.mdf\.speed\.channel must be a channel name"),
    ({"mdf": {"torque": "T"}}, r"unknown canonical signal signals\.mdf\.torque"),
    ({"mdf": {"time": {"unit": "ms"}}}, r"signals\.mdf\.time must be \{ epoch = true \| false \}"),
    ({"mdf": {"current_fl": {"channel": "I", "unit": "deg"}}}, r"signals\.mdf\.current_fl: unit 'deg' cannot"),
    ({"can": {"speed": {"message": "M", "signal": "S"}}}, r"signals\.can\.dbc must name the DBC file"),
    ({"can": {"dbc": "v.dbc", "speed": {"message": "M"}}}, r"signals\.can\.speed: message and signal must be"),
    ({"can": {"dbc": "v.dbc", "speed": {"message": "M", "signal": "S", "bus": 1}}},
     r"unknown key signals\.can\.speed\.bus"),
    ({"mcap": {"speed": {"topic": "/v", "field": "s", "unit": "wombat"}}}, r"signals\.mcap\.speed: unknown unit"),
    ({"tdms": {}}, r"unknown key signals\.tdms"),
])
def test_field_map_errors_name_the_entry(signals, match):
    with pytest.raises(ConfigError, match=match):
        config_with(signals)


def test_mdf_epoch_false_and_can_dbc_relative_to_the_config(tmp_path):
    from _support.field_logs import mdf_map, write_mdf

    cfg = config_with({"mdf": {**mdf_map(), "time": {"epoch": False}},
                       "can": {"dbc": "sub/v.dbc", "speed": {"message": "M", "signal": "S"}}},
                      tmp_path / "vehicle.toml")
    assert cfg.signals.can.dbc == str((tmp_path / "sub" / "v.dbc").resolve())
    log = scenario_window("normal", 10.0, 11.0)
    got = read_log(write_mdf(log, tmp_path / "r.mf4"), cfg)
    assert not got.provenance.epoch and got.provenance.start_ns is None

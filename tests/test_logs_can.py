"""CAN logs decoded with a DBC: the vectorised decoder against cantools on every signal kind, BLF
and ASC logs written by python-can, and the errors a user can cause."""

from __future__ import annotations

import can
import numpy as np
import pytest
from _support.field_logs import (
    EPOCH_NS,
    can_map,
    config_with,
    mux_can_map,
    mux_dbc,
    scenario_window,
    write_blf,
)
from cantools.database.can import Message, Signal
from cantools.database.conversion import LinearConversion

from bgfdi_cli import WHEELS
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import read_log
from bgfdi_cli.logs._candecode import physical


def _random_signal(rng, length_bytes):
    nbits = 8 * length_bytes
    length = int(rng.integers(1, min(64, nbits) + 1))
    order = str(rng.choice(["little_endian", "big_endian"]))
    j0 = int(rng.integers(0, nbits - length + 1))
    start = j0 if order == "little_endian" else (j0 // 8) * 8 + (7 - j0 % 8)
    return Signal("S", start, length, byte_order=order, is_signed=bool(rng.integers(0, 2)),
                  conversion=LinearConversion(float(rng.choice([1.0, 0.1, 0.002, -0.5])),
                                              float(rng.choice([0.0, -40.0, 3.25])), False))


def test_vectorised_decode_equals_cantools_on_every_signal_kind():
    rng = np.random.default_rng(12)
    for _ in range(400):
        length_bytes = int(rng.choice([1, 2, 8, 12, 64]))
        sig = _random_signal(rng, length_bytes)
        msg = Message(0x123, "M", length_bytes, [sig], strict=False)
        data = rng.integers(0, 256, (8, length_bytes), dtype=np.uint8)
        ref = [msg.decode(bytes(r), decode_choices=False)["S"] for r in data]
        np.testing.assert_allclose(physical(data, sig), ref, rtol=1e-12,
                                   err_msg=f"{sig.byte_order} start {sig.start} length {sig.length}")
    # IEEE floats, Intel and Motorola
    for order, start in (("little_endian", 0), ("big_endian", 7)):
        for bits in (32, 64):
            sig = Signal("F", start, bits, byte_order=order, is_signed=False,
                         conversion=LinearConversion(1.0, 0.0, True))
            msg = Message(1, "F", 8, [sig], strict=False)
            vals = rng.normal(0, 1e3, 6)
            data = np.frombuffer(b"".join(msg.encode({"F": v}) for v in vals), np.uint8).reshape(6, 8)
            ref = [msg.decode(bytes(r))["F"] for r in data]
            np.testing.assert_array_equal(physical(data, sig), ref)


def _read(tmp_path, log, **kw):
    blf = write_blf(log, tmp_path / "run.blf", tmp_path / "vehicle.dbc", **kw)
    return blf, read_log(blf, config_with({"can": can_map()}, tmp_path / "vehicle.toml"))


def test_blf_reads_back_in_si(tmp_path):
    log = scenario_window("normal", 30.0, 32.0)
    _, got = _read(tmp_path, log)
    assert got.provenance.format == "blf"
    assert got.provenance.epoch and got.provenance.start_ns == EPOCH_NS
    assert got.n == log.n
    np.testing.assert_allclose(got.time, log.time, atol=1e-6)
    inner = slice(1, -1)  # the first sample of later bus slots is held, not interpolated
    np.testing.assert_allclose(got.voltage[:, 0], log.voltage[:, 0], atol=1e-3)  # the base: 2 mV steps
    # the other messages are 40-280 µs later on the bus: interpolated back, within a fraction of
    # the sensors' noise (50 mV, 50 mA) and well inside the encoders' resolution
    np.testing.assert_allclose(got.voltage[inner], log.voltage[inner], atol=0.03)
    np.testing.assert_allclose(got.current[inner], log.current[inner], atol=0.05)
    np.testing.assert_allclose(got.motor_angle[inner], log.motor_angle[inner], atol=1e-2)
    np.testing.assert_allclose(got.wheel_angle[inner], log.wheel_angle[inner], atol=1e-3)
    np.testing.assert_allclose(got.vehicle["speed"][inner], log.vehicle["speed"][inner], atol=2e-3)
    assert "current_fl (mA → A)" in " ".join(got.provenance.notes)


def test_asc_and_multiplexed_signals(tmp_path):
    """An ASC log (python-can's ASCWriter) with the four voltages in one message multiplexed by
    wheel index, and the currents' sign reversed by the map."""
    db = mux_dbc(tmp_path / "v.dbc")
    rng = np.random.default_rng(5)
    n = 300
    t = np.arange(n) / 100.0
    u = np.round(rng.uniform(10, 14, (n, 4)), 2)
    i = np.round(rng.uniform(-5, 5, (n, 4)), 2)
    with can.ASCWriter(str(tmp_path / "run.asc")) as out:
        for k in range(n):
            for j, w in enumerate(WHEELS):
                data = db.get_message_by_name("VOLTS").encode({"WHEEL": j, f"U_{w.upper()}": u[k, j]})
                out.on_message_received(can.Message(timestamp=1000.0 + t[k] + 1e-4 * j, arbitration_id=0x300,
                                                    is_extended_id=False, data=data, channel=0))
            data = db.get_message_by_name("AMPS").encode({f"I_{w.upper()}": i[k, j] for j, w in enumerate(WHEELS)})
            out.on_message_received(can.Message(timestamp=1000.0 + t[k] + 5e-4, arbitration_id=0x301,
                                                is_extended_id=False, data=data, channel=0))
            angles = db.get_message_by_name("AMPS").encode({f"I_{w.upper()}": 0.0 for w in WHEELS})
            out.on_message_received(can.Message(timestamp=1000.0 + t[k] + 6e-4, arbitration_id=0x302,
                                                is_extended_id=False, data=angles, channel=0))
    m = mux_can_map("v.dbc")
    got = read_log(tmp_path / "run.asc", config_with({"can": m}, tmp_path / "c.toml"))
    assert not got.provenance.epoch
    np.testing.assert_allclose(got.voltage[:, 0], u[:, 0], atol=1e-9)  # the base: exact
    np.testing.assert_allclose(got.voltage[5:-5, 1:], u[5:-5, 1:], atol=0.5)  # interpolated 0.1-0.3 ms on
    np.testing.assert_allclose(got.current[5:-5], -i[5:-5], atol=0.5)


def test_can_errors(tmp_path):
    log = scenario_window("normal", 30.0, 30.2)
    blf = write_blf(log, tmp_path / "run.blf", tmp_path / "vehicle.dbc")
    with pytest.raises(LogError, match=r"a CAN log needs a \[signals\.can\] section"):
        read_log(blf)
    m = can_map()
    m["voltage_fl"] = {"message": "INV_FL_STATUS", "signal": "DC_VOLTS"}
    with pytest.raises(LogError, match=r"signals\.can\.voltage_fl: message INV_FL_STATUS has no signal 'DC_VOLTS' "
                                       r"\(it has DC_VOLTAGE, DC_CURRENT\)"):
        read_log(blf, config_with({"can": m}, tmp_path / "c.toml"))
    m["voltage_fl"] = {"message": "INV_XX", "signal": "DC_VOLTAGE"}
    with pytest.raises(LogError, match=r"no message 'INV_XX' in .*vehicle\.dbc"):
        read_log(blf, config_with({"can": m}, tmp_path / "c.toml"))
    with pytest.raises(LogError, match=r"the DBC .*nowhere\.dbc named by \[signals\.can\] dbc does not exist"):
        read_log(blf, config_with({"can": can_map("nowhere.dbc")}, tmp_path / "c.toml"))
    m = can_map()
    m["voltage_fl"] = {"message": "MOT_FL_POS", "signal": "MOTOR_ANGLE"}
    with pytest.raises(LogError, match=r"MOT_FL_POS\.MOTOR_ANGLE \(voltage_fl\): unit 'deg' cannot be converted to V"):
        read_log(blf, config_with({"can": m}, tmp_path / "c.toml"))
    m = can_map()
    m["voltage_fl"] = {**m["voltage_fl"], "channel": 3}
    with pytest.raises(LogError, match=r"missing required signal: voltage_fl \(INV_FL_STATUS\.DC_VOLTAGE\)"):
        read_log(blf, config_with({"can": m}, tmp_path / "c.toml"))
    cut = tmp_path / "cut.blf"
    cut.write_bytes(blf.read_bytes()[:100])  # the file header only
    with pytest.raises(LogError, match=r"none of the mapped messages is in the log \(INV_FL_STATUS, "):
        read_log(cut, config_with({"can": can_map()}, tmp_path / "vehicle.toml"))
    cut.write_bytes(b"LOGG" + bytes(200))
    with pytest.raises(LogError, match="cannot read CAN log"):
        read_log(cut, config_with({"can": can_map()}, tmp_path / "vehicle.toml"))


def test_mdf4_bus_logging_decoded_with_the_dbc(tmp_path):
    """CAN frames logged inside an MDF4 file (python-can's MF4Writer): a configuration with
    [signals.can] and no [signals.mdf] decodes them with the DBC, as a BLF."""
    log = scenario_window("normal", 30.0, 31.0)
    mf4 = write_blf(log, tmp_path / "bus.mf4", tmp_path / "vehicle.dbc")
    got = read_log(mf4, config_with({"can": can_map()}, tmp_path / "vehicle.toml"))
    assert got.provenance.format == "mf4" and got.provenance.epoch
    assert [s.name for s in got.provenance.sources][:2] == ["INV_FL_STATUS [0]", "INV_FR_STATUS [0]"]
    np.testing.assert_allclose(got.voltage[:, 0], log.voltage[:, 0], atol=1e-3)
    np.testing.assert_allclose(got.current[1:-1], log.current[1:-1], atol=0.05)

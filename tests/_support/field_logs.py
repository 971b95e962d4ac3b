"""Short windows of the shipped scenarios, written the way field loggers write them (epoch time
stamps, other units), for the reader tests of every format."""

from __future__ import annotations

import dataclasses
from functools import lru_cache
from pathlib import Path

import numpy as np

from bgfdi_cli.config import DEFAULT_CONFIG, VehicleConfig, parse_config
from bgfdi_cli.logs import Log, read_log, write_log

SAMPLE_LOGS = Path(__file__).resolve().parents[2] / "sample_logs"

#: an epoch start [s] (2027-01-15T08:00:00Z) and the same in ns
EPOCH_S = 1_800_000_000
EPOCH_NS = EPOCH_S * 1_000_000_000


@lru_cache(maxsize=8)
def scenario_window(name: str, start_s: float, end_s: float) -> Log:
    """The samples of ``sample_logs/<name>.csv.gz`` in [start_s, end_s), time rebased to 0
    (rounded to the CSV's 1 µs grid, so that a written copy reads back the same instants)."""
    log = read_log(SAMPLE_LOGS / f"{name}.csv.gz")
    k = (log.time >= start_s) & (log.time < end_s)
    t = np.round(log.time[k] - log.time[k][0], 6)
    return dataclasses.replace(
        log, time=t, voltage=log.voltage[k], current=log.current[k], motor_angle=log.motor_angle[k],
        wheel_angle=log.wheel_angle[k], vehicle={s: v[k] for s, v in log.vehicle.items()},
        valid=log.valid[k], masked=(), vehicle_valid={})


def write_epoch_csv(log: Log, path: Path, offset_s: int = EPOCH_S) -> Path:
    """``log`` as a canonical CSV with ``offset_s`` added to every time cell exactly (as text:
    whole seconds added to the integer part, the 6 decimals kept)."""
    write_log(log, path)
    lines = path.read_text(encoding="ascii").splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        cell, rest = line.split(",", 1)
        whole, frac = cell.split(".")
        out.append(f"{int(whole) + offset_s}.{frac},{rest}")
    path.write_text("\n".join(out) + "\n", encoding="ascii")
    return path


def config_with(signals: dict, path: str | Path = "<test>") -> VehicleConfig:
    """The reference configuration with its ``[signals]`` sections replaced by ``signals``
    (``csv`` and ``mcap`` default to the reference's); ``path`` anchors a relative DBC."""
    import tomllib

    doc = tomllib.loads(DEFAULT_CONFIG.read_text(encoding="utf-8"))
    doc["signals"] = {**doc["signals"], **signals}
    return parse_config(doc, str(path))


#: channel names of the field-style MDF files: canonical stem → (name pattern, unit, factor from SI)
MDF_CHANNELS = {
    "voltage": ("INV_{W}_UDC", "V", 1.0),
    "current": ("INV_{W}_IDC", "mA", 1000.0),
    "motor_angle": ("MOT_{W}_ANGLE", "deg", 180.0 / np.pi),
    "wheel_angle": ("WHL_{W}_ANGLE", "deg", 180.0 / np.pi),
}


def mdf_map() -> dict:
    """``[signals.mdf]`` for :func:`write_mdf`'s files (units come from the file)."""
    from bgfdi_cli import WHEELS

    m = {f"{stem}_{w}": name.format(W=w.upper()) for stem, (name, _, _) in MDF_CHANNELS.items()
         for w in WHEELS}
    m["speed"] = "VEH_SPEED"
    m["yaw_rate"] = "VEH_YAW_RATE"
    return m


def write_mdf(log: Log, path: Path, *, start_s: int = EPOCH_S, version: str = "4.10",
              vehicle_every: int = 4) -> Path:
    """``log`` as an MDF file written by asammdf's own writer: the traction channels (angles in
    degrees, currents in mA) in group 0 at the log's rate, ``VEH_SPEED`` [km/h] and
    ``VEH_YAW_RATE`` [deg/s] in group 1 at a quarter of it, start time ``start_s`` (UTC)."""
    import datetime as dt

    from asammdf import MDF, Signal

    from bgfdi_cli import WHEELS

    mdf = MDF(version=version)
    t = np.asarray(log.time, dtype=float)
    traction = []
    for stem, (name, unit, k) in MDF_CHANNELS.items():
        arr = getattr(log, stem)
        for j, w in enumerate(WHEELS):
            traction.append(Signal(np.ascontiguousarray(arr[:, j]) * k, t, name=name.format(W=w.upper()),
                                   unit=unit))
    mdf.append(traction, comment="traction")
    tv = t[::vehicle_every]
    vehicle = [Signal(np.asarray(log.vehicle["speed"])[::vehicle_every] * 3.6, tv, name="VEH_SPEED",
                      unit="km/h")]
    if "yaw_rate" in log.vehicle:  # in degrees per second, as loggers write it
        vehicle.append(Signal(np.degrees(np.asarray(log.vehicle["yaw_rate"]))[::vehicle_every], tv,
                              name="VEH_YAW_RATE", unit="deg/s"))
    mdf.append(vehicle, comment="vehicle")
    mdf.start_time = dt.datetime.fromtimestamp(start_s, tz=dt.UTC)
    mdf.save(path, overwrite=True)
    mdf.close()
    return path


def vehicle_dbc():
    """A cantools database of a field-style vehicle: per wheel an inverter status (voltage, current
    in mA, Intel byte order) and a position message (motor angle Motorola, wheel angle Intel,
    degrees), and a vehicle dynamics message (speed in km/h, yaw rate in deg/s)."""
    from cantools.database.can import Database, Message, Signal
    from cantools.database.conversion import LinearConversion

    from bgfdi_cli import WHEELS

    def sig(name, start, length, scale, unit, *, signed=True, order="little_endian"):
        return Signal(name, start, length, byte_order=order, is_signed=signed, unit=unit,
                      conversion=LinearConversion(scale, 0.0, False))

    msgs = []
    for j, w in enumerate(WHEELS):
        msgs.append(Message(0x100 + j, f"INV_{w.upper()}_STATUS", 8, [
            sig("DC_VOLTAGE", 0, 16, 0.002, "V", signed=False),
            sig("DC_CURRENT", 16, 24, 0.1, "mA")]))
        msgs.append(Message(0x110 + j, f"MOT_{w.upper()}_POS", 8, [
            sig("MOTOR_ANGLE", 7, 32, 0.001, "deg", order="big_endian"),
            sig("WHEEL_ANGLE", 32, 32, 0.0001, "deg")]))
    msgs.append(Message(0x200, "VEH_DYN", 8, [sig("SPEED", 0, 16, 0.001, "km/h", signed=False),
                                              sig("YAW_RATE", 16, 16, 0.001, "deg/s")]))
    return Database(messages=msgs)


def can_map(dbc: str = "vehicle.dbc") -> dict:
    """``[signals.can]`` for :func:`write_blf`'s logs."""
    from bgfdi_cli import WHEELS

    m: dict = {"dbc": dbc}
    for w in WHEELS:
        W = w.upper()  # noqa: N806
        m[f"voltage_{w}"] = {"message": f"INV_{W}_STATUS", "signal": "DC_VOLTAGE"}
        m[f"current_{w}"] = {"message": f"INV_{W}_STATUS", "signal": "DC_CURRENT"}
        m[f"motor_angle_{w}"] = {"message": f"MOT_{W}_POS", "signal": "MOTOR_ANGLE"}
        m[f"wheel_angle_{w}"] = {"message": f"MOT_{W}_POS", "signal": "WHEEL_ANGLE"}
    m["speed"] = {"message": "VEH_DYN", "signal": "SPEED"}
    m["yaw_rate"] = {"message": "VEH_DYN", "signal": "YAW_RATE"}
    return m


def write_blf(log: Log, path: Path, dbc_path: Path, *, start_s: float = EPOCH_S,
              vehicle_every: int = 2) -> Path:
    """``log`` as a BLF written by python-can's BLFWriter (``.mf4``: its MF4Writer, CAN bus logging in
    MDF4; ``.asc``: its ASCWriter), frames encoded by cantools with
    :func:`vehicle_dbc` (also written to ``dbc_path``): every traction message once per sample
    (the log's 200 Hz), each 40 µs after the previous one on the bus; ``VEH_DYN`` every
    ``vehicle_every`` samples (100 Hz)."""
    import can

    from bgfdi_cli import WHEELS

    db = vehicle_dbc()
    dbc_path.write_text(db.as_dbc_string(), encoding="ascii")
    deg = 180.0 / np.pi
    t = np.asarray(log.time, dtype=float)

    def at(x: np.ndarray, slot: int) -> np.ndarray:
        """The signal at the frame times of bus slot ``slot`` (each frame samples its own instant)."""
        return np.interp(t + 40e-6 * slot, t, np.asarray(x, dtype=float))

    frames = []  # (slot, message, {signal: values (n,)}, every)
    for j, w in enumerate(WHEELS):
        W = w.upper()  # noqa: N806
        frames.append((f"INV_{W}_STATUS", {"DC_VOLTAGE": log.voltage[:, j], "DC_CURRENT": 1000.0 * log.current[:, j]}, 1))
        frames.append((f"MOT_{W}_POS", {"MOTOR_ANGLE": deg * log.motor_angle[:, j],
                                        "WHEEL_ANGLE": deg * log.wheel_angle[:, j]}, 1))
    frames.append(("VEH_DYN", {"SPEED": 3.6 * np.asarray(log.vehicle["speed"]),
                               "YAW_RATE": deg * np.asarray(log.vehicle["yaw_rate"])}, vehicle_every))
    sampled = [(db.get_message_by_name(name), {k: at(v, slot) for k, v in values.items()}, every)
               for slot, (name, values, every) in enumerate(frames)]
    writer = {".blf": can.BLFWriter, ".mf4": can.MF4Writer, ".asc": can.ASCWriter}[path.suffix]
    with writer(str(path)) as out:
        for k in range(t.shape[0]):
            for slot, (m, values, every) in enumerate(sampled):
                if k % every:
                    continue
                out.on_message_received(can.Message(
                    timestamp=start_s + t[k] + 40e-6 * slot, arbitration_id=m.frame_id, is_extended_id=False,
                    data=m.encode({n: float(v[k]) for n, v in values.items()}, scaling=True, strict=False),
                    channel=0))
    return path


def mux_dbc(path: Path) -> object:
    """A DBC written to ``path``: the four voltages in one 3-byte message ``VOLTS`` (0x300)
    multiplexed by wheel index (``WHEEL``, 0–3; 0.01 V a count), the four currents in ``AMPS``
    (0x301; 0.01 A a count); its cantools Database."""
    from cantools.database.can import Database, Message, Signal
    from cantools.database.conversion import LinearConversion

    from bgfdi_cli import WHEELS

    mux = Signal("WHEEL", 0, 8, is_multiplexer=True, is_signed=False)
    sigs = [mux] + [Signal(f"U_{w.upper()}", 8, 16, is_signed=False, multiplexer_ids=[j], multiplexer_signal="WHEEL",
                           conversion=LinearConversion(0.01, 0.0, False), unit="V") for j, w in enumerate(WHEELS)]
    sigs_i = [Signal(f"I_{w.upper()}", 16 * j, 16, is_signed=True, unit="A",
                     conversion=LinearConversion(0.01, 0.0, False)) for j, w in enumerate(WHEELS)]
    db = Database(messages=[Message(0x300, "VOLTS", 3, sigs, strict=False), Message(0x301, "AMPS", 8, sigs_i)])
    path.write_text(db.as_dbc_string())
    return db


def mux_can_map(dbc: str) -> dict:
    """``[signals.can]`` for :func:`mux_dbc`'s messages: the voltages by multiplexer value, the
    currents with their sign reversed, the angles taken from the currents (in rad)."""
    from bgfdi_cli import WHEELS

    m: dict = {"dbc": dbc}
    for w in WHEELS:
        m[f"voltage_{w}"] = {"message": "VOLTS", "signal": f"U_{w.upper()}"}
        m[f"current_{w}"] = {"message": "AMPS", "signal": f"I_{w.upper()}", "scale": -1}
        m[f"motor_angle_{w}"] = {"message": "AMPS", "signal": f"I_{w.upper()}", "unit": "rad"}
        m[f"wheel_angle_{w}"] = {"message": "AMPS", "signal": f"I_{w.upper()}", "unit": "rad"}
    return m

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
    return m


def write_mdf(log: Log, path: Path, *, start_s: int = EPOCH_S, version: str = "4.10",
              vehicle_every: int = 4) -> Path:
    """``log`` as an MDF file written by asammdf's own writer: the traction channels (angles in
    degrees, currents in mA) in group 0 at the log's rate, ``VEH_SPEED`` [km/h] in group 1 at a
    quarter of it, start time ``start_s`` (UTC)."""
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
    mdf.append([Signal(np.asarray(log.vehicle["speed"])[::vehicle_every] * 3.6, tv, name="VEH_SPEED",
                       unit="km/h")], comment="vehicle")
    mdf.start_time = dt.datetime.fromtimestamp(start_s, tz=dt.UTC)
    mdf.save(path, overwrite=True)
    mdf.close()
    return path

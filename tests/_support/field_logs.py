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

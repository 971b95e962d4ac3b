"""Log formats: detection from the file name, canonical column order, fixed decimal formatting."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.config import VEHICLE_SIGNALS, WHEEL_SIGNALS
from bgfdi_cli.errors import LogError

if TYPE_CHECKING:
    from bgfdi_cli.logs._types import Log

#: Recognised formats, longest suffix first.
FORMATS: tuple[str, ...] = ("csv.gz", "csv.zst", "csv", "mcap", "parquet", "mf4", "mdf", "dat",
                            "blf", "asc", "trc")

#: the reader family of the formats that are not their own (ASAM MDF 4/3; CAN logs of python-can)
FORMAT_KINDS: dict[str, str] = {"mf4": "mdf", "mdf": "mdf", "dat": "mdf",
                                "blf": "can", "asc": "can", "trc": "can"}

#: Required canonical signals, in canonical order (voltage_fl … wheel_angle_rr).
REQUIRED_SIGNALS: tuple[str, ...] = tuple(f"{s}_{w}" for s in WHEEL_SIGNALS for w in WHEELS)

#: Decimal places written per signal stem (CSV cells and MCAP JSON values alike), so output is
#: deterministic and compresses well, and a CSV and an MCAP written from one log read back equal:
#: time 1 µs; voltage 1 mV (sensor noise ~50 mV); current 0.1 mA (noise ~50 mA); angles 1e-7 rad
#: (the 65536-count wheel encoder resolves 9.6e-5 rad); speed 0.1 mm/s; yaw rate 1e-5 rad/s;
#: x, y 0.1 mm; heading 1e-5 rad.
DECIMALS: dict[str, int] = {
    "time": 6,
    "voltage": 3,
    "current": 4,
    "motor_angle": 7,
    "wheel_angle": 7,
    "speed": 4,
    "yaw_rate": 5,
    "x": 4,
    "y": 4,
    "heading": 5,
}


def decimals(signal: str) -> int:
    """Decimal places for a canonical signal name (``current_rl`` → 4)."""
    stem = signal.rsplit("_", 1)[0] if signal.endswith(tuple(f"_{w}" for w in WHEELS)) else signal
    return DECIMALS[stem]


def detect_format(path: str | os.PathLike[str]) -> str:
    """The log format from the file name: one of :data:`FORMATS` (``csv``, ``csv.gz``, ``csv.zst``,
    ``mcap``, ``parquet``, MDF ``mf4``/``mdf``/``dat``, CAN ``blf``/``asc``/``trc``).

    Raises
    ------
    LogError
        The suffix is none of those.
    """
    name = Path(path).name.lower()
    for fmt in FORMATS:
        if name.endswith("." + fmt):
            return fmt
    raise LogError(
        "unknown format (expected a .csv, .csv.gz, .csv.zst, .mcap, .parquet, MDF .mf4/.mdf/.dat "
        "or CAN .blf/.asc/.trc file name)", path
    )


def canonical_columns(vehicle: tuple[str, ...] | list[str]) -> list[str]:
    """CSV column order: time, the 16 per-wheel signals, then the present vehicle signals."""
    return ["time", *REQUIRED_SIGNALS, *(v for v in VEHICLE_SIGNALS if v in vehicle)]


def signal_columns(log: Log) -> dict[str, np.ndarray]:
    """Canonical signal → float array (n,), as a writer should write it.

    Samples the loader filled (masked intervals ``"nan <signal>, ..."`` and ``vehicle_valid``
    False) are NaN again, so that reading, then writing a log keeps its missing values missing.
    """
    out: dict[str, np.ndarray] = {}
    for stem in WHEEL_SIGNALS:
        a = np.asarray(getattr(log, stem), dtype=float)
        for j, w in enumerate(WHEELS):
            out[f"{stem}_{w}"] = a[:, j]
    for v in VEHICLE_SIGNALS:
        if v in log.vehicle:
            out[v] = np.asarray(log.vehicle[v], dtype=float)
    copied: set[str] = set()
    t = log.time
    for m in log.masked:
        if not m.reason.startswith("nan "):
            continue
        i0 = int(np.searchsorted(t, m.start_s, side="left"))
        i1 = int(np.searchsorted(t, m.end_s, side="right"))
        for sig in m.reason[4:].split(", "):
            if sig in out:
                if sig not in copied:
                    out[sig] = out[sig].copy()
                    copied.add(sig)
                out[sig][i0:i1] = np.nan
    for v, ok in log.vehicle_valid.items():
        if v in out:
            out[v] = np.where(np.asarray(ok, dtype=bool), out[v], np.nan)
    return out

"""A CSV log with every kind of hole the loader handles, for the block reader and streamed diagnosis."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from _support.logs import synthetic_log
from bgfdi_cli.logs import write_log


def gappy_csv(tmp_path: Path, suffix: str = ".csv") -> Path:
    """A CSV with NaN runs across reader batches, a 50 Hz speed column, an empty heading, a gap."""
    n = 12000
    t = np.arange(n) / 1000.0
    t[7000:] += 0.5  # a gap of 0.5 s
    log = synthetic_log(n, time=t, seed=3)
    cur = log.current.copy()
    cur[2990:3110, 2] = np.nan  # a run crossing several small batches
    cur[5, 0] = np.nan
    cur[-3:, 1] = np.nan  # held at the end
    volt = log.voltage.copy()
    volt[:4, 3] = np.nan  # held at the start
    speed = np.full(n, np.nan)
    speed[::20] = np.round(2.0 + np.sin(t[::20]), 4)
    speed[8000:8400] = np.nan  # a hole in the sparse signal: masked
    yaw = log.vehicle["yaw_rate"].copy()
    yaw[100:130] = np.nan
    log = dataclasses.replace(log, current=cur, voltage=volt,
                              vehicle={"speed": speed, "yaw_rate": yaw, "heading": np.full(n, np.nan)})
    path = tmp_path / f"gappy{suffix}"
    write_log(log, path)
    return path

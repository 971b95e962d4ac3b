"""A CSV log with every kind of hole the loader handles, for the block reader and streamed diagnosis;
and the check that a block reader's blocks are the whole log's rows."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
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


def assert_blocks_are_the_whole_log(whole, blocked, rows: int, overlap: int) -> int:
    """Every block of ``blocked`` (a BlockedLog) holds the rows of ``whole`` (the log on its
    uniform time base) bit for bit, and the whole log's time base, masks and provenance; returns
    the number of blocks."""
    assert blocked.n == whole.n and blocked.dt == whole.dt
    assert np.array_equal(blocked.time, whole.time)
    assert blocked.provenance == whole.provenance
    assert blocked.masked == whole.masked
    assert blocked.vehicle == tuple(whole.vehicle)
    parts: dict[str, list[np.ndarray]] = {}
    count = 0
    end = 0
    for b in blocked.blocks(rows, overlap):
        count += 1
        lg = b.log
        assert b.lo == end and b.start == max(0, b.lo - overlap)
        assert b.start + lg.n == min(whole.n, b.hi + overlap)
        assert lg.dt == whole.dt
        end = b.hi
        window = slice(b.start, b.start + lg.n)
        for name in ("time", "voltage", "current", "motor_angle", "wheel_angle", "valid"):
            np.testing.assert_array_equal(getattr(lg, name), getattr(whole, name)[window], err_msg=name)
        for s, v in whole.vehicle.items():
            np.testing.assert_array_equal(lg.vehicle[s], v[window], err_msg=s)
            ok = whole.vehicle_valid.get(s)
            got = lg.vehicle_valid.get(s)
            if ok is None:
                assert got is None
            else:
                np.testing.assert_array_equal(got if got is not None else True, ok[window], err_msg=s)
        for name in ("current", "wheel_angle"):
            parts.setdefault(name, []).append(getattr(lg, name)[b.inner])
    assert end == whole.n
    for name, chunks in parts.items():
        np.testing.assert_array_equal(np.concatenate(chunks), getattr(whole, name))
    return count


def interrupt_at(k: int) -> tuple[Callable[[], None], dict[str, int]]:
    """A stand-in for ``cancel.checkpoint`` that raises KeyboardInterrupt at its ``k``-th call,
    and the count of its calls (``calls["n"]``)."""
    calls = {"n": 0}

    def checkpoint() -> None:
        calls["n"] += 1
        if calls["n"] == k:
            raise KeyboardInterrupt

    return checkpoint, calls


#: the files of a diagnosis compared between the whole-log and the block path
DIAGNOSE_FILES = ("alarms.csv", "alarms.parquet", "residuals.parquet", "summary.json", "report.pdf")


def assert_diagnose_writes_the_whole_log_bytes(log: Path, conf: Path, tmp_path: Path, monkeypatch,
                                               code: int = 1) -> None:
    """``bgfdi diagnose --config conf log`` in blocks (``BGFDI_STREAM=1``, blocks of 2000 rows;
    checked to be read so) and whole (``0``): exit ``code`` on both, every output file the same
    bytes, the PDF report included."""
    from click.testing import CliRunner

    import bgfdi_cli.diagnosis._stream as stream
    from bgfdi_cli.cli import main
    from bgfdi_cli.config import load_config
    from bgfdi_cli.logs import BlockedLog, open_log

    monkeypatch.setattr(stream, "BLOCK_ROWS", 2000)
    monkeypatch.setenv("BGFDI_STREAM", "1")
    assert isinstance(open_log(log, load_config(conf)), BlockedLog)  # the streamed run below is in blocks
    for stream_env, out in (("0", "whole"), ("1", "blocks")):
        res = CliRunner().invoke(main, ["-q", "diagnose", "--config", str(conf), str(log), "-o", str(tmp_path / out)],
                                 env={"SOURCE_DATE_EPOCH": "1700000000", "BGFDI_STREAM": stream_env})
        assert res.exit_code == code, res.output
    for f in DIAGNOSE_FILES:
        assert (tmp_path / "whole" / f).read_bytes() == (tmp_path / "blocks" / f).read_bytes(), f

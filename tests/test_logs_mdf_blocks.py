"""MDF logs read in blocks (logs/_blocks_mdf.py) against the whole-log loader on its uniform time
base: the same rows bit for bit, the same provenance; ``bgfdi diagnose`` writing the same bytes
streamed (``BGFDI_STREAM=1``) and whole (``0``). Files come from asammdf's own writer: MDF 4
(compressed and not) and MDF 3, the vehicle group at a quarter of the traction group's rate."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from _support.field_logs import config_with, mdf_map, scenario_window, write_mdf
from _support.stream_logs import (
    assert_blocks_are_the_whole_log,
    assert_diagnose_writes_the_whole_log_bytes,
    interrupt_at,
)

import bgfdi_cli.logs._block_feed as block_feed
import bgfdi_cli.logs._blocks_mdf as blocks_mdf
from bgfdi_cli.config import DEFAULT_CONFIG
from bgfdi_cli.logs import (
    BlockedLog,
    Log,
    StreamUnsupported,
    open_blocks,
    open_log,
    read_log,
    uniform_time_base,
)

CFG = config_with({"mdf": mdf_map()})


@pytest.fixture(autouse=True)
def _small_pieces(monkeypatch) -> None:
    monkeypatch.setattr(block_feed, "BATCH_ROWS", 900)  # many batches, not one per log
    monkeypatch.setattr(blocks_mdf, "RECORDS", 700)  # many ranges of records per group


def assert_blocks_are_whole(path: Path, cfg=CFG, rows: int = 1700, overlap: int = 250) -> BlockedLog:
    blocked = open_blocks(path, cfg)
    assert assert_blocks_are_the_whole_log(uniform_time_base(read_log(path, cfg)), blocked, rows, overlap) > 1
    return blocked


def _gappy(log: Log) -> Log:
    """NaN runs across ranges of records, a gap in time, a vehicle speed with a hole."""
    t = log.time.copy()
    t[1500:] += 0.5
    cur = log.current.copy()
    cur[690:720, 2] = np.nan  # across a range boundary (700 records)
    cur[3, 0] = np.nan
    cur[-2:, 1] = np.nan
    speed = log.vehicle["speed"].copy()
    speed[800:1000] = np.nan
    return dataclasses.replace(log, time=t, current=cur, vehicle={**log.vehicle, "speed": speed})


@pytest.mark.parametrize(("name", "version", "compression"),
                         [("run.mf4", "4.10", 0), ("run.mf4", "4.10", 2), ("run.mdf", "3.30", 0)])
def test_mdf_logs_in_blocks_equal_the_whole_log(tmp_path: Path, name: str, version: str, compression: int) -> None:
    from asammdf import MDF

    log = scenario_window("normal", 20.0, 36.0)  # 3200 rows at 200 Hz, speed at 50 Hz
    p = write_mdf(log, tmp_path / name, version=version)
    if compression:
        mdf = MDF(p)
        q = tmp_path / f"deflate-{name}"
        mdf.save(q, overwrite=True, compression=compression)
        mdf.close()
        p = q
    blocked = assert_blocks_are_whole(p)
    assert blocked.provenance.epoch and "speed, yaw_rate from group 1" in " ".join(blocked.provenance.notes)


def test_gaps_missing_values_and_the_maps_scaling_in_blocks(tmp_path: Path) -> None:
    p = write_mdf(_gappy(scenario_window("puncture_rl", 44.0, 56.0)), tmp_path / "gappy.mf4")
    blocked = assert_blocks_are_whole(p)
    assert blocked.masked  # the gap and the speed's hole are masked, as the whole log masks them
    m = mdf_map()
    m["current_fl"] = {"channel": "INV_FL_IDC", "scale": -1}
    m["voltage_rr"] = {"channel": "INV_RR_UDC", "unit": "mV"}
    assert_blocks_are_whole(p, config_with({"mdf": m}))


def test_a_converted_integer_channel_with_invalid_samples_in_blocks(tmp_path: Path) -> None:
    """int16 counts with a linear conversion in a group of their own, invalidation bits across a
    range boundary (700 records): the invalid samples are missing on both paths, with one warning."""
    from asammdf import MDF, Signal

    log = scenario_window("normal", 20.0, 36.0)
    p = write_mdf(log, tmp_path / "run.mf4")
    raw = np.round(log.voltage[:, 0] / 0.01).astype(np.int16)
    bad = np.zeros(raw.shape[0], dtype=bool)
    bad[695:706] = True
    mdf = MDF(p)
    mdf.append([Signal(raw, log.time, name="VOLT_FL_RAW", unit="V", conversion={"a": 0.01, "b": 0.0},
                       invalidation_bits=bad)])
    q = tmp_path / "invalid.mf4"
    mdf.save(q, overwrite=True, compression=2)
    mdf.close()
    m = mdf_map()
    m["voltage_fl"] = {"channel": "VOLT_FL_RAW", "group": 2}
    blocked = assert_blocks_are_whole(q, config_with({"mdf": m}))
    assert "samples the file marks invalid, read as missing: voltage_fl 11" in blocked.provenance.warnings


def test_mdf_logs_that_cannot_be_streamed_say_why_and_are_read_whole(tmp_path: Path, monkeypatch) -> None:
    from asammdf import MDF, Signal

    log = scenario_window("normal", 20.0, 26.0)
    p = write_mdf(log, tmp_path / "run.mf4")
    mdf = MDF(p)
    mdf.append([Signal(np.array([b"a", b"b", b"c"]), np.arange(3.0), name="INV_FL_UDC", unit="V", encoding="utf-8")])
    text = tmp_path / "text.mf4"
    mdf.save(text, overwrite=True)
    mdf.close()
    m = mdf_map()
    m["voltage_fl"] = {"channel": "INV_FL_UDC", "group": 2}
    cfg = config_with({"mdf": m})
    with pytest.raises(StreamUnsupported, match="holds .* values, not numbers"):
        open_blocks(text, cfg)
    bad = tmp_path / "cut.mf4"
    bad.write_bytes(p.read_bytes()[:4000])
    with pytest.raises(StreamUnsupported, match="reported by the whole-log reader|needs the whole-log reader"):
        open_blocks(bad, CFG)
    mdf = MDF(p)
    mdf.append([Signal(log.voltage[:, 0], log.time, name="INV_FL_UDC", unit="furlong")])
    furlong = tmp_path / "furlong.mf4"
    mdf.save(furlong, overwrite=True)
    mdf.close()
    with pytest.raises(StreamUnsupported, match="furlong.*reported by the whole-log reader"):
        open_blocks(furlong, cfg)
    monkeypatch.setenv("BGFDI_STREAM", "1")
    got = open_log(p, config_with({"mdf": {**mdf_map(), "voltage_fl": {"channel": "INV_FL_UDC", "unit": "kV"}}}))
    assert isinstance(got, BlockedLog)  # a unit the map gives is not a reason to read whole
    from bgfdi_cli.errors import LogError

    for path, conf, why in ((text, cfg, "holds .* values, not numbers"), (furlong, cfg, "furlong")):
        with pytest.raises(LogError, match=why):
            open_log(path, conf)  # read whole: the whole-log reader reports it


def test_open_log_streams_a_long_mdf_by_its_header(tmp_path: Path, monkeypatch) -> None:
    import bgfdi_cli.logs._blocks as blocks

    monkeypatch.delenv("BGFDI_STREAM", raising=False)
    p = write_mdf(scenario_window("normal", 20.0, 26.0), tmp_path / "run.mf4")  # 1200 records
    monkeypatch.setattr(blocks, "STREAM_MIN_SAMPLES", 1201)
    assert isinstance(open_log(p, CFG), Log)
    monkeypatch.setattr(blocks, "STREAM_MIN_SAMPLES", 1200)
    assert isinstance(open_log(p, CFG), BlockedLog)
    monkeypatch.setenv("BGFDI_STREAM", "0")
    assert isinstance(open_log(p, CFG), Log)


def test_an_interrupt_while_reading_leaves_no_file(tmp_path: Path, monkeypatch) -> None:
    from bgfdi_cli import cancel

    p = write_mdf(scenario_window("normal", 20.0, 36.0), tmp_path / "run.mf4")
    spill = tmp_path / "tmp"
    spill.mkdir()
    checkpoint, calls = interrupt_at(4)
    monkeypatch.setenv("TMPDIR", str(spill))
    monkeypatch.setattr("tempfile.tempdir", None)  # $TMPDIR read again
    monkeypatch.setattr(cancel, "checkpoint", checkpoint)
    with pytest.raises(KeyboardInterrupt):
        open_blocks(p, CFG)
    assert calls["n"] == 4 and not list(spill.iterdir())


def test_diagnose_streamed_mdf_writes_the_whole_log_bytes(tmp_path: Path, monkeypatch) -> None:
    """Every output file, the PDF report included, byte for byte (blocks of 2000 rows), on the
    puncture drive (an alarm) with holes."""
    p = write_mdf(_gappy(scenario_window("puncture_rl", 44.0, 56.0)), tmp_path / "gappy.mf4")
    conf = tmp_path / "vehicle.toml"
    lines = [f'{s} = "{c}"' for s, c in mdf_map().items()]
    conf.write_text(DEFAULT_CONFIG.read_text(encoding="utf-8") + "\n[signals.mdf]\n" + "\n".join(lines) + "\n",
                    encoding="utf-8")
    assert_diagnose_writes_the_whole_log_bytes(p, conf, tmp_path, monkeypatch)

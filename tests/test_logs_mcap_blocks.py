"""MCAP logs read in blocks (logs/mcap/blocks.py) against the whole-log loader on its uniform time
base (``uniform_time_base(read_log(path))``): the same rows bit for bit, the same provenance; and
``bgfdi diagnose`` writing the same bytes streamed (``BGFDI_STREAM=1``) and whole (``0``).

Files come from bgfdi's writer (``write_log``, which frames them as mcap's Writer does), from
mcap's own ``mcap.writer.Writer`` (JSON channels at their own rates and stamps), and from rosbags'
CDR serializer framed by mcap's Writer (:mod:`_support.ros2`), as the ROS 2 tests write them.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from _support.logs import synthetic_log
from _support.ros2 import drive_messages, drive_signal_map, typestore, write_mcap
from _support.stream_logs import assert_blocks_are_the_whole_log, gappy_csv, interrupt_at

import bgfdi_cli.logs._block_feed as block_feed
from bgfdi_cli import WHEELS
from bgfdi_cli.config import DEFAULT_CONFIG, load_config, parse_config
from bgfdi_cli.logs import (
    BlockedLog,
    Log,
    StreamUnsupported,
    open_blocks,
    open_log,
    read_log,
    uniform_time_base,
    write_log,
)
from bgfdi_cli.logs.mcap.canonical import T0_NS

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


@pytest.fixture(autouse=True)
def _small_batches(monkeypatch) -> None:
    monkeypatch.setattr(block_feed, "BATCH_ROWS", 900)  # many batches, not one per log


def assert_blocks_are_whole(path: Path, cfg=None, rows: int = 1700, overlap: int = 250) -> BlockedLog:
    blocked = open_blocks(path, cfg)
    assert assert_blocks_are_the_whole_log(uniform_time_base(read_log(path, cfg)), blocked, rows, overlap) > 1
    return blocked


def gappy_mcap(tmp_path: Path) -> Path:
    """bgfdi's MCAP of the gappy CSV log (NaN runs as missing fields, a gap in time, a 50 Hz speed
    on a 1 kHz /vehicle/state, an empty heading), /vehicle/state decimated to 100 Hz."""
    log = read_log(gappy_csv(tmp_path))
    nan = dataclasses.replace(log, current=np.where(log.valid[:, None], log.current, np.nan))
    path = tmp_path / "gappy.mcap"
    write_log(nan, path, vehicle_rate=100.0, metadata={"drive": {"driver": "test"}})
    return path


@pytest.mark.parametrize("name", ["puncture_rl.mcap", "field_drive.mcap"])
def test_sample_mcap_logs_in_blocks_equal_the_whole_log(name: str) -> None:
    assert_blocks_are_whole(SAMPLES / name)


def test_gaps_missing_values_and_a_decimated_topic_in_blocks(tmp_path: Path) -> None:
    path = gappy_mcap(tmp_path)
    blocked = assert_blocks_are_whole(path, rows=1100, overlap=300)
    notes = " ".join(blocked.provenance.notes)
    assert "interpolated linearly onto /traction/fl's time base" in notes and "gap" in notes
    assert any(m.reason.startswith("nan current") for m in blocked.masked)
    assert blocked.provenance.metadata == {"drive.driver": "test"}
    assert "heading" not in blocked.vehicle  # never logged: not a signal of the log


def _json_writer_log(path: Path, n: int = 9000, rr_from: int = 40, lost: tuple[int, int] = (5000, 5040),
                     shuffle_rr: bool = False, sequential: bool = False) -> None:
    """Four traction topics and a vehicle topic through ``mcap.writer.Writer``: each wheel's
    messages stamped with its own offset (0, 0.2, 0.4, 0.6 ms at 1 kHz), /traction/rr starting
    ``rr_from`` samples late and losing messages ``lost``, /vehicle/state at 50 Hz with jitter;
    64 KiB chunks; a metadata record. ``shuffle_rr``: two of /traction/rr's chunks' worth of
    messages swapped in the file (not in time order across chunks). ``sequential``: the topics one
    after the other in the file, each in time order (as a converter that writes topic by topic)."""
    from mcap.writer import CompressionType, Writer

    log = synthetic_log(n, seed=11)
    rng = np.random.default_rng(4)
    base = T0_NS + np.arange(n, dtype=np.int64) * 1_000_000
    schema = json.dumps({"type": "object"}).encode()
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD, chunk_size=1 << 16)
        w.start(profile="", library="test")
        sid = w.register_schema("bgfdi.TractionSample", "jsonschema", schema)
        chans = [w.register_channel(f"/traction/{wh}", "json", sid) for wh in WHEELS]
        vch = w.register_channel("/vehicle/state", "json", w.register_schema("bgfdi.VehicleState", "jsonschema", schema))
        msgs = []
        for j, ch in enumerate(chans):
            for k in range(n):
                if j == 3 and (k < rr_from or lost[0] <= k < lost[1]):
                    continue
                body = {s: float(getattr(log, s)[k, j]) for s in ("voltage", "current", "motor_angle", "wheel_angle")}
                msgs.append((int(base[k]) + 200_000 * j, ch, json.dumps(body).encode()))
        for k in range(0, n, 20):
            t = int(base[k]) + int(rng.integers(0, 300_000))
            msgs.append((t, vch, json.dumps({"speed": float(log.vehicle["speed"][k]),
                                             "yaw_rate": float(log.vehicle["yaw_rate"][k])}).encode()))
        msgs.sort(key=(lambda m: (m[1], m[0])) if sequential else (lambda m: m[0]))
        if shuffle_rr:
            rr = [i for i, m in enumerate(msgs) if m[1] == chans[3]]
            a, b = rr[1000:1500], rr[4000:4500]
            for i, j in zip(a, b, strict=True):
                msgs[i], msgs[j] = msgs[j], msgs[i]
        for t, ch, data in msgs:
            w.add_message(ch, t, data, t)
        w.add_metadata("vehicle", {"name": "test rig"})
        w.finish()


def test_a_file_of_mcaps_own_writer_with_topics_at_their_own_stamps(tmp_path: Path) -> None:
    path = tmp_path / "writer.mcap"
    _json_writer_log(path)
    blocked = assert_blocks_are_whole(path, rows=2000, overlap=100)
    notes = " ".join(blocked.provenance.notes)
    assert "time base trimmed" in notes and "fall in gaps of /traction/rr" in notes
    assert "resampled linearly onto a uniform" not in notes  # the time base is /traction/fl's own
    assert [s.name for s in blocked.provenance.sources][-1] == "/vehicle/state"


def test_topics_written_one_after_the_other_are_read_as_the_time_base_needs_them(tmp_path: Path,
                                                                               monkeypatch) -> None:
    """Each topic's chunks are read as the time base reaches them, not in file order: the rows
    waiting in the topics' buffers stay a chunk and a batch per topic (~530 + 900 rows here),
    less than one topic's length; in file order three topics would wait whole for the fourth."""
    from bgfdi_cli.logs import _block_feed
    from bgfdi_cli.logs.mcap.block_rows import Rows

    path = tmp_path / "sequential.mcap"
    n = 9000
    _json_writer_log(path, n=n, sequential=True)
    most = {"rows": 0}
    add = _block_feed.Feed.add
    feeds: list = []

    def counting(self, table):
        add(self, table)
        if self not in feeds:
            feeds.append(self)
        most["rows"] = max(most["rows"], sum(p.shape[0] for f in feeds for p in f.parts))

    monkeypatch.setattr(_block_feed.Feed, "add", counting)
    assert_blocks_are_whole(path, rows=2000, overlap=100)
    assert 0 < most["rows"] < n
    def in_file_order(self, summary):
        yield from sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)

    monkeypatch.setattr(Rows, "order", in_file_order)
    most["rows"] = 0
    feeds.clear()
    assert_blocks_are_whole(path, rows=2000, overlap=100)  # the same rows, read in file order ...
    assert most["rows"] > 3 * n  # ... with whole topics waiting


def test_units_and_scaling_of_the_signal_map_in_blocks(tmp_path: Path) -> None:
    """Topic values converted to SI before they are interpolated onto the time base, as the
    whole-log reader converts its sources (mA and a sign on a wheel's current, km/h on the speed
    of the 50 Hz vehicle topic)."""
    path = tmp_path / "writer.mcap"
    _json_writer_log(path, n=4000)
    doc = tomllib.loads(DEFAULT_CONFIG.read_text())
    doc["signals"]["mcap"] = {"current_fr": {"topic": "/traction/fr", "field": "current", "unit": "mA", "scale": -1},
                              "speed": {"topic": "/vehicle/state", "field": "speed", "unit": "km/h"}}
    blocked = assert_blocks_are_whole(path, parse_config(doc, "units.toml"))
    assert any(n.startswith("converted to SI as the signal map says: current_fr (mA → A, ·-1), speed (km/h")
               for n in blocked.provenance.notes)


@pytest.mark.parametrize("time", [None, "header.stamp"])
def test_a_ros2_bag_with_receive_jitter_in_blocks(tmp_path: Path, time: str | None) -> None:
    """JointState by joint name, a stamped array of voltages and a 50 Hz Odometry, each topic
    with its own receive delays. By log_time, the voltages' (jittered) times are the time base,
    resampled onto a uniform grid, the other topics interpolated onto it; by ``header.stamp``
    every topic has the sample times."""
    ts = typestore()
    log = synthetic_log(n=2400, rate=200.0, seed=6)
    topics, msgs = drive_messages(ts, log, t0_ns=T0_NS, jitter_ns=600_000, seed=3, odom_every=4)
    path = tmp_path / "drive.mcap"
    write_mcap(path, ts, topics, msgs, chunk_size=1 << 15)
    blocked = assert_blocks_are_whole(path, _ros2_cfg(time), rows=600, overlap=90)
    notes = blocked.provenance.notes
    if time is None:
        assert "jitter by up to 0.5" in notes[-1] and "resampled linearly onto a uniform 199.9" in notes[-1]
    else:
        assert not any("resampled" in n for n in notes)
        assert "speed, yaw_rate from /odom (600 samples at 50 Hz) interpolated" in " ".join(notes)


def _ros2_cfg(time: str | None = None):
    doc = tomllib.loads(DEFAULT_CONFIG.read_text())
    doc["signals"]["mcap"] = drive_signal_map(time)
    return parse_config(doc, "ros2.toml")


def test_logs_that_cannot_be_streamed_say_why_and_are_read_whole(tmp_path: Path, monkeypatch) -> None:
    ts = typestore()
    log = synthetic_log(n=300, rate=200.0, seed=6)
    topics, msgs = drive_messages(ts, log, t0_ns=T0_NS, per_wheel=True, jitter_ns=900_000, seed=1)
    drivers = tmp_path / "drivers.mcap"
    write_mcap(drivers, ts, topics, msgs, chunk_size=1 << 14)
    with pytest.raises(StreamUnsupported, match=r"field effort\[motor_fl\] is not in every message"):
        open_blocks(drivers, _ros2_cfg())
    unchunked = tmp_path / "unchunked.mcap"
    write_mcap(unchunked, ts, *drive_messages(ts, log, t0_ns=T0_NS), use_chunking=False)
    with pytest.raises(StreamUnsupported, match="no summary or chunk index"):
        open_blocks(unchunked, _ros2_cfg())
    shuffled = tmp_path / "shuffled.mcap"
    _json_writer_log(shuffled, shuffle_rr=True)
    with pytest.raises(StreamUnsupported, match="/traction/rr are not in increasing log time"):
        open_blocks(shuffled)
    monkeypatch.setenv("BGFDI_STREAM", "1")
    for path, cfg in ((drivers, _ros2_cfg()), (shuffled, None)):
        got = open_log(path, cfg)
        assert isinstance(got, Log)
        want = read_log(path, cfg)
        assert got.provenance == want.provenance
        np.testing.assert_array_equal(got.current, want.current)


def test_times_that_the_chunks_do_not_hold_are_not_streamed(tmp_path: Path, monkeypatch) -> None:
    """The first pass takes the log times from the message index records (the sample logs have
    none: their chunks are scanned); the second checks them against every decoded message."""
    from bgfdi_cli.logs.mcap import blocks as mcap_blocks

    path = tmp_path / "writer.mcap"
    _json_writer_log(path, n=3000)
    index_times = mcap_blocks._index_times

    def one_off(fh, summary, topics):
        stamps, total = index_times(fh, summary, topics)
        stamps["/traction/rl"][2000] += 1000  # 1 µs off, still in time order
        return stamps, total

    monkeypatch.setattr(mcap_blocks, "_index_times", one_off)
    with pytest.raises(StreamUnsupported, match="messages on /traction/rl are not those their index"):
        open_blocks(path)


def test_an_interrupt_while_decoding_leaves_no_file(tmp_path: Path, monkeypatch) -> None:
    from bgfdi_cli import cancel

    checkpoint, calls = interrupt_at(5)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr("tempfile.tempdir", None)  # $TMPDIR read again
    monkeypatch.setattr(cancel, "checkpoint", checkpoint)
    with pytest.raises(KeyboardInterrupt):
        open_blocks(SAMPLES / "puncture_rl.mcap")
    assert calls["n"] == 5 and not list(tmp_path.iterdir())


def test_open_log_streams_a_long_mcap_by_its_summary(tmp_path: Path, monkeypatch) -> None:
    import bgfdi_cli.logs._blocks as blocks

    monkeypatch.delenv("BGFDI_STREAM", raising=False)
    path = SAMPLES / "normal.mcap"  # 15,601 messages on /traction/fl
    monkeypatch.setattr(blocks, "STREAM_MIN_SAMPLES", 15_602)
    assert isinstance(open_log(path), Log)
    monkeypatch.setattr(blocks, "STREAM_MIN_SAMPLES", 15_601)
    assert isinstance(open_log(path), BlockedLog)
    monkeypatch.setenv("BGFDI_STREAM", "0")
    assert isinstance(open_log(path), Log)


_FILES = ("alarms.csv", "alarms.parquet", "residuals.parquet", "summary.json", "report.pdf")


def _diagnose(args: list[str], stream: str):
    from click.testing import CliRunner

    from bgfdi_cli.cli import main

    res = CliRunner().invoke(main, args, env={"SOURCE_DATE_EPOCH": "1700000000", "BGFDI_STREAM": stream})
    assert res.exit_code in (0, 1), res.output
    return res


def test_diagnose_streamed_mcap_writes_the_whole_log_bytes(tmp_path: Path, monkeypatch) -> None:
    """Every output file, the PDF report included, byte for byte (blocks of 2000 rows)."""
    import bgfdi_cli.diagnosis._stream as stream

    monkeypatch.setattr(stream, "BLOCK_ROWS", 2000)
    log = gappy_mcap(tmp_path)
    _diagnose(["-q", "diagnose", str(log), "-o", str(tmp_path / "whole")], "0")
    _diagnose(["-q", "diagnose", str(log), "-o", str(tmp_path / "blocks")], "1")
    for f in _FILES:
        assert (tmp_path / "whole" / f).read_bytes() == (tmp_path / "blocks" / f).read_bytes(), f


def test_diagnose_says_on_v_that_an_mcap_is_read_whole(tmp_path: Path) -> None:
    path = tmp_path / "shuffled.mcap"
    _json_writer_log(path, n=3000, shuffle_rr=False, lost=(0, 0))
    ok = _diagnose(["-v", "diagnose", str(path), "-o", str(tmp_path / "a"), "--no-report"], "1")
    assert "read whole" not in ok.stderr
    _json_writer_log(path, n=6000, shuffle_rr=True, lost=(0, 0))
    res = _diagnose(["-v", "diagnose", str(path), "-o", str(tmp_path / "b"), "--no-report"], "1")
    assert f"{path}: read whole, not in blocks: the messages of /traction/rr are not in increasing" in res.stderr


def test_identify_a_lift_run_mcap_in_blocks_writes_the_whole_runs_parameter_file(tmp_path: Path) -> None:
    """identify reads a long lift run through the block reader: an MCAP one now too."""
    from bgfdi_cli.identification import BlockedRun, IdentifySettings, identify, open_lift_run
    from bgfdi_cli.params import write_params

    cfg = load_config()
    path = SAMPLES / "lift_calibration.mcap"  # 6001 rows
    run = open_lift_run(path, cfg, min_rows=1000)
    assert isinstance(run, BlockedRun)
    for name, got in (("whole", read_log(path, cfg)), ("blocks", run)):
        res = identify([got], cfg, IdentifySettings(block_rows=0 if name == "whole" else 1500))
        write_params(res.to_parameter_set(cfg, "2026-12-25T00:00:00Z"), tmp_path / f"{name}.toml")
    assert (tmp_path / "whole.toml").read_bytes() == (tmp_path / "blocks.toml").read_bytes()

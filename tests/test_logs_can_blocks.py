"""CAN logs read in blocks (logs/_blocks_can.py) against the whole-log loader on its uniform time
base: the same rows bit for bit, the same provenance (notes and warnings included); ``bgfdi
diagnose`` writing the same bytes streamed (``BGFDI_STREAM=1``) and whole (``0``). Files come from
python-can's own writers (BLF, ASC, TRC, CAN bus logging in MF4) with frames a cantools DBC encodes."""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np
import pytest
from _support.field_logs import (
    DEFAULT_CONFIG,
    can_map,
    config_with,
    mux_can_map,
    mux_dbc,
    scenario_window,
    write_blf,
)
from _support.stream_logs import (
    assert_blocks_are_the_whole_log,
    assert_diagnose_writes_the_whole_log_bytes,
    interrupt_at,
)

import bgfdi_cli.logs._block_feed as block_feed
import bgfdi_cli.logs._blocks_can as blocks_can
from bgfdi_cli import WHEELS
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import (
    BlockedLog,
    Log,
    StreamUnsupported,
    open_blocks,
    open_log,
    read_log,
    uniform_time_base,
)


@pytest.fixture(autouse=True)
def _small_pieces(monkeypatch) -> None:
    monkeypatch.setattr(block_feed, "BATCH_ROWS", 900)  # many batches, not one per log
    monkeypatch.setattr(blocks_can, "FRAMES", 300)  # many decodings per message
    monkeypatch.setattr(blocks_can, "_CHECK", 2000)


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> Path:
    """A 10 s window (2000 samples at 200 Hz, about 17,000 frames) as BLF, ASC, TRC and CAN-in-MF4."""
    d = tmp_path_factory.mktemp("can")
    log = scenario_window("normal", 20.0, 30.0)
    for ext in ("blf", "asc", "mf4"):
        write_blf(log, d / f"run.{ext}", d / "vehicle.dbc")
    _write(d / "run.trc", _frames(d / "run.blf"))
    return d


def _cfg(d: Path, m: dict | None = None):
    return config_with({"can": m or can_map()}, d / "vehicle.toml")


def _frames(path: Path) -> list[can.Message]:
    return list(can.LogReader(str(path)))


def _write(path: Path, frames: list[can.Message]) -> Path:
    writer = {".blf": can.BLFWriter, ".asc": can.ASCWriter, ".trc": can.TRCWriter}[path.suffix]
    with writer(str(path)) as out:
        for msg in frames:
            out.on_message_received(msg)
    return path


def _like(msg: can.Message, **kw) -> can.Message:
    fields = {"timestamp": msg.timestamp, "arbitration_id": msg.arbitration_id, "is_extended_id": False,
              "data": bytes(msg.data), "channel": msg.channel}
    return can.Message(**{**fields, **kw})


def assert_blocks_are_whole(path: Path, cfg, rows: int = 1700, overlap: int = 250) -> BlockedLog:
    blocked = open_blocks(path, cfg)
    assert assert_blocks_are_the_whole_log(uniform_time_base(read_log(path, cfg)), blocked, rows, overlap) > 1
    return blocked


@pytest.mark.parametrize("ext", ["blf", "asc", "trc", "mf4"])
def test_can_logs_in_blocks_equal_the_whole_log(logs: Path, ext: str, monkeypatch) -> None:
    blocked = assert_blocks_are_whole(logs / f"run.{ext}", _cfg(logs))
    notes = " ".join(blocked.provenance.notes)
    assert "current_fl (mA → A)" in notes
    if ext in ("blf", "mf4"):  # the ASC and TRC writers write times from the log's start
        assert blocked.provenance.epoch and "frame times rounded to 1 µs" in notes
    monkeypatch.setenv("BGFDI_STREAM", "1")
    assert isinstance(open_log(logs / f"run.{ext}", _cfg(logs)), BlockedLog)


def test_short_frames_one_timestamp_twice_and_frames_within_a_microsecond(logs: Path, tmp_path: Path) -> None:
    """A frame shorter than the DBC, a frame repeated at its time stamp, one 0.3 µs after the
    previous one of its message (dropped once the epoch is rounded to 1 µs), and a cut at the end:
    the whole reader's warnings, word for word."""
    frames = _frames(logs / "run.blf")
    ids = [f.arbitration_id for f in frames]
    fr, rl, rr = ids.index(0x101, 4000), ids.index(0x112, 6000), ids.index(0x103, 9000)
    frames[fr] = _like(frames[fr], data=bytes(frames[fr].data)[:5])
    frames.insert(rr + 1, _like(frames[rr], timestamp=frames[rr].timestamp + 3e-7))
    frames.insert(rl + 1, _like(frames[rl], data=bytes(8)))
    p = _write(tmp_path / "edited.blf", frames)
    blocked = assert_blocks_are_whole(p, _cfg(logs))
    said = " | ".join(blocked.provenance.warnings)
    assert "INV_FR_STATUS: 1 frames shorter than its 8 bytes in the DBC dropped (the frames have 5 bytes)" in said
    assert "MOT_RL_POS: 1 frames with the timestamp of the next one dropped" in said
    assert "INV_RR_STATUS [0]: 1 frames within 1 µs of the next one dropped" in said
    cut = tmp_path / "cut.blf"
    cut.write_bytes(p.read_bytes()[: p.stat().st_size * 2 // 3])
    blocked = assert_blocks_are_whole(cut, _cfg(logs), 500, 100)
    assert any(w.startswith("BLF log cut short: its header states") for w in blocked.provenance.warnings)
    text = (logs / "run.asc").read_bytes()
    cut = tmp_path / "cut.asc"
    cut.write_bytes(text[: text.index(b"\n", len(text) // 2) - 1])  # within a frame's line
    blocked = assert_blocks_are_whole(cut, _cfg(logs), 500, 100)
    assert any(w.startswith("ASC log cut short: no 'End TriggerBlock'") for w in blocked.provenance.warnings)


def test_multiplexed_signals_and_stamps_that_are_not_an_epoch(tmp_path: Path) -> None:
    """An ASC log with the four voltages in one message multiplexed by wheel index (a source per
    multiplexer value), the currents' sign reversed by the map, a multiplexed frame too short."""
    db = mux_dbc(tmp_path / "v.dbc")
    rng = np.random.default_rng(5)
    n = 3000
    t = np.arange(n) / 100.0
    u = np.round(rng.uniform(10, 14, (n, 4)), 2)
    i = np.round(rng.uniform(-5, 5, (n, 4)), 2)
    u[1000:1100, 2] = 0.0
    frames = []
    for k in range(n):
        for j, w in enumerate(WHEELS):
            data = db.get_message_by_name("VOLTS").encode({"WHEEL": j, f"U_{w.upper()}": u[k, j]})
            frames.append(can.Message(timestamp=1000.0 + t[k] + 1e-4 * j, arbitration_id=0x300,
                                      is_extended_id=False, data=data[:2] if k == 700 and j == 1 else data, channel=0))
        data = db.get_message_by_name("AMPS").encode({f"I_{w.upper()}": i[k, j] for j, w in enumerate(WHEELS)})
        frames.append(can.Message(timestamp=1000.0 + t[k] + 5e-4, arbitration_id=0x301, is_extended_id=False,
                                  data=data, channel=0))
    p = _write(tmp_path / "run.asc", frames)
    m = mux_can_map("v.dbc")
    cfg = config_with({"can": m}, tmp_path / "c.toml")
    blocked = assert_blocks_are_whole(p, cfg)
    assert not blocked.provenance.epoch
    assert [s.name for s in blocked.provenance.sources][:2] == ["AMPS [0]", "VOLTS [0] (mux 0)"]
    assert "VOLTS: 1 frames shorter than its 3 bytes in the DBC dropped (the frames have 2 bytes)" \
        in blocked.provenance.warnings


def test_frames_out_of_time_order_in_the_file_are_sorted_in_blocks(logs: Path, tmp_path: Path,
                                                                    monkeypatch) -> None:
    """The whole-log reader sorts a message's frames by time; the block reader reads their payloads
    back from its temporary file in that order: the same rows."""
    frames = _frames(logs / "run.blf")
    ids = [f.arbitration_id for f in frames]
    for a in (3000, 5000):
        j = ids.index(ids[a], a + 1)
        frames[a], frames[j] = frames[j], frames[a]  # two frames of one message swapped in the file
    p = _write(tmp_path / "swapped.blf", frames)
    assert_blocks_are_whole(p, _cfg(logs))
    frames.append(frames.pop(100))  # one frame at the end of the file ...
    import bgfdi_cli.logs._blocks_can as blocks_can

    monkeypatch.setattr(blocks_can, "FRAMES", 16)  # ... far from its 16 neighbours in time: mapped
    assert_blocks_are_whole(_write(tmp_path / "moved.blf", frames), _cfg(logs))


def test_can_logs_that_cannot_be_streamed_say_why_and_are_read_whole(logs: Path, tmp_path: Path,
                                                                     monkeypatch) -> None:
    m = can_map()
    m["voltage_fl"] = {"message": "MOT_FL_POS", "signal": "MOTOR_ANGLE"}
    blf = logs / "run.blf"
    for cfg, why in ((_cfg(logs, m), r"MOT_FL_POS\.MOTOR_ANGLE \(voltage_fl\): unit 'deg' cannot be converted to V"),
                     (config_with({}), r"a CAN log needs a \[signals\.can\] section"),
                     (_cfg(logs, can_map("nowhere.dbc")), "the DBC .*nowhere.dbc named by")):
        with pytest.raises(StreamUnsupported, match=why + ".*reported by the whole-log reader"):
            open_blocks(blf, cfg)
        with pytest.raises(LogError, match=why):
            open_log(blf, cfg)  # read whole: the whole-log reader reports it
    empty = tmp_path / "empty.trc"
    empty.write_bytes(b"")
    with pytest.raises(LogError, match=r"the CAN log is empty \(0 bytes\)"):
        open_log(empty, _cfg(logs))


def test_open_log_streams_a_large_can_log_by_its_size(logs: Path, monkeypatch) -> None:
    """From STREAM_MIN_CAN_BYTES of a BLF on; an MF4 counts twice its size, an ASC or TRC a fifth."""
    import bgfdi_cli.logs._blocks as blocks

    monkeypatch.delenv("BGFDI_STREAM", raising=False)
    for ext, size in (("blf", 1.0), ("mf4", 2.0), ("asc", 0.2), ("trc", 0.2)):
        p = logs / f"run.{ext}"
        counted = int(p.stat().st_size * size)
        monkeypatch.setattr(blocks, "STREAM_MIN_CAN_BYTES", counted + 1)
        assert isinstance(open_log(p, _cfg(logs)), Log), ext
        monkeypatch.setattr(blocks, "STREAM_MIN_CAN_BYTES", counted)
        assert isinstance(open_log(p, _cfg(logs)), BlockedLog), ext
    monkeypatch.setenv("BGFDI_STREAM", "0")
    assert isinstance(open_log(logs / "run.blf", _cfg(logs)), Log)


@pytest.mark.parametrize("at_pass", [0, 1])
def test_an_interrupt_while_reading_leaves_no_file(logs: Path, tmp_path: Path, monkeypatch, at_pass: int) -> None:
    from bgfdi_cli import cancel
    from bgfdi_cli.logs._canframes import CanFrames

    p = logs / "run.blf"
    first = sum(1 for _ in CanFrames(p)) // blocks_can._CHECK  # the checkpoints of pass 0
    spill = tmp_path / "tmp"
    spill.mkdir()
    checkpoint, calls = interrupt_at(first + 2 if at_pass else 2)
    monkeypatch.setenv("TMPDIR", str(spill))
    monkeypatch.setattr("tempfile.tempdir", None)  # $TMPDIR read again
    monkeypatch.setattr(cancel, "checkpoint", checkpoint)
    with pytest.raises(KeyboardInterrupt):
        open_blocks(p, _cfg(logs))
    assert calls["n"] == (first + 2 if at_pass else 2) and not list(spill.iterdir())


def test_diagnose_streamed_blf_writes_the_whole_log_bytes(tmp_path: Path, monkeypatch) -> None:
    """Every output file, the PDF report included, byte for byte (blocks of 2000 rows), on the
    puncture drive (an alarm)."""
    p = write_blf(scenario_window("puncture_rl", 44.0, 56.0), tmp_path / "drive.blf", tmp_path / "vehicle.dbc")
    conf = tmp_path / "vehicle.toml"
    lines = ["[signals.can]", 'dbc = "vehicle.dbc"'] + [
        f'{k} = {{ message = "{v["message"]}", signal = "{v["signal"]}" }}' for k, v in can_map().items() if k != "dbc"]
    conf.write_text(DEFAULT_CONFIG.read_text(encoding="utf-8") + "\n" + "\n".join(lines) + "\n", encoding="utf-8")
    assert_diagnose_writes_the_whole_log_bytes(p, conf, tmp_path, monkeypatch)

"""CAN logs that end early or are damaged, written by the formats' own writers (python-can's
BLFWriter, ASCWriter, TRCWriter, MF4Writer; asammdf for plain MDF) and then cut: read up to the
cut with a warning that names what is missing, or one error line; never a silent shorter drive,
a raw library log line or a traceback on stderr."""

from __future__ import annotations

import gc
import io
import subprocess
import sys

import can
import numpy as np
import pytest
from _support.field_logs import DEFAULT_CONFIG, can_map, config_with, scenario_window, write_blf, write_mdf
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import describe_file, read_log
from bgfdi_cli.logs._canframes import CanFrames


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A 3 s window (600 samples at 200 Hz) as BLF, ASC, TRC and CAN-in-MF4, with its DBC."""
    d = tmp_path_factory.mktemp("can")
    log = scenario_window("normal", 30.0, 33.0)
    for ext in ("blf", "asc", "mf4"):
        write_blf(log, d / f"run.{ext}", d / "vehicle.dbc")
    with can.TRCWriter(str(d / "run.trc")) as out:
        for msg in can.LogReader(str(d / "run.blf")):
            out.on_message_received(msg)
    return d


def _cfg(d):
    return config_with({"can": can_map()}, d / "vehicle.toml")


def _cut(src, dst, frac):
    b = src.read_bytes()
    dst.write_bytes(b[: int(len(b) * frac)])
    return dst


def _config_file(d):
    lines = ["[signals.can]", 'dbc = "vehicle.dbc"'] + [
        f'{k} = {{ message = "{v["message"]}", signal = "{v["signal"]}" }}'
        for k, v in can_map().items() if k != "dbc"]
    cfg = d / "can.toml"
    cfg.write_text(DEFAULT_CONFIG.read_text(encoding="utf-8") + "\n" + "\n".join(lines) + "\n",
                   encoding="utf-8")
    return cfg


def test_blf_cut_short_is_read_up_to_the_cut_with_a_warning(logs, tmp_path):
    full = read_log(logs / "run.blf", _cfg(logs))
    assert not [w for w in full.provenance.warnings if "cut short" in w]
    cut = _cut(logs / "run.blf", tmp_path / "cut.blf", 0.5)
    got = read_log(cut, _cfg(logs))
    size, stated = cut.stat().st_size, (logs / "run.blf").stat().st_size
    (w,) = [w for w in got.provenance.warnings if "cut short" in w]
    assert w.startswith(f"BLF log cut short: its header states {stated} bytes and ")
    assert f"the file has {size} bytes ({stated - size} bytes missing)" in w
    last = float(w.rsplit("the last at t = ", 1)[1].removesuffix(" s"))  # the last frame of any message
    assert got.time[-1] <= last < got.time[-1] + 0.01  # within two periods
    assert 0.4 * full.n < got.n < 0.6 * full.n
    # what was read is the start of the drive, sample for sample
    np.testing.assert_array_equal(got.time, full.time[: got.n])
    np.testing.assert_array_equal(got.voltage[:-1], full.voltage[: got.n - 1])


def test_blf_whose_header_was_never_completed(logs, tmp_path):
    """python-can's BLFWriter on a stream it cannot seek writes the header only at the start (file
    size 144, no objects), as a logger that died before closing its file leaves it."""

    class Stream(io.BytesIO):
        def seekable(self) -> bool:
            return False

        def close(self) -> None:  # keep the bytes readable after the writer's stop()
            pass

    buf = Stream()
    w = can.BLFWriter(buf)
    for msg in can.LogReader(str(logs / "run.blf")):
        w.on_message_received(msg)
    w.stop()
    p = tmp_path / "open.blf"
    p.write_bytes(buf.getvalue())
    got = read_log(p, _cfg(logs))
    assert got.n == 600
    (w,) = [w for w in got.provenance.warnings if "header" in w]
    assert w.startswith(f"BLF log not closed by its writer: its header states 144 bytes and 0 objects, the "
                        f"file has {p.stat().st_size} bytes: the header was never completed")


def test_asc_without_end_triggerblock_and_a_cut_line(logs, tmp_path):
    src = logs / "run.asc"
    text = src.read_bytes()
    assert text.rstrip().endswith(b"End TriggerBlock")
    full = list(CanFrames(src))
    # cut inside the last data byte of a frame line: "... 0A\n" becomes "... 0"
    k = text.index(b"\n", len(text) // 2)
    cut = tmp_path / "cut.asc"
    cut.write_bytes(text[: k - 1])
    reader = CanFrames(cut)
    got = list(reader)
    lines = text[: k - 1].decode().splitlines()
    assert len(got) == sum(1 for ln in lines[:-1] if " Rx " in ln)  # the cut line left out
    for a, b in zip(got, full, strict=False):
        assert (a.timestamp, a.arbitration_id, bytes(a.data)) == (b.timestamp, b.arbitration_id, bytes(b.data))
    shown = lines[-1].strip()
    shown = shown if len(shown) <= 60 else shown[:59] + "…"
    assert reader.cut == ("ASC log cut short: no 'End TriggerBlock' line at its end; the last line "
                          f"(line {len(lines)}, "
                          f"{shown!r}) has no line end: dropped")
    log = read_log(cut, _cfg(logs))
    assert any(w.startswith("ASC log cut short: no 'End TriggerBlock'") for w in log.provenance.warnings)
    # a cut at a line end: only the missing end of the trigger block
    cut.write_bytes(text[: k + 1])
    reader = CanFrames(cut)
    assert len(list(reader)) == len(got) + 1
    assert reader.cut == "ASC log cut short: no 'End TriggerBlock' line at its end"


def test_trc_cut_line_and_python_can_messages_become_warnings(logs, tmp_path):
    text = (logs / "run.trc").read_text()
    cut = tmp_path / "cut.trc"
    cut.write_text(text[: len(text) // 2])
    reader = CanFrames(cut)
    n = len(list(reader))
    assert reader.cut is not None and "has no line end: dropped" in reader.cut
    full = list(CanFrames(logs / "run.trc"))
    assert 0 < n < len(full)
    kept = text[: len(text) // 2].splitlines()[:-1]
    assert n == sum(1 for ln in kept if " DT " in ln)
    # a line python-can cannot parse: its own complaint is a bgfdi warning, not a stderr line
    lines = text.splitlines(keepends=True)
    bad = tmp_path / "bad.trc"
    bad.write_text("".join(lines[:40] + ["     12  1.5\n"] + lines[40:]))
    got = read_log(bad, _cfg(logs))
    assert "python-can: TRCReader: Failed to parse message '12 1.5'" in got.provenance.warnings
    assert got.n == 600


def test_empty_can_logs_are_one_error(logs, tmp_path):
    for ext in ("trc", "asc", "blf"):
        p = tmp_path / f"empty.{ext}"
        p.write_bytes(b"")
        with pytest.raises(LogError, match=r"empty\.\w+: the CAN log is empty \(0 bytes\)"):
            read_log(p, _cfg(logs))
        with pytest.raises(LogError, match="the CAN log is empty"):
            describe_file(str(p))


def test_frames_shorter_than_the_dbc_say_why_a_required_signal_is_missing(logs, tmp_path):
    dbc = (logs / "vehicle.dbc").read_text()
    assert "BO_ 256 INV_FL_STATUS: 8" in dbc
    (tmp_path / "vehicle.dbc").write_text(dbc.replace("BO_ 256 INV_FL_STATUS: 8", "BO_ 256 INV_FL_STATUS: 16"))
    cfg = config_with({"can": can_map()}, tmp_path / "vehicle.toml")
    with pytest.raises(LogError, match=r"missing required signals: voltage_fl \(INV_FL_STATUS\.DC_VOLTAGE: all "
                                       r"its 600 frames shorter than its 16 bytes in the DBC dropped \(the frames "
                                       r"have 8 bytes\)\), current_fl \(INV_FL_STATUS\.DC_CURRENT: all its 600"):
        read_log(logs / "run.blf", cfg)


def test_cut_mdf_files_are_one_error_without_a_traceback(logs, tmp_path):
    """A cut MF4 of CAN frames (python-can's MF4Writer) and cut plain MDF 4 / MDF 3 files (asammdf):
    one LogError, and asammdf's half-built object is collected without an unraisable error."""
    window = scenario_window("normal", 30.0, 31.0)
    cases = [(_cut(logs / "run.mf4", tmp_path / "bus.mf4", 0.5), _cfg(logs))]
    for v, ext in (("4.10", "mf4"), ("3.30", "mdf")):
        p = write_mdf(window, tmp_path / f"full.{ext}", version=v)
        cases.append((_cut(p, tmp_path / f"cut.{ext}", 0.5), None))
    raised = []
    hook = sys.unraisablehook
    sys.unraisablehook = raised.append
    try:
        for p, cfg in cases:
            with pytest.raises(LogError, match=r"cannot read (CAN log|MDF file): "):
                read_log(p, cfg)
            gc.collect()
    finally:
        sys.unraisablehook = hook
    assert raised == []


def test_damaged_logs_in_a_fresh_process(logs, tmp_path):
    """bgfdi inspect on a cut BLF (warning, read), a TRC python-can complains about (warning), an
    empty TRC and a cut CAN MF4 (errors): one bgfdi line each on stderr, nothing else; diagnose on
    the cut MF4 leaves no output folder."""
    cfg = _config_file(logs)
    blf = _cut(logs / "run.blf", tmp_path / "cut.blf", 0.5)
    lines = (logs / "run.trc").read_text().splitlines(keepends=True)
    bad = tmp_path / "bad.trc"
    bad.write_text("".join(lines[:40] + ["     12  1.5\n"] + lines[40:]))
    empty = tmp_path / "empty.trc"
    empty.write_bytes(b"")
    mf4 = _cut(logs / "run.mf4", tmp_path / "bus.mf4", 0.5)
    r = subprocess.run([sys.executable, "-m", "bgfdi_cli", "inspect", "--config", str(cfg), str(blf), str(bad),
                        str(empty), str(mf4)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    err = r.stderr.splitlines()
    assert err == [f"bgfdi: warning: {blf}: " + err[0].split(": ", 3)[3],
                   f"bgfdi: warning: {bad}: python-can: TRCReader: Failed to parse message '12 1.5'",
                   f"bgfdi: error: {empty}: the CAN log is empty (0 bytes)",
                   f"bgfdi: error: {mf4}: cannot read CAN log: " + err[3].split(": ", 5)[-1]], r.stderr
    assert err[0].split(": ", 3)[3].startswith("BLF log cut short: its header states ")
    assert "duration 1.49" in r.stdout  # the BLF's 1.5 s read, not silently passed off as the drive
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "bgfdi_cli", "diagnose", "--config", str(cfg), str(mf4), "-o",
                        str(out), "--no-report"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1, r.stderr
    assert r.stderr.startswith(f"bgfdi: error: {mf4}: cannot read CAN log: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.trc", "bus.mf4", "cut.blf", "empty.trc"]


def test_cli_inspect_of_a_cut_asc_warns(logs, tmp_path):
    cut = _cut(logs / "run.asc", tmp_path / "cut.asc", 0.5)
    res = CliRunner().invoke(main, ["inspect", "--config", str(_config_file(logs)), str(cut)])
    assert res.exit_code == 0, res.output
    assert f"bgfdi: warning: {cut}: ASC log cut short: no 'End TriggerBlock' line at its end" in res.stderr

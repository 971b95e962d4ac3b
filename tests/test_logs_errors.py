"""Every log error a user can cause → exit 2, one stderr line naming the file and the problem."""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _support.logs import synthetic_log
from click.testing import CliRunner
from mcap.writer import Writer
from numpy.testing import assert_allclose

from bgfdi_cli.cli import main
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import read_log, write_log
from bgfdi_cli.logs.mcap.canonical import T0_NS


def _csv(tmp_path: Path, name: str = "run.csv", n: int = 100, **kw) -> tuple[Path, list[str]]:
    p = tmp_path / name
    write_log(synthetic_log(n=n, **kw), p)
    return p, p.read_text().split("\n")


def _edit(p: Path, lines: list[str], row: int, column: str, value: str) -> None:
    head = lines[0].split(",")
    cells = lines[row + 1].split(",")
    cells[head.index(column)] = value
    lines[row + 1] = ",".join(cells)
    p.write_text("\n".join(lines))


def _drop_columns(p: Path, lines: list[str], columns: list[str]) -> None:
    head = lines[0].split(",")
    keep = [i for i, c in enumerate(head) if c not in columns]
    p.write_text("\n".join(",".join(r.split(",")[i] for i in keep) if r else r for r in lines))


def case_missing(tmp_path):
    p, lines = _csv(tmp_path)
    _drop_columns(p, lines, ["current_rl", "wheel_angle_fr"])
    return p, ["missing required signals", "current_rl", "wheel_angle_fr"]


def case_non_numeric(tmp_path):
    p, lines = _csv(tmp_path)
    _edit(p, lines, 41, "motor_angle_rr", "12.3.4")
    return p, ["row 42", "line 43", "column motor_angle_rr", "'12.3.4'"]


def case_non_increasing(tmp_path):
    p, lines = _csv(tmp_path)
    _edit(p, lines, 30, "time", "0.020000")
    return p, ["row 31", "time 0.02", "strictly increasing"]


def case_duplicated(tmp_path):
    p, lines = _csv(tmp_path)
    _edit(p, lines, 30, "time", "0.029000")
    return p, ["row 31", "duplicates", "0.029"]


def case_too_few(tmp_path):
    p, _ = _csv(tmp_path, n=20)
    return p, ["too few samples: 20", "50"]


def case_mostly_missing(tmp_path):
    p, lines = _csv(tmp_path)
    for r in range(0, 70):
        _edit(p, lines, r, "voltage_fr", "")
    return p, ["voltage_fr", "70 of 100"]


def case_unknown_format(tmp_path):
    p = tmp_path / "run.xlsx"
    p.write_bytes(b"PK\x03\x04")
    return p, ["unknown format"]


def case_not_mcap(tmp_path):
    p = tmp_path / "run.mcap"
    p.write_text("time,voltage_fl\n0,1\n")
    return p, ["not an MCAP file"]


def case_unreadable_mcap(tmp_path):
    p = tmp_path / "run.mcap"
    p.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 4)
    return p, ["unreadable MCAP"]


def case_mcap_duplicate_time(tmp_path):
    p = tmp_path / "dup.mcap"
    log = synthetic_log(n=80)
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("s", "jsonschema", b"{}")
        for j, wh in enumerate(("fl", "fr", "rl", "rr")):
            cid = w.register_channel(f"/traction/{wh}", "json", sid)
            for k in range(80):
                ts = T0_NS + (k - (wh == "rl" and k > 40)) * 1_000_000  # rl: message 42 repeats 41's time
                body = {"voltage": log.voltage[k, j], "current": 0.0, "motor_angle": 0.0, "wheel_angle": 0.0}
                w.add_message(cid, ts, json.dumps(body).encode(), ts)
        w.finish()
    return p, ["/traction/rl", "duplicated log_time"]


def case_mcap_protobuf(tmp_path):
    p = tmp_path / "pb.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("bgfdi.Traction", "protobuf", b"")
        cid = w.register_channel("/traction/fl", "protobuf", sid)
        for k in range(60):
            w.add_message(cid, T0_NS + k, b"\x00\x01\x00\x00", T0_NS + k)
        w.finish()
    return p, ["/traction/fl", "'protobuf'", "only 'json' and 'cdr'"]


def _mcap_with_payload(tmp_path, name: str, bad: bytes) -> Path:
    """A valid 4-wheel MCAP whose /traction/rr message 31 carries ``bad``."""
    p = tmp_path / name
    with open(p, "wb") as fh:
        w = Writer(fh, chunk_size=4000)
        w.start()
        sid = w.register_schema("s", "jsonschema", b"{}")
        cids = [w.register_channel(f"/traction/{wh}", "json", sid) for wh in ("fl", "fr", "rl", "rr")]
        for k in range(80):
            for j, cid in enumerate(cids):
                body = json.dumps({"voltage": 1.0, "current": 0.5, "motor_angle": k * 0.1,
                                   "wheel_angle": k * 0.01}).encode()
                w.add_message(cid, T0_NS + k * 1_000_000, bad if (j == 3 and k == 30) else body,
                              T0_NS + k * 1_000_000)
        w.finish()
    return p


def case_mcap_bad_json(tmp_path):
    return _mcap_with_payload(tmp_path, "j.mcap", b'{"voltage": 1.0, "current": '), [
        "/traction/rr", "not a valid JSON value", f"log_time {T0_NS + 30_000_000} ns"]


def case_mcap_non_numeric(tmp_path):
    bad = b'{"voltage": 1.0, "current": "high", "motor_angle": 3.0, "wheel_angle": 0.3}'
    return _mcap_with_payload(tmp_path, "s.mcap", bad), [
        "/traction/rr", "field current", "'high'", f"log_time {T0_NS + 30_000_000} ns"]


def case_no_file(tmp_path):
    return tmp_path / "nowhere.csv", ["no such file"]


def case_empty_csv(tmp_path):
    p = tmp_path / "empty.csv.gz"
    p.write_bytes(gzip.compress(b"", mtime=0))
    return p, ["empty file"]


def case_corrupt_zst(tmp_path):
    p = tmp_path / "bad.csv.zst"
    p.write_bytes(b"this is not zstd data at all" * 10)
    return p, ["cannot read csv.zst"]


def case_short_row(tmp_path):
    p, lines = _csv(tmp_path)
    lines[10] = ",".join(lines[10].split(",")[:5])
    p.write_text("\n".join(lines))
    return p, ["line 11: 5 cells, but the header has 19"]


CASES = {f.__name__[5:]: f for f in (
    case_missing, case_non_numeric, case_non_increasing, case_duplicated, case_too_few,
    case_mostly_missing, case_unknown_format, case_not_mcap, case_unreadable_mcap,
    case_mcap_duplicate_time, case_mcap_protobuf, case_mcap_bad_json, case_mcap_non_numeric, case_no_file, case_empty_csv, case_corrupt_zst, case_short_row)}


@pytest.mark.parametrize("case", sorted(CASES))
def test_error_cases_library(tmp_path, case):
    path, parts = CASES[case](tmp_path)
    with pytest.raises(LogError) as err:
        read_log(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: ")
    for part in parts:
        assert part in msg, (part, msg)


@pytest.mark.parametrize("case", sorted(CASES))
def test_error_cases_cli_exit_2_one_line(tmp_path, case):
    path, parts = CASES[case](tmp_path)
    ok, _ = _csv(tmp_path, name="ok.csv")
    res = CliRunner().invoke(main, ["inspect", str(ok), str(path)])
    assert res.exit_code == 2
    err_lines = res.stderr.strip("\n").split("\n")
    assert len(err_lines) == 1, res.stderr
    assert err_lines[0].startswith(f"bgfdi: error: {path}: ")
    assert all(p in err_lines[0] for p in parts)
    assert "Traceback" not in res.output
    assert res.stdout.startswith(f"{ok}\n")  # every log is inspected: ok.csv is still described


def test_error_through_a_real_process(tmp_path):
    path, parts = case_non_numeric(tmp_path)
    proc = subprocess.run([sys.executable, "-m", "bgfdi_cli", "inspect", str(path)],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip("\n").split("\n")
    assert len(lines) == 1 and str(path) in lines[0] and "Traceback" not in proc.stderr
    assert "row 42" in lines[0] and "motor_angle_rr" in lines[0]


def test_truncated_mcap_warns_on_stderr_but_succeeds(tmp_path):
    log = synthetic_log(n=600)
    p = tmp_path / "t.mcap"
    write_log(log, p)
    data = p.read_bytes()
    p.write_bytes(data[: int(0.7 * len(data))])
    res = CliRunner().invoke(main, ["inspect", str(p)])
    assert res.exit_code == 0, res.output
    assert "truncated" in res.stderr and str(p) in res.stderr
    assert "WARNING" in res.stdout
    quiet = CliRunner().invoke(main, ["-q", "inspect", str(p)])
    assert quiet.exit_code == 0 and quiet.stderr == ""


def test_vehicle_signal_empty_is_treated_as_absent(tmp_path):
    speed = np.full(100, np.nan)
    p = tmp_path / "s.csv"
    write_log(synthetic_log(n=100, vehicle={"speed": speed}), p)
    back = read_log(p)
    assert back.speed is None
    assert any("speed has no value" in w for w in back.provenance.warnings)


def test_mcap_field_missing_in_some_messages_is_masked(tmp_path):
    p = _mcap_with_payload(tmp_path, "m.mcap", b'{"voltage": 1.0, "motor_angle": 3.0, "wheel_angle": 0.3}')
    back = read_log(p)
    assert [(m.reason, round(m.start_s, 6)) for m in back.masked] == [("nan current_rr", 0.03)]
    assert back.current[30, 3] == 0.5 and not back.valid[30] and back.valid.sum() == 79


def test_csv_cut_short_in_the_last_line_yields_the_rest(tmp_path):
    p, lines = _csv(tmp_path, n=120)
    text = "\n".join(lines).rstrip("\n")
    p.write_text(text[: text.rfind(",", 0, len(text) - 30)])  # last line loses its last cells
    back = read_log(p)
    assert back.n == 119
    (w,) = back.provenance.warnings
    assert w.startswith("the last line (line 121) has ") and "dropped" in w



@pytest.mark.parametrize("suffix", [".csv.gz", ".csv.zst"])
def test_compressed_csv_cut_short_yields_the_complete_rows(tmp_path, suffix):
    log = synthetic_log(n=3000, seed=13)
    p = tmp_path / f"cut{suffix}"
    write_log(log, p)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    back = read_log(p)
    assert 500 < back.n < 3000
    assert_allclose(back.current, log.current[: back.n], atol=1e-12)
    (w,) = back.provenance.warnings
    assert w.startswith("compressed stream cut short") and f"the {back.n} complete rows" in w


@pytest.mark.parametrize("suffix", [".mcap", ".csv", ".csv.gz", ".csv.zst"])
def test_corrupted_bytes_never_escape_as_anything_but_log_error(tmp_path, suffix):
    """Seeded byte flips, cuts and overwrites: each read returns a Log or raises LogError."""
    rng = np.random.default_rng(14)
    p = tmp_path / f"base{suffix}"
    write_log(synthetic_log(n=150), p)
    base = p.read_bytes()
    outcomes = set()
    for it in range(24):
        b = bytearray(base)
        if it % 3 == 0:
            for _ in range(int(rng.integers(1, 6))):
                b[int(rng.integers(0, len(b)))] = int(rng.integers(0, 256))
        elif it % 3 == 1:
            b = b[: int(rng.integers(0, len(b)))]
        else:
            i = int(rng.integers(0, len(b)))
            b[i:i + 40] = rng.integers(0, 256, 40).astype(np.uint8).tobytes()
        q = tmp_path / f"x{it}{suffix}"
        q.write_bytes(bytes(b))
        try:
            read_log(q)
            outcomes.add("ok")
        except LogError as exc:
            assert str(exc).startswith(f"{q}: ")
            outcomes.add("error")
    assert "error" in outcomes

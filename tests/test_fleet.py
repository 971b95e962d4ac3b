"""``diagnose`` with several logs: the fleet summary (fleet.csv, fleet.parquet) and the detection
score in each summary.json."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pyarrow.parquet as pq
from click.testing import CliRunner

from bgfdi_cli.cli import main

SAMPLES = Path(__file__).resolve().parent.parent / "sample_logs"


def test_fleet_summary_one_row_per_log(tmp_path: Path) -> None:
    (tmp_path / "broken.csv").write_text("time,voltage_fl\n0,1\n", encoding="utf-8")
    logs = [str(SAMPLES / "normal.csv.gz"), str(SAMPLES / "puncture_rl.csv.gz"), str(tmp_path / "broken.csv")]
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["diagnose", *logs, "-o", str(out), "--no-report"])
    assert r.exit_code == 2  # one log could not be read; the others are still in the table
    with (out / "fleet.csv").open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [x["log"] for x in rows] == logs
    normal, puncture, broken = rows
    assert (normal["verdict"], normal["alarms"], normal["truth_faults"], normal["false_alarms"]) == \
        ("healthy", "0", "", "0")
    assert (puncture["verdict"], puncture["first_residual"], puncture["truth_faults"]) == ("fault", "r3_rl", "rho_rl")
    assert (puncture["detected"], puncture["isolated"]) == ("1", "1")
    assert 50.0 < float(puncture["first_alarm_s"]) <= 53.0
    assert abs(float(puncture["delay_s"]) - (float(puncture["first_alarm_s"]) - 50.0)) < 1e-6
    assert "rho_rl" in puncture["candidates"].split(";")
    assert (normal["out"], puncture["out"], broken["out"]) == ("normal", "puncture_rl", "")
    assert broken["verdict"] == "error" and "broken.csv" in broken["error"] and len(broken["sha256"]) == 64
    summary = json.loads((out / "puncture_rl" / "summary.json").read_text(encoding="utf-8"))
    assert summary["log"]["sha256"] == puncture["sha256"]
    det = summary["detection"]
    assert det["false_alarms"] == 0
    (f,) = det["faults"]
    assert (f["fault"], f["onset_s"], f["detected"], f["residual"], f["right_wheel"], f["isolated"]) == \
        ("rho_rl", 50.0, True, "r3_rl", True, True)
    assert json.loads((out / "normal" / "summary.json").read_text(encoding="utf-8"))["detection"] == \
        {"faults": [], "false_alarms": 0}
    table = pq.read_table(out / "fleet.parquet").to_pylist()
    assert [t["verdict"] for t in table] == ["healthy", "fault", "error"]
    assert table[1]["detected"] == 1 and table[1]["delay_s"] == float(puncture["delay_s"])


def test_one_log_writes_no_fleet(tmp_path: Path) -> None:
    r = CliRunner().invoke(main, ["diagnose", str(SAMPLES / "normal.csv.gz"), "-o", str(tmp_path / "o"),
                                  "--no-report"])
    assert r.exit_code == 0
    assert not (tmp_path / "o" / "fleet.csv").exists()
    assert json.loads((tmp_path / "o" / "summary.json").read_text(encoding="utf-8"))["detection"] == \
        {"faults": [], "false_alarms": 0}

"""The shipped scenarios as field loggers write them — MDF4 (asammdf's writer: degrees, mA, an
epoch start), BLF with a DBC (python-can and cantools: 100-200 Hz per message), Parquet (pyarrow)
and a CSV with epoch time stamps — give the verdict, alarm table and first-alarm times of their
CSV (within one sample period)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from _support.field_logs import (
    DEFAULT_CONFIG,
    EPOCH_NS,
    can_map,
    config_with,
    mdf_map,
    scenario_window,
    write_blf,
    write_epoch_csv,
    write_mdf,
)

from bgfdi_cli import WHEELS
from bgfdi_cli.diagnosis import diagnose
from bgfdi_cli.logs import read_log, write_log
from bgfdi_cli.params import ParameterSet

PARAMS = ParameterSet.from_config(config_with({}))
PERIOD = 1 / 200.0  # the shipped logs' sample period


def _parquet(log, path):
    """A Parquet file by pyarrow's writer: epoch ns timestamps, field names, currents in mA."""
    cols = {"stamp": pa.array(EPOCH_NS + np.round(log.time * 1e9).astype(np.int64), pa.timestamp("ns", "UTC"))}
    m = {"time": "stamp"}
    for stem in ("voltage", "current", "motor_angle", "wheel_angle"):
        for j, w in enumerate(WHEELS):
            v = getattr(log, stem)[:, j]
            cols[f"{stem}_{w}_raw"] = 1000.0 * v if stem == "current" else v
            m[f"{stem}_{w}"] = {"column": f"{stem}_{w}_raw", "unit": "mA"} if stem == "current" else f"{stem}_{w}_raw"
    for name in sorted(log.vehicle):  # speed and yaw rate, as the CSV carries them
        cols[name] = log.vehicle[name]
    pq.write_table(pa.table(cols), path, row_group_size=1000)
    return path, config_with({"csv": m})


def _formats(log, tmp_path):
    """(name, log read from the file) for the CSV and each field format."""
    ref = tmp_path / "ref.csv"
    write_log(log, ref)
    out = [("csv", read_log(ref))]
    out.append(("epoch csv", read_log(write_epoch_csv(log, tmp_path / "epoch.csv"))))
    p, cfg = _parquet(log, tmp_path / "run.parquet")
    out.append(("parquet", read_log(p, cfg)))
    out.append(("mdf4", read_log(write_mdf(log, tmp_path / "run.mf4"), config_with({"mdf": mdf_map()}))))
    blf = write_blf(log, tmp_path / "run.blf", tmp_path / "vehicle.dbc")
    out.append(("blf", read_log(blf, config_with({"can": can_map()}, tmp_path / "vehicle.toml"))))
    return out


def _table(d):
    return [(a.wheel, a.residual, tuple(a.candidates)) for a in d.alarms]


@pytest.mark.parametrize(("scenario", "window", "expected"), [
    ("puncture_rl", (44.0, 54.0), {("rl", "r3")}),
    ("current_bias_rl", (45.0, 53.0), {("rl", "r1"), ("rl", "r2")}),
])
def test_field_formats_give_the_csv_diagnosis(tmp_path, scenario, window, expected):
    log = scenario_window(scenario, *window)
    results = [(name, got, diagnose(got, PARAMS)) for name, got in _formats(log, tmp_path)]
    _, _, ref = results[0]
    assert ref.verdict == "fault"
    assert {(a.wheel, a.residual) for a in ref.alarms} == expected
    for name, got, d in results[1:]:
        assert (name, got.provenance.epoch) == (name, True)
        assert (name, d.verdict) == (name, ref.verdict)
        assert (name, _table(d)) == (name, _table(ref))
        for a, b in zip(d.alarms, ref.alarms, strict=True):
            assert abs(a.onset_s - b.onset_s) <= PERIOD + 1e-6, (name, a, b)
            assert abs(a.start_s - b.start_s) <= PERIOD + 1e-6, (name, a, b)
            assert (a.end_s is None) == (b.end_s is None), name


def test_blf_through_the_command_line(tmp_path):
    """``bgfdi diagnose run.blf --config vehicle.toml`` in a fresh process: the DBC found beside
    the configuration, the alarm table with its UTC start."""
    log = scenario_window("puncture_rl", 46.0, 53.0)
    blf = write_blf(log, tmp_path / "run.blf", tmp_path / "vehicle.dbc")
    lines = ["", "[signals.can]", 'dbc = "vehicle.dbc"']
    lines += [f"{k} = {{ message = \"{v['message']}\", signal = \"{v['signal']}\" }}"
              for k, v in can_map().items() if k != "dbc"]
    cfg = tmp_path / "vehicle.toml"
    cfg.write_text(DEFAULT_CONFIG.read_text(encoding="utf-8") + "\n".join(lines) + "\n", encoding="utf-8")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "bgfdi_cli", "diagnose", str(blf), "--config", str(cfg),
                        "-o", str(out), "--no-report"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stderr  # an alarm
    head, *rows = (out / "alarms.csv").read_text().splitlines()
    assert head.endswith(",start_utc") and len(rows) == 1
    cells = rows[0].split(",")
    assert cells[:2] == ["rl", "r3"]
    assert abs(float(cells[3]) - 4.205) <= PERIOD + 1e-6  # the fault at 50 s = 4 s into the window
    assert cells[-1].startswith("2027-01-15T08:00:04.")


def _readme_section() -> str:
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    start = text.index("### Your own logs\n")
    ends = [i for i in (text.find("\n## ", start), text.find("\n### ", start + 1)) if i > 0]
    return text[start:min(ends)]  # up to the next section (ROS 2 has its own)


def test_readme_your_own_logs_walkthrough(tmp_path, monkeypatch):
    """The README's maps (fl written out, the other wheels 'the same') and its two commands, on an
    MDF4 and a BLF of the puncture scenario."""
    import re

    from click.testing import CliRunner

    from bgfdi_cli.cli import main

    section = _readme_section()
    blocks = re.findall(r"```toml\n(.*?)```", section, flags=re.S)
    assert [b.splitlines()[0] for b in blocks] == ["[signals.mdf]", "[signals.can]"]
    lines = []
    for b in blocks:
        for line in b.splitlines():
            if line.startswith("#"):
                continue
            lines.append(line)
            if "_fl = " in line:
                lines += [line.replace("_fl", f"_{w}").replace("FL", w.upper()) for w in WHEELS[1:]]
    (tmp_path / "my_vehicle.toml").write_text(DEFAULT_CONFIG.read_text(encoding="utf-8") + "\n"
                                             + "\n".join(lines) + "\n", encoding="utf-8")
    log = scenario_window("puncture_rl", 46.0, 53.0)
    write_mdf(log, tmp_path / "run.mf4")
    write_blf(log, tmp_path / "run.blf", tmp_path / "vehicle.dbc")
    monkeypatch.chdir(tmp_path)
    commands = re.findall(r"`bgfdi ((?:inspect|diagnose) [^`]+)`", section)
    assert [c.split()[0] for c in commands] == ["inspect", "diagnose"]
    r = CliRunner().invoke(main, commands[0].split(), catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert "current_fl (mA → A)" in r.output and "2027-01-15T08:00:00" in r.output
    r = CliRunner().invoke(main, commands[1].split(), catch_exceptions=False)
    assert r.exit_code == 1, r.output  # the puncture raises an alarm
    for sub in ("run", "run-2"):
        rows = (tmp_path / "out" / "field" / sub / "alarms.csv").read_text().splitlines()[1:]
        assert [r.split(",")[:2] for r in rows] == [["rl", "r3"]]

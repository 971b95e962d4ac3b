"""Folders and glob patterns as command-line inputs."""

from __future__ import annotations

import json

import pytest
from _support.field_logs import scenario_window
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import expand_inputs, write_log


def _folder(tmp_path):
    d = tmp_path / "logs"
    d.mkdir()
    log = scenario_window("normal", 0.0, 1.0)
    for name in ("b.csv", "a.mcap", "c.parquet"):
        write_log(log, d / name)
    (d / "a.truth.json").write_text("{}")
    (d / ".hidden.csv").write_text("time\n")
    (d / "notes.txt").write_text("x")
    (d / "sub").mkdir()
    write_log(log, d / "sub" / "deep.csv")
    return d


def test_expand_inputs(tmp_path):
    d = _folder(tmp_path)
    assert expand_inputs([d]) == tuple(str(d / n) for n in ("a.mcap", "b.csv", "c.parquet"))
    assert expand_inputs([str(d / "*.csv"), str(d / "b.csv"), str(d / "s*")]) == (
        str(d / "b.csv"), str(d / "sub" / "deep.csv"))
    assert expand_inputs(["missing.csv"]) == ("missing.csv",)  # the reader names it
    with pytest.raises(LogError, match=r"sub.*: the folder holds no log|no log matches"):
        expand_inputs([str(d / "*.txt")])
    (d / "sub" / "deep.csv").unlink()
    with pytest.raises(LogError, match=r"sub: the folder holds no log \(no file ending in .csv.gz, "):
        expand_inputs([d / "sub"])


def test_inspect_and_diagnose_take_a_folder(tmp_path):
    d = _folder(tmp_path)
    r = CliRunner().invoke(main, ["inspect", "--json", str(d)], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert [x["path"] for x in doc["logs"]] == [str(d / n) for n in ("a.mcap", "b.csv", "c.parquet")]
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["diagnose", str(d / "*.csv"), str(d / "c.parquet"), "-o", str(out),
                                  "--no-report", "--exit-zero"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == ["b", "c", "fleet.csv", "fleet.parquet"]
    r = CliRunner().invoke(main, ["inspect", str(d / "*.xlsx")])
    assert r.exit_code == 2 and "no log matches the pattern" in r.output

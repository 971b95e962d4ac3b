"""Output-path errors exit 2 with one line; several logs never share an output folder; loader
warnings reach stderr."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from click.testing import CliRunner

from bgfdi_cli.cli import main

SAMPLES = Path(__file__).resolve().parent.parent / "sample_logs"


def test_output_folder_under_a_file_is_an_input_error(tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("")
    cp = subprocess.run(
        [sys.executable, "-m", "bgfdi_cli", "diagnose", str(SAMPLES / "normal.mcap"),
         "-o", str(blocker / "sub"), "--no-report"],
        capture_output=True, text=True, check=False)
    assert cp.returncode == 2
    lines = cp.stderr.strip().splitlines()
    assert len(lines) == 1 and "afile" in lines[0] and "Not a directory" in lines[0]
    assert "Traceback" not in cp.stderr


def test_os_error_in_a_command_maps_to_exit_2(tmp_path, monkeypatch):
    import bgfdi_cli.cli.inspect_cmd as mod

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / "x.csv"))

    monkeypatch.setattr("bgfdi_cli.logs.read_log", refuse)
    monkeypatch.setattr(mod, "read_log", refuse, raising=False)
    r = CliRunner().invoke(main, ["inspect", str(SAMPLES / "normal.csv.gz")])
    assert r.exit_code == 2, r.output
    assert "Permission denied" in r.stderr


def test_stems_never_collide(tmp_path):
    clash = tmp_path / "normal-2.csv.gz"
    shutil.copy(SAMPLES / "puncture_rl.csv.gz", clash)
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["diagnose", str(SAMPLES / "normal.csv.gz"), str(SAMPLES / "normal.mcap"),
                                  str(clash), "-o", str(out), "--no-report"])
    assert r.exit_code == 1, r.output
    assert sorted(p.name for p in out.iterdir()) == ["fleet.csv", "fleet.parquet", "normal", "normal-2", "normal-2-2"]
    import json

    verdicts = {p.name: json.loads((p / "summary.json").read_text())["verdict"] for p in out.iterdir() if p.is_dir()}
    assert verdicts == {"normal": "healthy", "normal-2": "healthy", "normal-2-2": "fault"}


def test_truncated_log_warns_on_stderr(tmp_path):
    cut = tmp_path / "cut.csv.gz"
    cut.write_bytes((SAMPLES / "normal.csv.gz").read_bytes()[:100_000])
    r = CliRunner().invoke(main, ["diagnose", str(cut), "-o", str(tmp_path / "o"), "--no-report"])
    assert r.exit_code == 0, r.output
    assert "bgfdi: warning:" in r.stderr and "cut short" in r.stderr


def test_inject_warns_when_no_fault_changes_the_log(tmp_path):
    out = tmp_path / "late.csv.gz"
    r = CliRunner().invoke(main, ["inject", str(SAMPLES / "normal.csv.gz"),
                                  "--fault", "R:rl:step:start=5000,value=0.1", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "no fault is active inside the log's time span" in r.stderr
    import gzip

    assert gzip.decompress(out.read_bytes()) == gzip.decompress((SAMPLES / "normal.csv.gz").read_bytes())


def test_binary_config_is_an_input_error(tmp_path):
    cfgfile = tmp_path / "bin.toml"
    cfgfile.write_bytes(b"\xff\xfe\x00bad")
    r = CliRunner().invoke(main, ["inspect", "--config", str(cfgfile), str(SAMPLES / "normal.csv.gz")])
    assert r.exit_code == 2, r.output
    assert "bin.toml: cannot read: not UTF-8 text" in r.stderr


def test_diagnose_without_parameters_says_so_and_names_the_file_otherwise(tmp_path):
    """No -p: a warning on stderr and summary.json's parameters say the nominal reference values
    were used; with -p: the file and its sha256."""
    import hashlib
    import json

    from bgfdi_cli.params import load_params, write_params

    log = str(SAMPLES / "normal.csv.gz")
    r = CliRunner().invoke(main, ["diagnose", log, "-o", str(tmp_path / "ref"), "--no-report"])
    assert r.exit_code == 0, r.output
    assert "no parameter file (-p)" in r.stderr and "nominal values of configuration robucar" in r.stderr
    par = json.loads((tmp_path / "ref" / "summary.json").read_text())["parameters"]
    assert par["source"] == "reference" and par["configuration"] == "robucar" and "bgfdi identify" in par["note"]

    pfile = tmp_path / "params.toml"
    write_params(load_params(None), pfile)
    r = CliRunner().invoke(main, ["diagnose", log, "-p", str(pfile), "-o", str(tmp_path / "file"), "--no-report"])
    assert r.exit_code == 0 and "no parameter file" not in r.stderr
    par = json.loads((tmp_path / "file" / "summary.json").read_text())["parameters"]
    assert par == {"source": "file", "path": str(pfile),
                   "sha256": hashlib.sha256(pfile.read_bytes()).hexdigest()}

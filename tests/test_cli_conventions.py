"""Command-line conventions: global options after the command, -v levels, --json, -o/--output, aliases."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from bgfdi_cli.cli import main

ROOT = Path(__file__).resolve().parents[1]
LIFT = ROOT / "sample_logs" / "lift_calibration.csv.gz"
NORMAL = ROOT / "sample_logs" / "normal.csv.gz"
ENV = {"SOURCE_DATE_EPOCH": "1700000000"}


pytestmark = pytest.mark.usefixtures("restore_bgfdi_logger")


def run(*args: str | Path):
    return CliRunner().invoke(main, [str(a) for a in args], env=ENV)


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    """One identify run with -v after the command and --json: (result, parameter file)."""
    d = tmp_path_factory.mktemp("ident")
    logger = logging.getLogger("bgfdi")
    saved = logger.handlers[:], logger.level, logger.propagate
    res = CliRunner().invoke(main, ["identify", str(LIFT), "-o", str(d / "p.toml"), "--json", "-v"], env=ENV)
    logger.handlers[:], logger.level, logger.propagate = saved[0], saved[1], saved[2]
    return res, d / "p.toml"


def test_identify_json_on_stdout_timings_on_stderr(identified):
    res, params = identified
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)  # nothing but the document on stdout
    assert doc["output"] == str(params) and params.is_file()
    assert doc["method"] == "ls" and doc["lift_runs"] == [str(LIFT)]
    worst = doc["worst_rel_se"]
    assert worst["wheel"] in ("fl", "fr", "rl", "rr") and 0 < worst["value"] < 0.2
    # -v after the subcommand: a start and a time per stage, on stderr only
    for stage in ("reading logs", "identification", "writing outputs"):
        assert f"bgfdi: info: {stage}: " in res.stderr
    assert "bgfdi: debug:" not in res.stderr


def test_filter_ms_is_a_warning_alias_of_filter_in_seconds(tmp_path):
    params = tmp_path / "s.toml"
    assert run("identify", LIFT, "-o", params, "--filter", "0.008").exit_code == 0
    res = run("identify", LIFT, "-o", tmp_path / "ms.toml", "--filter-ms", "8")
    assert res.exit_code == 0, res.stderr
    assert "--filter-ms is deprecated, use --filter (in seconds)" in res.stderr
    assert res.stdout.startswith(f"wrote {tmp_path / 'ms.toml'} (method ls, worst relative standard error ")
    # 8 ms is 0.008 s: the same file
    assert (tmp_path / "ms.toml").read_bytes() == params.read_bytes()
    both = run("identify", LIFT, "-o", tmp_path / "x.toml", "--filter-ms", "5", "--filter", "0.005")
    assert both.exit_code == 2 and "not both" in both.stderr
    bad = run("identify", LIFT, "-o", tmp_path / "y.toml", "--filter", "-1")
    assert bad.exit_code == 2 and "--filter must be > 0" in bad.stderr


def test_quiet_and_debug_after_the_subcommand(tmp_path):
    res = run("diagnose", NORMAL, "-o", tmp_path / "d", "--no-report", "-q")
    assert res.exit_code == 0 and res.stderr == ""  # the no -p warning is silenced
    assert res.stdout.startswith(f"{NORMAL}: healthy")
    res = run("inspect", NORMAL, "--debug", "-vv")
    assert res.exit_code == 0


def test_output_option_one_name_old_one_warns(tmp_path):
    old = run("diagnose", NORMAL, "--out", tmp_path / "old", "--no-report", "-q")
    assert old.exit_code == 0 and (tmp_path / "old").is_dir()
    old = run("diagnose", NORMAL, "--out", tmp_path / "old2", "--no-report")
    assert "bgfdi: warning: --out is deprecated, use -o/--output" in old.stderr
    new = run("diagnose", NORMAL, "--output", tmp_path / "new", "--no-report")
    assert new.exit_code == 0 and "deprecated" not in new.stderr
    missing = run("diagnose", NORMAL)
    assert missing.exit_code == 2 and "Missing option '-o' / '--output'" in missing.stderr
    for name in ("diagnose", "inject", "evaluate", "identify", "simulate"):
        text = run(name, "--help").stdout
        assert "-o, --output" in text and "--out " not in text, name


def test_identify_in_a_real_process_prints_its_result(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "bgfdi_cli", "identify", str(LIFT), "-o", str(tmp_path / "p.toml"),
                           "-v"], capture_output=True, text=True, env={**os.environ, **ENV}, timeout=600)
    assert proc.returncode == 0, proc.stderr
    line = proc.stdout.strip()
    assert line.startswith(f"wrote {tmp_path / 'p.toml'} (method ls, worst relative standard error ")
    assert line.endswith(" s)") and "\n" not in line
    assert "bgfdi: info: identification: " in proc.stderr


def test_every_help_has_an_example_and_the_summaries_are_whole():
    top = run("--help").stdout
    listing = top.split("Commands:")[1]
    assert "..." not in listing and "Diagnose logs: " in listing
    for name in ("config", "diagnose", "evaluate", "fsm", "identify", "inject", "inspect", "simulate"):
        text = run(name, "--help").stdout
        assert "Example" in text and f"  bgfdi {name}" in text, name
    assert "``" not in run("inspect", "--help").stdout


def test_inspect_says_how_long_a_masked_gap_is(tmp_path):
    import dataclasses

    import numpy as np

    from bgfdi_cli.logs import read_log, write_log

    lg = read_log(NORMAL)
    v = lg.voltage.copy()
    v[1000:1400, 0] = np.nan  # 2 s at 200 Hz
    write_log(dataclasses.replace(lg, voltage=v), tmp_path / "gap.csv")
    out = run("inspect", tmp_path / "gap.csv").stdout
    assert "  masked     2.0 s in 1 interval (2.56 % of the samples)" in out


def test_shell_completion_script_and_completions():
    script = CliRunner().invoke(main, [], env={"_BGFDI_COMPLETE": "bash_source"}, prog_name="bgfdi")
    assert script.exit_code == 0 and "_bgfdi_completion()" in script.stdout
    assert "complete -o nosort -F _bgfdi_completion bgfdi" in script.stdout
    words = CliRunner().invoke(main, [], prog_name="bgfdi", env={
        "_BGFDI_COMPLETE": "bash_complete", "COMP_WORDS": "bgfdi diag", "COMP_CWORD": "1"})
    assert words.stdout.split() == ["plain,diagnose"]

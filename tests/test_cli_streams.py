"""Results on stdout, messages on stderr (clig.dev), for every command, in real processes.

The result of a command is what it was asked for: a verdict line, a table, a document, or the
line saying which files it wrote; it goes to stdout whatever the verbosity. Messages — warnings,
progress, ``-v`` timings, errors, a failed gate — go to stderr, and ``-q`` leaves only errors there.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from bgfdi_cli.cli import main

ENV = {**os.environ, "SOURCE_DATE_EPOCH": "1700000000"}


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A short lift run and a short road drive (simulated in this process)."""
    d = tmp_path_factory.mktemp("streams")
    for args in (["--drive", "lift", "--duration", "12", "-o", str(d / "lift.csv")],
                 ["--duration", "6", "-o", str(d / "road.csv")]):
        res = CliRunner().invoke(main, ["simulate", "--rate", "200", *args])
        assert res.exit_code == 0, res.stderr
    (d / "partial.csv").write_text("time,voltage_fl,current_fl\n0,1,2\n0.005,1,2\n", encoding="utf-8")
    return d


def bgfdi(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bgfdi_cli", *args], capture_output=True, text=True,
                          cwd=cwd, env=ENV, timeout=300)


# command → (arguments, exit code, what stdout starts with, what stderr holds)
CASES = {
    "simulate": (["simulate", "--duration", "2", "--rate", "200", "-o", "s.csv", "-v"], 0,
                 "wrote s.csv (401 samples, 2 s, drive road; faults: none) and s.truth.json",
                 "bgfdi: info: simulation: "),
    "identify": (["identify", "lift.csv", "-o", "p.toml", "-v"], 0,
                 "wrote p.toml (method ls, worst relative standard error", "bgfdi: info: identification: "),
    "diagnose": (["diagnose", "road.csv", "-o", "d", "--no-report"], 0, "road.csv: healthy → d",
                 "bgfdi: warning: road.csv: no parameter file (-p)"),
    "inject": (["inject", "road.csv", "--fault", "speed:bias:start=1,value=0.5", "-o", "i.csv", "--no-report"], 0,
               "road.csv: speed → i.csv (", "bgfdi: warning: --no-report only applies with --diagnose"),
    "evaluate": (["evaluate", "--truth", "road.csv", "-o", "e", "--no-report", "--require", "tdr>=1",
                  "--require", "false_alarms==0"], 1, "1 log(s), 0 faulty case(s)",
                 "bgfdi: gate failed: tdr"),
    "inspect": (["inspect", "road.csv", "missing.csv"], 2, "road.csv\n  format     csv", "bgfdi: error: missing.csv"),
    "fsm": (["fsm"], 0, "ARRs of each wheel", ""),
    "config show": (["config", "show"], 0, "# resolved vehicle configuration", ""),
    "config init": (["config", "init", "partial.csv", "-o", "c.toml"], 0, "wrote c.toml: ",
                    "bgfdi: warning: c.toml: complete the commented lines under [signals.csv]"),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_results_on_stdout_messages_on_stderr(logs, tmp_path, name):
    args, code, out_head, err_has = CASES[name]
    for f in ("lift.csv", "road.csv", "partial.csv", "road.truth.json", "lift.truth.json"):
        (tmp_path / f).symlink_to(logs / f)
    cp = bgfdi(tmp_path, *args)
    assert cp.returncode == code, cp.stderr
    assert cp.stdout.startswith(out_head), cp.stdout
    assert "bgfdi:" not in cp.stdout  # no message on stdout
    assert not re.search(r"[\x00-\x08\x0b-\x1f\x7f]", cp.stderr)  # no progress bar off a terminal
    if err_has:
        assert err_has in cp.stderr, cp.stderr
    else:
        assert cp.stderr == ""
    # the result line is not repeated on stderr
    assert cp.stdout.splitlines()[0] not in cp.stderr
    quiet = bgfdi(tmp_path, *args, "-q", *(["--force"] if name == "config init" else []))
    assert quiet.returncode == code
    assert quiet.stdout.splitlines()[0].split("(")[0] == cp.stdout.splitlines()[0].split("(")[0]
    assert all(line.startswith("bgfdi: error: ") or line.startswith("bgfdi: gate failed: ")
               for line in quiet.stderr.splitlines()), quiet.stderr

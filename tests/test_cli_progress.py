"""Progress on stderr: click's bar when stderr is a terminal (a pseudo-terminal here), plain
periodic lines without control characters otherwise, nothing with -q; stdout untouched."""

from __future__ import annotations

import os
import re
import select
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from bgfdi_cli.cli import _progress, main

ENV = {**os.environ, "SOURCE_DATE_EPOCH": "1700000000", "COLUMNS": "120"}
CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f]")  # anything but \t and \n


pytestmark = pytest.mark.usefixtures("restore_bgfdi_logger")


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("progress")
    for args in (["--drive", "lift", "--duration", "12", "-o", str(d / "lift.csv")],
                 ["--duration", "4", "-o", str(d / "a.csv")], ["--duration", "4", "--seed", "1", "-o", str(d / "b.csv")]):
        res = CliRunner().invoke(main, ["simulate", "--rate", "200", *args])
        assert res.exit_code == 0, res.stderr
    return d


def on_a_terminal(cwd: Path, *args: str) -> tuple[int, str, str]:
    """Run bgfdi with stderr on a pseudo-terminal and stdout on a pipe: (exit code, stdout, what
    the terminal received)."""
    master, slave = os.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "bgfdi_cli", *args], cwd=cwd, env=ENV,
                            stdout=subprocess.PIPE, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    got = b""
    while True:
        ready, _, _ = select.select([master], [], [], 1.0)
        if ready:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # EIO: the child closed the terminal
                break
            if not chunk:
                break
            got += chunk
        elif proc.poll() is not None:
            break
    os.close(master)
    out = proc.stdout.read().decode() if proc.stdout else ""
    return proc.wait(timeout=300), out, got.decode(errors="replace")


COMMANDS = {
    "simulate": (["simulate", "--duration", "3", "--rate", "200", "-o", "s.csv"], "simulate", "wrote s.csv"),
    "inject": (["inject", "a.csv", "--fault", "speed:bias:start=1,value=0.5", "-o", "i.csv"], "inject",
               "a.csv: speed → i.csv"),
    "identify": (["identify", "lift.csv", "-o", "p.toml"], "identify", "wrote p.toml"),
    "diagnose": (["diagnose", "a.csv", "b.csv", "-o", "d", "--no-report"], "diagnose", "a.csv: healthy"),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(COMMANDS))
def test_a_bar_on_a_terminal(logs, tmp_path, name):
    """(On pipes, tests/test_cli_streams.py checks that stderr has no control character.)"""
    args, label, result = COMMANDS[name]
    for f in logs.iterdir():
        (tmp_path / f.name).symlink_to(f)
    code, out, tty = on_a_terminal(tmp_path, *args)
    assert code == 0, tty
    assert out.startswith(result) and not CONTROL.search(out)  # stdout: the result only
    # click's bar: its label, redrawn in place (carriage returns), the bar and a percentage
    assert label in tty and "\r" in tty and re.search(r"\[#* *\]\s+\d+%", tty), repr(tty)
    if name == "simulate":  # -q: nothing on the terminal
        code, out, tty = on_a_terminal(tmp_path, *args, "-q")
        assert code == 0 and tty == "" and out.startswith(result)


def test_plain_lines_when_stderr_is_no_terminal(logs, tmp_path, monkeypatch):
    monkeypatch.setattr(_progress, "LINE_EVERY_S", 0.0)  # a line at every step
    res = CliRunner().invoke(main, ["simulate", "--duration", "2", "--rate", "200", "-o", str(tmp_path / "s.csv")])
    assert res.exit_code == 0, res.stderr
    assert res.stderr.splitlines() == [
        "bgfdi: simulate: simulating the drive (1/3 steps), 0 s",
        "bgfdi: simulate: measuring (2/3 steps), 0 s",
        "bgfdi: simulate: writing the log (3/3 steps), 0 s",
    ]
    assert res.stdout.startswith("wrote ")
    res = CliRunner().invoke(main, ["diagnose", str(logs / "a.csv"), str(logs / "b.csv"), "-o", str(tmp_path / "d"),
                                    "--no-report"])
    lines = [ln for ln in res.stderr.splitlines() if "warning" not in ln]
    assert [ln.split(" (")[0] for ln in lines] == ["bgfdi: diagnose: 0/2 logs", "bgfdi: diagnose: 1/2 logs",
                                                   "bgfdi: diagnose: 2/2 logs"]
    assert not CONTROL.search(res.stderr)
    res = CliRunner().invoke(main, ["-q", "diagnose", str(logs / "a.csv"), str(logs / "b.csv"), "-o",
                                    str(tmp_path / "q"), "--no-report"])
    assert res.stderr == ""


def test_short_runs_print_no_progress_line(logs, tmp_path):
    """The first plain line comes after LINE_EVERY_S: a short run adds nothing to stderr."""
    res = CliRunner().invoke(main, ["diagnose", str(logs / "a.csv"), str(logs / "b.csv"), "-o", str(tmp_path / "d"),
                                    "--no-report"])
    assert res.exit_code == 0
    assert [ln for ln in res.stderr.splitlines() if "warning" not in ln] == []

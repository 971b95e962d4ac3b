"""The command frame (docs/design.md §7): --version, --help of every command, -q/-v/--debug, exit codes."""

from __future__ import annotations

import logging
import subprocess
import sys

import click
import pytest
from _support.logs import synthetic_log
from click.testing import CliRunner

from bgfdi_cli import __version__
from bgfdi_cli.cli import COMMANDS, main
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import write_log


def _commands() -> list[str]:
    return main.list_commands(click.Context(main))


@pytest.fixture
def good_log(tmp_path):
    p = tmp_path / "ok.csv"
    write_log(synthetic_log(n=100), p)
    return p


def test_version():
    res = CliRunner().invoke(main, ["--version"])
    assert res.exit_code == 0
    assert res.stdout == f"bgfdi, version {__version__}\n"


def test_help_lists_every_existing_command():
    res = CliRunner().invoke(main, ["--help"])
    assert res.exit_code == 0
    cmds = _commands()
    assert "inspect" in cmds and set(cmds) <= set(COMMANDS)
    for name in cmds:
        assert f"  {name}" in res.stdout
    assert "Exit codes: 0 no alarm, 1 alarm raised, 2 usage or input error, 3 internal error" in " ".join(
        res.stdout.split())
    assert CliRunner().invoke(main, ["-h"]).stdout == res.stdout


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_help_of_every_command(name):
    if name not in _commands():
        pytest.skip(f"command {name} not implemented in this checkout")
    res = CliRunner().invoke(main, [name, "--help"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert res.stdout.startswith(f"Usage: main {name}") or res.stdout.startswith(f"Usage: bgfdi {name}")
    assert len(res.stdout.splitlines()) > 3


def test_usage_errors_exit_2():
    runner = CliRunner()
    for args in (["no-such-command"], ["inspect"], ["--no-such-option"], ["inspect", "--bogus", "x.csv"]):
        res = runner.invoke(main, args)
        assert res.exit_code == 2, (args, res.output)
        assert "Traceback" not in res.output


def test_input_error_exit_2_names_the_file(tmp_path, good_log):
    res = CliRunner().invoke(main, ["inspect", "--config", str(tmp_path / "nope.toml"), str(good_log)])
    assert res.exit_code == 2
    assert res.stderr == f"bgfdi: error: {tmp_path / 'nope.toml'}: no such file\n"


@pytest.mark.parametrize(("flags", "level"), [
    ([], logging.WARNING), (["-q"], logging.ERROR), (["--quiet"], logging.ERROR),
    (["-v"], logging.INFO), (["-vv"], logging.DEBUG), (["--verbose", "--verbose"], logging.DEBUG)])
def test_verbosity_sets_the_log_level(good_log, flags, level):
    res = CliRunner().invoke(main, [*flags, "inspect", str(good_log)])
    assert res.exit_code == 0
    assert logging.getLogger("bgfdi").level == level
    assert ("samples (csv) read in" in res.stderr) == (level <= logging.INFO)


def _boom(*args, **kwargs):
    raise RuntimeError("boom in the loader")


def test_internal_error_exit_3_without_traceback(monkeypatch, good_log):
    import bgfdi_cli.logs

    monkeypatch.setattr(bgfdi_cli.logs, "read_log", _boom)
    res = CliRunner().invoke(main, ["inspect", str(good_log)])
    assert res.exit_code == 3
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().split("\n")
    assert len(lines) == 1
    assert lines[0].startswith("bgfdi: internal error: RuntimeError: boom in the loader")
    assert "this is a bug" in lines[0] and "--debug" in lines[0]


def test_internal_error_exit_3_with_traceback_under_debug(monkeypatch, good_log):
    import bgfdi_cli.logs

    monkeypatch.setattr(bgfdi_cli.logs, "read_log", _boom)
    res = CliRunner().invoke(main, ["--debug", "inspect", str(good_log)])
    assert res.exit_code == 3
    assert "Traceback (most recent call last)" in res.stderr
    assert "_boom" in res.stderr and "RuntimeError: boom in the loader" in res.stderr
    assert res.stderr.rstrip().split("\n")[-1].startswith("bgfdi: internal error: RuntimeError")


def test_domain_error_from_library_is_exit_2_even_with_debug(monkeypatch, good_log):
    import bgfdi_cli.logs

    def bad(path, cfg=None, **kw):
        raise LogError("something wrong inside", path)

    monkeypatch.setattr(bgfdi_cli.logs, "read_log", bad)
    res = CliRunner().invoke(main, ["--debug", "inspect", str(good_log)])
    assert res.exit_code == 2
    assert res.stderr == f"bgfdi: error: {good_log}: something wrong inside\n"


def test_keyboard_interrupt_exit_130(monkeypatch, good_log):
    import bgfdi_cli.logs

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(bgfdi_cli.logs, "read_log", interrupted)
    res = CliRunner().invoke(main, ["inspect", str(good_log)])
    assert res.exit_code == 130 and "interrupted" in res.stderr


def test_real_process_version_and_success(good_log):
    v = subprocess.run([sys.executable, "-m", "bgfdi_cli", "--version"], capture_output=True,
                       text=True, timeout=120)
    assert v.returncode == 0 and v.stdout.strip() == f"bgfdi, version {__version__}"
    ok = subprocess.run([sys.executable, "-m", "bgfdi_cli", "-q", "inspect", "--json", str(good_log)],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and ok.stderr == ""
    assert '"n_samples": 100' in ok.stdout


@pytest.mark.parametrize(("args", "line"), [
    (["diagnose", "--jobs", "0", "x.csv", "-o", "o"],
     "bgfdi: error: Invalid value for '-j' / '--jobs': 0 is not in the range x>=1. "
     "(see 'bgfdi diagnose --help')"),
    (["diagnose", "x.csv"], "bgfdi: error: Missing option '-o' / '--output'. (see 'bgfdi diagnose --help')"),
    (["no-such-command"], "bgfdi: error: No such command 'no-such-command'. (see 'bgfdi --help')"),
    (["inspect", "-x.csv"], "bgfdi: error: No such option '-x'. (see 'bgfdi inspect --help')"),
])
def test_usage_error_is_one_line(args, line):
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2
    assert res.stderr == line + "\n"
    assert res.stdout == ""


def test_usage_error_one_line_in_a_real_process(tmp_path):
    res = subprocess.run([sys.executable, "-m", "bgfdi_cli", "inspect", "--no-such-option", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr == "bgfdi: error: No such option '--no-such-option'. (see 'bgfdi inspect --help')\n"
    # a folder is an input (its logs); one without any is one line too
    res = subprocess.run([sys.executable, "-m", "bgfdi_cli", "inspect", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr.startswith(f"bgfdi: error: {tmp_path}: the folder holds no log (no file ending in ")
    assert res.stderr.count("\n") == 1


def test_bare_bgfdi_still_shows_the_help():
    res = CliRunner().invoke(main, [])
    assert res.exit_code == 2
    assert "Commands:" in res.output and "bgfdi: error" not in res.output


def _bgfdi(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bgfdi_cli", *args], capture_output=True, text=True,
                          timeout=120)


def test_long_legal_output_name_is_written(tmp_path):
    """The temporary file has a short fixed-length name, so any legal output name works."""
    name = "o" * 243 + ".csv"  # 247 characters; its truth file 254
    res = _bgfdi("-q", "simulate", "--duration", "0.5", "-o", str(tmp_path / name))
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [name, "o" * 243 + ".truth.json"]


def test_atomic_write_errors_name_the_destination(tmp_path):
    """A refused rename names the file asked for, not the hidden temporary file."""
    from bgfdi_cli._atomic import atomic_open

    dest = tmp_path / "taken"
    (dest / "inside").mkdir(parents=True)  # a non-empty folder: the rename onto it fails
    with pytest.raises(OSError, match="taken") as info, atomic_open(dest) as fh:
        fh.write("x")
    assert info.value.filename == str(dest)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


@pytest.fixture
def full_fs(tmp_path):
    """A 64 KiB tmpfs in tmp_path (root only; skipped where mounting is not permitted)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                         capture_output=True, text=True, check=False)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a small file system: {res.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def test_disk_full_names_the_output_file(full_fs):
    """A full disk in a plain write: the file is named, not `output`."""
    out = full_fs / "s.csv"
    res = _bgfdi("simulate", "--duration", "10", "-o", str(out))
    assert res.returncode == 2
    assert res.stderr == f"bgfdi: error: {out}: No space left on device\n"
    assert list(full_fs.iterdir()) == []


def test_disk_full_while_drawing_a_pdf_is_exit_2(full_fs, tmp_path):
    """matplotlib reports the failed write as a zlib error: the file system is asked."""
    lift = tmp_path / "lift.csv"
    assert _bgfdi("-q", "simulate", "--drive", "lift", "--duration", "3", "-o", str(lift)).returncode == 0
    report = full_fs / "r.pdf"
    res = _bgfdi("identify", str(lift), "-o", str(tmp_path / "p.toml"), "--report", str(report))
    assert res.returncode == 2
    assert res.stderr == f"bgfdi: error: {report}: No space left on device\n"
    assert list(full_fs.iterdir()) == []


def test_undecodable_file_name_is_read_and_printed_escaped(tmp_path, good_log):
    """A name with bytes that are not UTF-8 is read (the CSV reader opens it by its bytes) and
    printed, not a crash of the printing: its own bytes on stdout, escaped in messages."""
    import os

    bad = os.fsencode(tmp_path) + b"/bad\xffname.csv"
    with open(bad, "wb") as fh:  # noqa: PTH123
        fh.write(good_log.read_bytes())
    res = subprocess.run([sys.executable.encode(), b"-m", b"bgfdi_cli", b"inspect", bad],
                         capture_output=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith(bad + b"\n")  # the name's own bytes on a pipe
    missing = os.fsencode(tmp_path) + b"/gone\xff.csv"
    res = subprocess.run([sys.executable.encode(), b"-m", b"bgfdi_cli", b"inspect", missing],
                         capture_output=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr == b"bgfdi: error: " + os.fsencode(tmp_path) + b"/gone\\udcff.csv: no such file\n"


def test_undecodable_output_name_on_a_strict_stdout(tmp_path, good_log):
    """Where stdout would refuse such a name (errors=strict), the result line shows it escaped."""
    import os

    out = os.fsencode(tmp_path) + b"/inj\xff.csv"
    env = {**os.environ, "PYTHONIOENCODING": "utf-8:strict"}
    res = subprocess.run([sys.executable.encode(), b"-m", b"bgfdi_cli", b"inject", os.fsencode(good_log),
                          b"--fault", b"current:fl:bias:start=0.02,value=3", b"-o", out],
                         capture_output=True, timeout=120, env=env)
    assert res.returncode == 0, res.stderr
    assert b"inj\\udcff.csv" in res.stdout
    assert os.access(out, os.F_OK)


def test_error_on_a_temporary_name_names_its_folder(monkeypatch, tmp_path, good_log):
    """bgfdi's own temporary names (``.bgfdi-XXXXXXXX``) are not shown: their folder is."""
    import bgfdi_cli.logs

    def refused(*a, **k):
        raise PermissionError(13, "Permission denied", str(tmp_path / ".bgfdi-tb6shnyw" / "x.tmp"))

    monkeypatch.setattr(bgfdi_cli.logs, "read_log", refused)
    res = CliRunner().invoke(main, ["inspect", str(good_log)])
    assert res.exit_code == 2
    assert res.stderr == f"bgfdi: error: {tmp_path}: Permission denied\n"

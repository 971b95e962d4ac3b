"""What the README says of exit codes and of ``make demo`` is what the commands do.

Every row of the exit-code table is provoked: a healthy log and ``--exit-zero`` (0), a faulty log
(1), a bad log and a bad option (2, one line naming the file, no output), a library bug (3,
monkeypatched; the traceback only with ``--debug``), Ctrl-C and SIGTERM sent to a real
``diagnose -j`` (130, 143: the queued logs skipped, nothing half-written). ``make demo``'s script
runs on the shipped logs into a temporary folder; its tables are checked against the README's
description and each log's ground truth, and its files against what the README says it writes.
"""

from __future__ import annotations

import json
import logging
import os
import re
import signal
import subprocess
import sys
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.readme import DIAGNOSE_FILES, ROOT, sections
from click.testing import CliRunner

from bgfdi_cli.cli import ExitCode
from bgfdi_cli.cli import main as bgfdi_main

#: 2,000 s since the epoch: the demo's parameter file is reproducible
SOURCE_DATE_EPOCH = "2000"


# ----------------------------------------------------------------------------------------------
# the exit-code table: each row provoked as the README describes it

SAMPLES = ROOT / "sample_logs"
#: code → meaning, as the README's "Exit codes" table gives them
EXIT_TABLE: dict[int, str] = {int(c): m for c, m in re.findall(r"^\| (\d+) \| (.*) \|$", sections()["Exit codes"],
                                                                 flags=re.M)}


@pytest.fixture
def cli() -> Iterator[Any]:
    """``bgfdi ARGS`` in this process (CliRunner): (exit code, stdout, stderr); the logger as before."""
    logger = logging.getLogger("bgfdi")
    saved = logger.handlers[:], logger.level, logger.propagate

    def run(*args: str | Path) -> tuple[int, str, str]:
        res = CliRunner().invoke(bgfdi_main, [str(a) for a in args])
        return res.exit_code, res.stdout, res.stderr

    yield run
    logger.handlers[:], logger.level, logger.propagate = saved[0], saved[1], saved[2]


def _verdict(out: Path) -> str:
    return json.loads((out / "summary.json").read_text(encoding="utf-8"))["verdict"]


def _no_alarm(cli: Any, tmp: Path) -> None:
    """0: a healthy log; and a faulty one with --exit-zero."""
    code, stdout, _ = cli("diagnose", SAMPLES / "normal.csv.gz", "-o", tmp / "healthy", "--no-report")
    assert code == 0 and _verdict(tmp / "healthy") == "healthy"
    assert stdout.startswith(f"{SAMPLES / 'normal.csv.gz'}: healthy")
    code, _, _ = cli("diagnose", SAMPLES / "puncture_rl.csv.gz", "-o", tmp / "hidden", "--no-report", "--exit-zero")
    assert code == 0 and _verdict(tmp / "hidden") == "fault"


def _alarm(cli: Any, tmp: Path) -> None:
    """1: a faulty log (its ground truth holds a fault)."""
    code, stdout, _ = cli("diagnose", SAMPLES / "puncture_rl.csv.gz", "-o", tmp / "fault", "--no-report")
    assert code == 1 and _verdict(tmp / "fault") == "fault"
    assert "fault — first alarm at" in stdout


def _input_error(cli: Any, tmp: Path) -> None:
    """2: a log that cannot be read, a bad option: one line naming the file; no partial output."""
    bad = tmp / "bad.csv"
    bad.write_text("time,voltage_fl\n0,abc\n", encoding="utf-8")
    code, stdout, stderr = cli("diagnose", bad, "-o", tmp / "out")
    assert code == 2 and stdout == ""
    assert stderr.startswith(f"bgfdi: error: {bad}: ") and stderr.count("\n") == 1
    assert sorted(p.name for p in tmp.iterdir()) == ["bad.csv"]  # no output folder
    code, _, stderr = cli("diagnose", bad, "-o", tmp / "out", "--persistence", "-1")
    assert code == 2 and stderr.count("\n") == 1 and "--persistence" in stderr
    code, _, stderr = cli("identify", tmp / "missing.csv", "-o", tmp / "p.toml")
    assert code == 2 and stderr == f"bgfdi: error: {tmp / 'missing.csv'}: no such file\n"
    assert sorted(p.name for p in tmp.iterdir()) == ["bad.csv"]


def _internal_error(cli: Any, tmp: Path) -> None:
    """3: a bug (here a library function that fails): a short message, the traceback with --debug."""
    import bgfdi_cli.diagnosis

    def bug(*args: Any, **kwargs: Any) -> Any:
        raise ZeroDivisionError("a bug in the engine")

    from bgfdi_cli.params import load_params, write_params

    params = tmp / "params.toml"  # with -p: the error is the only line on stderr
    write_params(load_params(None), params)
    mp = pytest.MonkeyPatch()
    mp.setattr(bgfdi_cli.diagnosis, "diagnose", bug)
    try:
        code, _, stderr = cli("diagnose", SAMPLES / "normal.csv.gz", "-p", params, "-o", tmp / "out", "--no-report")
        assert code == 3
        assert stderr.startswith(f"bgfdi: internal error: {SAMPLES / 'normal.csv.gz'}: ZeroDivisionError: "
                                 "a bug in the engine — this is a bug")
        assert stderr.count("\n") == 1 and "Traceback" not in stderr
        code, _, stderr = cli("--debug", "diagnose", SAMPLES / "normal.csv.gz", "-p", params, "-o", tmp / "out",
                              "--no-report")
        assert code == 3 and "Traceback (most recent call last)" in stderr and "in bug" in stderr
    finally:
        mp.undo()
    assert not (tmp / "out").exists()


#: six shipped logs, each into its own sub-folder (a multi-log diagnosis)
_JOB_LOGS = sorted(str(p) for p in SAMPLES.glob("*.csv.gz") if not p.name.startswith(("lift", "road")))


def _signalled(sig: int, said: str) -> Any:
    def situation(cli: Any, tmp: Path) -> None:
        """Ctrl-C (SIGINT to the process group, as a terminal sends it) or SIGTERM during `diagnose
        -j 2` of six logs, once the first is done: the queued logs are skipped, the command ends
        promptly, the logs done are whole, nothing half-written is left."""
        out = tmp / "out"
        proc = subprocess.Popen([sys.executable, "-m", "bgfdi_cli", "diagnose", *_JOB_LOGS, "-j", "2",
                                 "--no-report", "-o", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, start_new_session=True)
        t0 = time.monotonic()
        while not list(out.glob("*/summary.json")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() - t0 < 120, "no log was diagnosed"
            time.sleep(0.02)
        os.killpg(proc.pid, sig)
        t_sig = time.monotonic()
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == ExitCode.for_signal(sig), err
        assert err.endswith(f"bgfdi: {said}\n"), err
        assert time.monotonic() - t_sig < 10.0
        done = sorted(p.parent.name for p in out.glob("*/summary.json"))
        assert 1 <= len(done) < len(_JOB_LOGS), done  # some skipped
        assert not list(out.rglob(".*")), "temporary files left behind"
        for d in out.iterdir():  # a log's folder holds all its files or is not there
            assert sorted(p.name for p in d.iterdir()) == sorted(DIAGNOSE_FILES), d

    return situation


#: code → a function provoking it (fixture ``cli``, a temporary folder)
SITUATIONS: dict[int, Any] = {
    ExitCode.OK: _no_alarm,
    ExitCode.ALARM: _alarm,
    ExitCode.INPUT: _input_error,
    ExitCode.INTERNAL: _internal_error,
    ExitCode.INTERRUPTED: _signalled(signal.SIGINT, "interrupted"),
    ExitCode.TERMINATED: _signalled(signal.SIGTERM, "terminated"),
}


def test_exit_code_table_names_every_exit_code() -> None:
    """The README's table, the codes the commands use (ExitCode) and the top-level --help agree."""
    assert set(EXIT_TABLE) == {int(c) for c in ExitCode} == set(SITUATIONS)
    assert "--exit-zero" in EXIT_TABLE[ExitCode.OK] and "-j" in EXIT_TABLE[ExitCode.INTERRUPTED]
    res = CliRunner().invoke(bgfdi_main, ["--help"])
    top = re.search(r"Exit codes: (.*?)\.", " ".join(res.stdout.split())).group(1)
    assert {int(c) for c in re.findall(r"\b(\d+) [a-z]", top)} == set(EXIT_TABLE)


_SIGNALLED = (ExitCode.INTERRUPTED, ExitCode.TERMINATED)


@pytest.mark.parametrize("code", [pytest.param(c, id=f"exit-{c}", marks=[pytest.mark.slow] if c in _SIGNALLED else [])
                                  for c in sorted(EXIT_TABLE)])
def test_exit_code_table_row(code: int, cli: Any, tmp_path: Path) -> None:
    """The situation of one row of the table exits with its code, and does what the row says."""
    if code in _SIGNALLED and sys.platform == "win32":
        pytest.skip("POSIX signals")
    SITUATIONS[code](cli, tmp_path)


# ----------------------------------------------------------------------------------------------
# make demo


def _text_table(lines: list[str]) -> list[dict[str, str]]:
    """The rows of a table printed by scripts/demo.py: a header, a dashed rule whose runs of
    dashes give the columns, then one line per row."""
    head, rule, *rows = lines
    spans = [m.span() for m in re.finditer(r"-+", rule)]
    cols = [(a, b if k < len(spans) - 1 else None) for k, (a, b) in enumerate(spans)]
    names = [head[a:b].strip() for a, b in cols]
    return [{n: row[a:b].strip() for n, (a, b) in zip(names, cols, strict=True)} for row in rows]


def _tables(stdout: str) -> dict[str, list[dict[str, str]]]:
    """Title line → rows, for every table in the demo's output."""
    lines = stdout.splitlines()
    out = {}
    for k, line in enumerate(lines):
        if k + 2 < len(lines) and re.fullmatch(r"[- ]+", lines[k + 2] or "x") and lines[k + 2].startswith("-"):
            end = next((j for j in range(k + 3, len(lines)) if not lines[j].strip()), len(lines))
            out[line] = _text_table(lines[k + 1:end])
    return out


def _check_row(row: dict[str, str], truth: dict[str, Any], cols: list[str]) -> None:
    """A table row says what the diagnosis found, against the log's ground truth."""
    scenario, verdict, first, onset, residuals, likely, candidates = (row[c] for c in cols)
    onsets = dict(truth.get("onsets_s") or {})
    for f in truth.get("faults") or []:
        onsets.setdefault(f["name"], f["onset_s"])
    if not onsets:
        assert (verdict, first, onset, residuals, likely, candidates) == ("healthy", "-", "-", "-", "-", "-"), row
        return
    assert verdict == "fault", row
    assert onset == ", ".join(f"{n}@{t:g}" for n, t in sorted(onsets.items(), key=lambda kv: kv[1])), row
    assert float(first) >= min(onsets.values()), row  # no alarm before the fault
    assert set(onsets) <= set(candidates.split(";")), row  # the true fault among the candidates
    assert set(likely.split(" + ")) == set(onsets), row  # and named: one fault per fault, no union
    assert re.fullmatch(r"r[123]_\w+( r[123]_\w+)*", residuals), row


@pytest.mark.slow
def test_make_demo(tmp_path: Path) -> None:
    """The Quick start's make targets exist; `make demo`'s script, run on the shipped logs, writes
    and prints what the README says: the parameters identified on the calibration logs, every
    shipped scenario diagnosed into <out>/<scenario>/, the what-if injections into
    <out>/what-if/<scenario>/, one table for each with the README's columns, each row true to the
    log's ground truth."""
    quick = sections(level="##")["Quick start"]
    for target in re.findall(r"`make ([\w-]+)`", quick):
        dry = subprocess.run(["make", "-n", "-C", str(ROOT), target], capture_output=True, text=True, timeout=60)
        assert dry.returncode == 0, f"`make {target}`: {dry.stderr}"
        if target == "demo":
            assert "scripts/demo.py" in dry.stdout
    out = tmp_path / "demo"
    env = dict(os.environ, BGFDI_DEMO_OUT=str(out), SOURCE_DATE_EPOCH=SOURCE_DATE_EPOCH)
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "demo.py")], capture_output=True, text=True,
                         env=env, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    para = re.search(r"`make demo` creates.*?\n\n", quick, flags=re.S).group(0).replace("\n", " ")
    described = re.search(r"prints one table \(([^)]*)\)", para).group(1).split(", ")
    tables = _tables(run.stdout)
    assert len(tables) == 2, run.stdout
    (title, rows), (wtitle, wrows) = tables.items()
    assert title.startswith("Diagnosis of the shipped scenarios") and wtitle.startswith("What-if")
    cols = list(rows[0])
    assert len(cols) == len(described) and all(h.startswith(c) for c, h in zip(described, cols, strict=True)), (
        f"README demo table {described} vs the demo's {cols}")
    assert list(wrows[0]) == cols  # "the same table for those"
    # identified on the shipped calibration logs
    doc = tomllib.loads((out / "params.toml").read_text(encoding="utf-8"))
    used = {Path(src["path"]).name for src in doc["meta"]["sources"]}
    assert {"lift_calibration.csv.gz", "road_calibration.csv.gz"} <= used
    # every shipped scenario that has a log, diagnosed into <out>/<scenario>/
    shipped = {}
    for truth_file in sorted(SAMPLES.glob("*.truth.json")):
        truth = json.loads(truth_file.read_text(encoding="utf-8"))
        sf = (truth.get("simulation") or {}).get("scenario_file")
        if sf and truth_file.with_name(truth_file.name.replace(".truth.json", ".csv.gz")).exists():
            shipped[Path(sf).stem] = truth
    scenarios = sorted(p.stem for p in (ROOT / "configs" / "scenarios").glob("*.toml"))
    assert [r[cols[0]] for r in rows] == [s for s in scenarios if s in shipped]
    for row in rows:
        name = row[cols[0]]
        _check_row(row, shipped[name], cols)
        assert sorted(p.name for p in (out / name).iterdir()) == sorted((*DIAGNOSE_FILES, "report.pdf"))
        assert _verdict(out / name) == row[cols[1]]
    # each scenario injected into the healthy log, with its trajectory plot, into what-if/<scenario>/
    assert [r[cols[0]] for r in wrows] == scenarios
    for row in wrows:
        w = out / "what-if" / row[cols[0]]
        _check_row(row, json.loads((w / "faulty.truth.json").read_text(encoding="utf-8")), cols)
        assert {"faulty.csv.gz", "faulty.truth.json", "trajectory.pdf", "diagnosis"} <= {p.name for p in w.iterdir()}
        assert (w / "trajectory.pdf").read_bytes().startswith(b"%PDF")
        assert _verdict(w / "diagnosis") == row[cols[1]]

"""`bgfdi diagnose -j 2` when its worker processes are killed outright (SIGKILL while a log's outputs
are being written): the logs without a result run once more on a new pool; killed again, they are
reported lost (exit 3) and the others keep their outputs; no staging folder is left."""

from __future__ import annotations

import gzip
import json
import os
import signal
import threading
import time
from pathlib import Path

import psutil
import pytest
from click.testing import CliRunner

from bgfdi_cli.cli import main

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
FILES = ("alarms.csv", "alarms.parquet", "residuals.parquet", "summary.json")


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """Three short CSV logs cut from the sample logs (10 s at 200 Hz)."""
    d = tmp_path_factory.mktemp("pool")
    paths = []
    for k, name in enumerate(("normal", "road_calibration", "speed_bias")):
        with gzip.open(SAMPLES / f"{name}.csv.gz", "rt") as fh:
            lines = fh.readlines()
        p = d / f"log{k}.csv"
        p.write_text("".join(lines[:2001]))
        paths.append(str(p))
    return paths


class _PoolKiller(threading.Thread):
    """SIGKILLs every pool worker (a forked child of this process) each time a new staging folder
    appears in ``folder``, up to ``times`` times."""

    def __init__(self, folder: Path, times: int) -> None:
        super().__init__(daemon=True)
        self.folder, self.times = folder, times
        self.kills = 0
        self.stop = threading.Event()

    def run(self) -> None:
        me = psutil.Process()
        seen: set[str] = set()
        while self.kills < self.times and not self.stop.is_set():
            try:
                new = {p.name for p in self.folder.glob(".bgfdi-*") if p.is_dir()} - seen
            except OSError:
                new = set()
            if not new:
                time.sleep(0.002)
                continue
            seen |= new
            for child in me.children():
                if child.cmdline() == me.cmdline():  # forked: a pool worker
                    os.kill(child.pid, signal.SIGKILL)
            self.kills += 1


def _run_killing(logs, out: Path, times: int):
    killer = _PoolKiller(out / "log1", times)
    killer.start()
    try:
        r = CliRunner().invoke(main, ["diagnose", *logs, "-o", str(out), "-j", "2", "--json"])
    finally:
        killer.stop.set()
        killer.join(30)
    return r, killer.kills


@pytest.mark.slow
def test_killed_pool_workers_retry_then_lose(logs, tmp_path):
    r, kills = _run_killing(logs, tmp_path / "once", times=1)
    assert kills == 1
    assert r.exit_code == 0, r.output
    assert [x["verdict"] for x in json.loads(r.stdout)] == ["healthy"] * 3
    ref = tmp_path / "ref"
    assert CliRunner().invoke(main, ["diagnose", logs[1], "-o", str(ref), "--no-report"]).exit_code == 0
    for f in FILES:
        assert (tmp_path / "once" / "log1" / f).read_bytes() == (ref / f).read_bytes(), f
    assert not list(tmp_path.rglob(".bgfdi-*"))

    r, kills = _run_killing(logs, tmp_path / "twice", times=2)
    assert kills == 2
    assert r.exit_code == 3, r.output
    res = json.loads(r.stdout)
    assert res[1]["verdict"] is None and res[1]["internal"] is True and res[1]["out"] is None
    assert f"bgfdi: error: {logs[1]}: the worker process diagnosing it died (twice)" in r.stderr
    assert "this is a bug" not in r.stderr
    assert not (tmp_path / "twice" / "log1").exists()
    for x in res:  # a log also in flight when the workers were killed may be lost with it
        assert (x["verdict"] is None) == (x["out"] is None)
    assert not list(tmp_path.rglob(".bgfdi-*"))

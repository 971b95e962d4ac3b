"""`bgfdi diagnose --dask`: the logs as tasks of a distributed LocalCluster started here (two worker
processes of one thread on 127.0.0.1), against `-j 1` — the same bytes, lines, JSON and exit code;
a worker killed mid-log (SIGKILL while its log's outputs are being written) → the log is retried
on another worker, or reported lost once every allowed attempt died; no partial output folder."""

from __future__ import annotations

import gzip
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from _support.cluster import ALLOWED_FAILURES
from click.testing import CliRunner

from bgfdi_cli.cli import main

distributed = pytest.importorskip("distributed")

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
FILES = ("alarms.csv", "alarms.parquet", "residuals.parquet", "summary.json")


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """Three short CSV logs cut from the sample logs (10 s at 200 Hz; the second from 45 s, across
    the onset of its current bias on rl at 50 s) and a path that is not a log."""
    d = tmp_path_factory.mktemp("fleet")
    paths = []
    for k, (name, start) in enumerate([("normal", 0), ("current_bias_rl", 9000), ("road_calibration", 0)]):
        with gzip.open(SAMPLES / f"{name}.csv.gz", "rt") as fh:
            lines = fh.readlines()
        p = d / f"log{k}.csv"
        p.write_text("".join([lines[0], *lines[1 + start:2001 + start]]))
        paths.append(str(p))
    return paths, str(d / "missing.csv")


def _run(args, env=None):
    return CliRunner().invoke(main, args, env=env)


def _leftovers(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob(".bgfdi-*"))


def test_dask_matches_jobs_1_byte_for_byte(cluster, logs, tmp_path):
    paths, missing = logs
    ref = tmp_path / "j1"
    r1 = _run(["diagnose", *paths, missing, "-o", str(ref), "--no-report", "-j", "1", "--json"])
    # a real process, as a user runs it; distributed imported only for --dask
    code = ("import sys; from bgfdi_cli.cli import main; "
            f"c = main({['diagnose', *paths, missing, '-o', str(tmp_path / 'dask'), '--no-report', '--json']!r}, "
            "standalone_mode=False); print('distributed' in sys.modules, file=sys.stderr); sys.exit(c)")
    env = dict(os.environ, BGFDI_DASK=cluster.scheduler_address)
    cp = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=180)
    assert r1.exit_code == cp.returncode == 2  # the missing log; the others are diagnosed
    got, want = json.loads(cp.stdout), json.loads(r1.stdout)
    for x in got:
        x["out"] = x["out"] and x["out"].replace(str(tmp_path / "dask"), str(ref))
    assert got == want
    assert [x["verdict"] for x in got] == ["healthy", "fault", "healthy", None]
    assert cp.stderr.strip().splitlines()[-1] == "True"
    assert f"bgfdi: error: {missing}: no such file" in cp.stderr
    for k in range(3):
        for f in FILES:
            assert (tmp_path / "dask" / f"log{k}" / f).read_bytes() == (ref / f"log{k}" / f).read_bytes(), (k, f)
    assert sorted(p.name for p in (tmp_path / "dask").iterdir()) == ["fleet.csv", "fleet.parquet", "log0", "log1", "log2"]
    assert _leftovers(tmp_path) == []
    # the result lines too, from a run of the same logs through the same command frame
    r2 = _run(["diagnose", *paths, "-o", str(tmp_path / "lines"), "--no-report", "--dask", cluster.scheduler_address])
    r3 = _run(["diagnose", *paths, "-o", str(tmp_path / "lines"), "--no-report"])
    assert r2.exit_code == r3.exit_code == 1
    assert r2.stdout == r3.stdout and "log1.csv: fault" in r2.stdout


def test_plain_runs_do_not_import_distributed(logs, tmp_path):
    code = ("import sys; from bgfdi_cli.cli import main; "
            f"main({['diagnose', logs[0][0], '-o', str(tmp_path / 'o'), '--no-report']!r}, standalone_mode=False); "
            "print('distributed' in sys.modules)")
    env = {k: v for k, v in os.environ.items() if k != "BGFDI_DASK"}
    cp = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=180)
    assert cp.returncode == 0, cp.stderr
    assert cp.stdout.strip().splitlines()[-1] == "False"


class _Killer(threading.Thread):
    """SIGKILLs the worker diagnosing log ``k`` while that log's staging folder exists (its
    outputs half-written), up to ``times`` times."""

    def __init__(self, address: str, folder: Path, k: int, times: int) -> None:
        super().__init__(daemon=True)
        self.address, self.folder, self.k, self.times = address, folder, k, times
        self.kills = 0
        self.stop = threading.Event()

    def _staging(self) -> set[str]:
        try:
            return {p.name for p in self.folder.glob(".bgfdi-*") if p.is_dir()}
        except OSError:
            return set()

    def run(self) -> None:
        seen: set[str] = set()  # the staging folders of the attempts killed (a killed one stays)
        with distributed.Client(self.address, set_as_default=False) as client:
            while self.kills < self.times and not self.stop.is_set():
                if not self._staging() - seen:
                    time.sleep(0.002)
                    continue
                for addr, keys in client.processing().items():
                    if any(str(key).startswith(f"bgfdi-diagnose-{self.k}-") for key in keys):
                        pid = client.run(os.getpid, workers=[addr])[addr]
                        os.kill(pid, signal.SIGKILL)
                        self.kills += 1
                        seen |= self._staging()
                        break


def _with_killer(cluster, logs, out: Path, times: int):
    paths = logs[0]
    killer = _Killer(cluster.scheduler_address, out / "log1", 1, times)
    killer.start()
    try:
        r = _run(["diagnose", *paths, "-o", str(out), "--dask", cluster.scheduler_address, "--json"])
    finally:
        killer.stop.set()
        killer.join(30)
    return r, killer.kills


@pytest.mark.slow
def test_a_worker_killed_mid_log_is_retried(doomed_cluster, logs, tmp_path):
    r, kills = _with_killer(doomed_cluster, logs, tmp_path / "out", times=1)
    assert kills == 1
    assert r.exit_code == 1, r.output  # log1 alarms; every log was diagnosed
    res = json.loads(r.stdout)
    assert [x["verdict"] for x in res] == ["healthy", "fault", "healthy"]
    ref = tmp_path / "ref"
    assert _run(["diagnose", logs[0][1], "-o", str(ref), "--no-report"]).exit_code == 1
    for f in FILES:
        assert (tmp_path / "out" / "log1" / f).read_bytes() == (ref / f).read_bytes(), f
    assert (tmp_path / "out" / "log1" / "report.pdf").is_file()
    assert _leftovers(tmp_path) == []


@pytest.mark.slow
def test_a_log_whose_workers_all_die_is_reported_lost(doomed_cluster, logs, tmp_path):
    out = tmp_path / "out"
    r, kills = _with_killer(doomed_cluster, logs, out, times=ALLOWED_FAILURES + 1)
    assert kills == ALLOWED_FAILURES + 1
    assert r.exit_code == 3, r.output  # per the contract: a log not diagnosed for a reason not in the input
    res = json.loads(r.stdout)
    assert [x["verdict"] for x in res] == ["healthy", None, "healthy"]
    assert res[1]["internal"] is True and res[1]["out"] is None
    assert f"died {ALLOWED_FAILURES + 1} times" in res[1]["error"]
    assert f"bgfdi: error: {logs[0][1]}: the Dask workers diagnosing it died" in r.stderr
    assert "this is a bug" not in r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["fleet.csv", "fleet.parquet", "log0", "log2"]  # no folder for the lost log
    assert all((out / n / "report.pdf").is_file() for n in ("log0", "log2"))
    assert _leftovers(tmp_path) == []


def test_unreachable_scheduler_is_an_input_error_and_writes_nothing(logs, tmp_path):
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        r = _run(["diagnose", logs[0][0], "-o", str(tmp_path / "o"), "--dask", "tcp://127.0.0.1:1"])
    assert r.exit_code == 2
    assert r.stderr.startswith("bgfdi: error: tcp://127.0.0.1:1: cannot reach the Dask scheduler")
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_jobs_and_dask(logs, tmp_path):
    log = logs[0][0]
    r = _run(["diagnose", log, "-o", str(tmp_path / "o"), "-j", "2", "--dask", "tcp://127.0.0.1:1"])
    assert r.exit_code == 2 and "--dask and -j/--jobs exclude each other" in r.stderr
    # an explicit -j beats the environment's scheduler: a local run, no connection tried
    r = _run(["diagnose", log, "-o", str(tmp_path / "o"), "-j", "1", "--no-report"],
             env={"BGFDI_DASK": "tcp://127.0.0.1:1"})
    assert r.exit_code == 0, r.output
    assert np.all([(tmp_path / "o" / f).is_file() for f in FILES])


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*")) if root.exists() else []


@pytest.mark.slow
def test_ctrl_c_cancels_the_queued_logs_and_waits_for_the_running_ones(cluster, logs, tmp_path):
    paths = logs[0] * 2  # six logs: some still queued when the first outputs are written
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "bgfdi_cli", "diagnose", *paths, "-o", str(out),
                             "--dask", cluster.scheduler_address],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not list(out.glob("*/.bgfdi-*")) and time.monotonic() < deadline:
            time.sleep(0.002)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "bgfdi: interrupted"
    before = _tree(out)
    time.sleep(3.0)  # nothing of this command is still running anywhere
    assert _tree(out) == before
    assert not [p for p in before if ".bgfdi-" in p]
    folders = [p for p in out.iterdir()] if out.exists() else []
    assert len(folders) < len(paths)  # the queued logs were not diagnosed
    for f in folders:  # every folder there is whole
        assert sorted(p.name for p in f.iterdir()) == sorted([*FILES, "report.pdf"])
    cluster.wait_for_workers(2, timeout=120)


def test_workers_of_another_bgfdi_are_refused_before_anything_is_written(cluster, logs, tmp_path, monkeypatch):
    import bgfdi_cli

    monkeypatch.setattr(bgfdi_cli, "__version__", "0.0.0-other")
    r = _run(["diagnose", *logs[0], "-o", str(tmp_path / "o"), "--dask", cluster.scheduler_address])
    assert r.exit_code == 2
    line = r.stderr.strip()
    assert line.startswith(f"bgfdi: error: {cluster.scheduler_address}: the Dask worker tcp://127.0.0.1:")
    assert "(and 1 more) runs bgfdi " in line and "this command 0.0.0-other" in line
    assert not (tmp_path / "o").exists()


def test_a_scheduler_file_names_the_scheduler(cluster, logs, tmp_path):
    sched = tmp_path / "scheduler.json"  # as `dask scheduler --scheduler-file` writes it
    sched.write_text(json.dumps({"type": "Scheduler", "address": cluster.scheduler_address}))
    r = _run(["diagnose", logs[0][0], "-o", str(tmp_path / "o"), "--no-report", "--dask", str(sched)])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == sorted(FILES)

"""`bgfdi evaluate --dask`: the campaign's cases as tasks of a distributed LocalCluster started here
(two worker processes of one thread on 127.0.0.1), against `-j 1` — the same bytes of cases.csv,
metrics.json, junit.xml and report.pdf; `--truth` and `--sweep` likewise; a task whose workers all die is
reported (exit 3) and nothing is written; `-j` with `--dask` is a usage error, an explicit `-j`
beats `BGFDI_DASK`."""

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

import pytest
from _support.cluster import ALLOWED_FAILURES
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.evaluation import HEALTHY

distributed = pytest.importorskip("distributed")

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
FILES = ("cases.csv", "cases.parquet", "metrics.json", "junit.xml", "report.pdf")

# two faults of configs/catalogues/scenarios.toml, at one onset inside the 20 s windows below
CATALOGUE = """name = "two"
onsets = [10.0]

[[fault]]
name = "puncture-rl"
target = "rho"
wheel = "rl"
value = -0.02

[[fault]]
name = "current-bias-rl"
target = "current"
wheel = "rl"
kind = "bias"
value = 5.0
"""


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """Two 20 s healthy windows (4000 rows at 200 Hz) cut from the shipped healthy drive, and the catalogue."""
    d = tmp_path_factory.mktemp("campaign")
    with gzip.open(SAMPLES / "normal.csv.gz", "rt") as fh:
        lines = fh.readlines()
    paths = []
    for k, start in enumerate((0, 6000)):
        p = d / f"healthy{k}.csv"
        p.write_text("".join([lines[0], *lines[1 + start:4001 + start]]))
        paths.append(str(p))
    (d / "cat.toml").write_text(CATALOGUE, encoding="utf-8")
    return paths, str(d / "cat.toml")


def _run(args, env=None):
    return CliRunner().invoke(main, args, env=env)


def _same(a: Path, b: Path) -> None:
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir()) == sorted(FILES)
    for f in FILES:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


@pytest.mark.slow
def test_dask_campaign_matches_jobs_1_byte_for_byte(cluster, campaign, tmp_path):
    paths, cat = campaign
    ref = tmp_path / "j1"
    r1 = _run(["evaluate", *paths, "--catalogue", cat, "-o", str(ref), "-j", "1", "--require", "false_alarms==0"])
    assert r1.exit_code == 0, r1.output
    # a real process, as a user runs it, the scheduler from the environment
    env = dict(os.environ, BGFDI_DASK=cluster.scheduler_address)
    cp = subprocess.run([sys.executable, "-m", "bgfdi_cli", "evaluate", *paths, "--catalogue", cat,
                         "-o", str(tmp_path / "dask"), "--require", "false_alarms==0"],
                        capture_output=True, text=True, env=env, timeout=180, check=False)
    assert cp.returncode == 0, cp.stderr
    assert cp.stdout.replace(str(tmp_path / "dask"), str(ref)) == r1.stdout
    _same(tmp_path / "dask", ref)
    rows = (ref / "cases.csv").read_text(encoding="utf-8").splitlines()
    assert len(rows) == 1 + 2 * 3  # per log: the healthy case and the two faults
    assert all(r.startswith(tuple(paths)) for r in rows[1:])  # the logs as given, not as the workers saw them
    assert ",puncture-rl," in rows[2] and ",true," in rows[2]  # the fault is detected: a campaign with content


def test_dask_truth_campaign_matches_jobs_1(cluster, tmp_path):
    logs = [str(SAMPLES / "normal.csv.gz"), str(SAMPLES / "current_bias_rl.csv.gz")]
    r1 = _run(["evaluate", "--truth", *logs, "-o", str(tmp_path / "a"), "--no-report"])
    r2 = _run(["evaluate", "--truth", *logs, "-o", str(tmp_path / "b"), "--no-report",
               "--dask", cluster.scheduler_address])
    assert r1.exit_code == r2.exit_code == 0, r2.output
    for f in ("cases.csv", "cases.parquet", "metrics.json", "junit.xml"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def test_jobs_and_dask(campaign, tmp_path):
    paths, cat = campaign
    r = _run(["evaluate", paths[0], "--catalogue", cat, "-o", str(tmp_path / "o"), "-j", "2",
              "--dask", "tcp://127.0.0.1:1"])
    assert r.exit_code == 2 and "--dask and -j/--jobs exclude each other" in r.stderr
    assert not (tmp_path / "o").exists()
    # an explicit -j beats the environment's scheduler: a local run, no connection tried
    r = _run(["evaluate", paths[0], "--catalogue", cat, "-o", str(tmp_path / "o"), "-j", "1", "--no-report"],
             env={"BGFDI_DASK": "tcp://127.0.0.1:1"})
    assert r.exit_code == 0, r.output
    assert (tmp_path / "o" / "cases.csv").is_file()


def test_unreachable_scheduler_is_an_input_error_and_writes_nothing(campaign, tmp_path):
    import dask

    paths, cat = campaign
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        r = _run(["evaluate", paths[0], "--catalogue", cat, "-o", str(tmp_path / "o"), "--dask", "tcp://127.0.0.1:1"])
    assert r.exit_code == 2
    assert "cannot reach the Dask scheduler" in r.stderr
    assert not (tmp_path / "o").exists()


class _Killer(threading.Thread):
    """SIGKILLs the worker running the campaign's first task (its index 0 in the task key) each
    time a worker holds it, up to ``times`` times."""

    def __init__(self, address: str, times: int) -> None:
        super().__init__(daemon=True)
        self.address, self.times = address, times
        self.kills = 0
        self.stop = threading.Event()

    def run(self) -> None:
        killed: set[str] = set()
        with distributed.Client(self.address, set_as_default=False) as client:
            while self.kills < self.times and not self.stop.is_set():
                for addr, keys in client.processing().items():
                    if addr not in killed and any(str(key).startswith("bgfdi-diagnose-0-") for key in keys):
                        pid = client.run(os.getpid, workers=[addr])[addr]
                        os.kill(pid, signal.SIGKILL)
                        killed.add(addr)
                        self.kills += 1
                        break
                else:
                    time.sleep(0.005)


@pytest.mark.slow
def test_a_task_whose_workers_all_die_exits_3_and_writes_nothing(doomed_cluster, campaign, tmp_path):
    paths, cat = campaign
    cluster = doomed_cluster
    killer = _Killer(cluster.scheduler_address, ALLOWED_FAILURES + 1)
    killer.start()
    try:
        r = _run(["evaluate", *paths, "--catalogue", cat, "-o", str(tmp_path / "o"),
                  "--dask", cluster.scheduler_address])
    finally:
        killer.stop.set()
        killer.join(30)
    assert killer.kills == ALLOWED_FAILURES + 1
    assert r.exit_code == 3, r.output
    assert f"bgfdi: error: the cases of {HEALTHY} on {paths[0]}: the Dask workers" in r.stderr
    assert f"died {ALLOWED_FAILURES + 1} times" in r.stderr and "nothing written" in r.stderr
    assert "this is a bug" not in r.stderr
    assert not (tmp_path / "o").exists()


def test_plain_campaigns_do_not_import_distributed(campaign, tmp_path):
    paths, cat = campaign
    code = ("import sys; from bgfdi_cli.cli import main; "
            f"c = main({['evaluate', paths[0], '--catalogue', cat, '-o', str(tmp_path / 'o'), '--no-report']!r}, "
            "standalone_mode=False); print('distributed' in sys.modules, c)")
    env = {k: v for k, v in os.environ.items() if k != "BGFDI_DASK"}
    cp = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=180, check=False)
    assert cp.returncode == 0, cp.stderr
    assert cp.stdout.strip().splitlines()[-1] == "False 0"
    assert (tmp_path / "o" / "cases.csv").is_file()


@pytest.mark.slow
def test_dask_sweep_matches_jobs_1(cluster, campaign, tmp_path):
    paths, cat = campaign
    args = ["evaluate", paths[0], "--catalogue", cat, "--sweep", "--sweep-steps", "2", "--no-report"]
    r1 = _run([*args, "-o", str(tmp_path / "a")])
    r2 = _run([*args, "-o", str(tmp_path / "b"), "--dask", cluster.scheduler_address])
    assert r1.exit_code == r2.exit_code == 0, r2.output
    for f in ("cases.csv", "metrics.json", "junit.xml"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    sweep = json.loads((tmp_path / "b" / "metrics.json").read_text(encoding="utf-8"))["sweep"]
    assert len(sweep["puncture-rl"]["probes"]) == 3  # the largest magnitude, then two halvings

"""``--json`` on every command: one JSON document on stdout describing the result (files written
with their sha256, counts, verdicts, metrics and gates), through CliRunner and a real process."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.logs import read_log

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"
ENV = {"SOURCE_DATE_EPOCH": "1700000000"}


pytestmark = pytest.mark.usefixtures("restore_bgfdi_logger")


def run(*args: str | Path):
    return CliRunner().invoke(main, [str(a) for a in args], env=ENV)


def doc_of(res) -> dict:
    """The result document: stdout holds nothing else."""
    assert res.exit_code in (0, 1), res.stderr
    return json.loads(res.stdout)


def check_file(rec: dict, path: Path) -> None:
    data = path.read_bytes()
    assert rec == {"path": str(path), "sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}


@pytest.fixture(scope="module")
def road(tmp_path_factory):
    """A short healthy road drive written by ``simulate --json`` (its document, its path)."""
    d = tmp_path_factory.mktemp("json")
    out = d / "road.csv.gz"
    res = CliRunner().invoke(main, ["simulate", "--duration", "8", "--rate", "200", "--seed", "4", "-o", str(out), "--json"],
                             env=ENV)
    return doc_of(res), out


def test_simulate_json_names_the_files_and_counts(road, tmp_path):
    doc, out = road
    check_file(doc["output"], out)
    check_file(doc["truth"], out.with_name("road.truth.json"))
    assert doc["samples"] == read_log(str(out)).n == 8 * 200 + 1
    assert (doc["drive"], doc["duration_s"], doc["rate_hz"], doc["seed"]) == ("road", 8.0, 200.0, 4)
    assert doc["faults"] == []
    res = run("simulate", "--drive", "lift", "--duration", "3", "--fault", "R:fl:step:start=1,value=0.1",
              "-o", tmp_path / "l.csv", "--json")
    faults = doc_of(res)["faults"]
    assert [(f["name"], f["onset_s"], f["in_log"]) for f in faults] == [("R_fl", 1.0, True)]


def test_inject_json_with_and_without_diagnosis(road, tmp_path):
    _, healthy = road
    out = tmp_path / "f.csv.gz"
    doc = doc_of(run("inject", healthy, "--fault", "current:fr:bias:start=4,value=3", "-o", out, "--json"))
    check_file(doc["output"], out)
    check_file(doc["truth"], tmp_path / "f.truth.json")
    assert doc["changed"] > 0 and doc["faults_in_log"] == ["current_fr"] and doc["diagnosis"] is None
    assert doc["trajectory_plot"] is None and doc["input"] == str(healthy)
    res = run("inject", healthy, "--fault", "current:fr:bias:start=4,value=3", "-o", tmp_path / "g.csv.gz",
              "--diagnose", tmp_path / "d", "--no-report", "--json")
    assert res.exit_code == 1  # the alarm's exit code, with the document all the same
    diag = doc_of(res)["diagnosis"]
    assert diag["verdict"] == "fault" and diag["alarms"] >= 1 and "r1_fr" in diag["residuals"]
    assert diag["candidates"][0] == "current_fr" and 4.0 < diag["first_alarm_s"] < 5.0
    names = sorted(Path(f["path"]).name for f in diag["files"])
    assert names == ["alarms.csv", "alarms.parquet", "residuals.parquet", "summary.json"]
    for f in diag["files"]:
        check_file(f, Path(f["path"]))


def test_evaluate_json_metrics_gates_and_files(tmp_path):
    log = SAMPLES / "current_bias_rl.csv.gz"
    res = run("evaluate", "--truth", log, "-o", tmp_path / "e", "--no-report", "--json",
              "--require", "tdr>=1", "--require", "false_alarms>=1")
    assert res.exit_code == 1  # the second gate fails: named on stderr, the document on stdout
    assert "bgfdi: gate failed: false_alarms" in res.stderr
    doc = doc_of(res)
    metrics = json.loads((tmp_path / "e" / "metrics.json").read_text())
    assert doc["metrics"] == metrics["metrics"] and doc["gates"] == metrics["gates"]
    assert [g["passed"] for g in doc["gates"]] == [True, False] and doc["passed"] is False
    assert doc["cases"] == metrics["metrics"]["overall"]["cases"] == 1 and doc["mode"] == "truth"
    assert sorted(Path(f["path"]).name for f in doc["files"]) == ["cases.csv", "cases.parquet", "junit.xml",
                                                                 "metrics.json"]
    for f in doc["files"]:
        check_file(f, Path(f["path"]))
    assert doc["logs"][0]["path"] == str(log)


def test_config_json(tmp_path):
    doc = doc_of(run("config", "show", "--json", "--origins"))
    assert doc["name"] == "robucar" and doc["chain"][-1].endswith("robucar.toml")
    assert doc["config"]["vehicle"]["mass"] > 0 and "vehicle.mass" in doc["origins"]
    out = tmp_path / "v.toml"
    doc = doc_of(run("config", "init", SAMPLES / "normal.csv.gz", "-o", out, "--json"))
    check_file(doc["output"], out)
    assert doc["section"] == "csv" and doc["missing_required"] == [] and "current_fl" in doc["mapped"]


@pytest.mark.parametrize("args", [["fsm", "--json"], ["inspect", str(SAMPLES / "normal.csv.gz"), "--json"]])
def test_every_other_command_has_json(args):
    assert doc_of(run(*args))


def _process(*args: str | Path) -> dict:
    cp = subprocess.run([sys.executable, "-m", "bgfdi_cli", *map(str, args)], capture_output=True, text=True,
                        timeout=300, env={**__import__("os").environ, **ENV})
    assert cp.returncode in (0, 1), cp.stderr
    return json.loads(cp.stdout)


@pytest.mark.slow
def test_json_documents_from_real_processes(tmp_path):
    log = tmp_path / "s.csv"
    doc = _process("simulate", "--duration", "4", "-o", log, "--json")
    check_file(doc["output"], log)
    doc = _process("inject", log, "--fault", "speed:bias:start=1,value=0.5", "-o", tmp_path / "i.csv", "--json")
    check_file(doc["output"], tmp_path / "i.csv")
    assert doc["faults_in_log"] == ["speed"]
    doc = _process("evaluate", "--truth", tmp_path / "i.csv", "-o", tmp_path / "e", "--no-report", "--json")
    assert doc["cases"] == 1 and doc["gates"] == [] and doc["passed"] is True

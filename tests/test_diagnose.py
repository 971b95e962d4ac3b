"""diagnose → outputs (round trip, provenance, determinism, atomicity) and the `bgfdi diagnose` CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from _support.chains import CFG, make_log, simulate_chains
from click.testing import CliRunner

from bgfdi_cli import WHEELS, __version__
from bgfdi_cli.cli import main
from bgfdi_cli.diagnosis import diagnose
from bgfdi_cli.logs import read_log, write_log
from bgfdi_cli.outputs import OUTPUT_FILES, write_outputs
from bgfdi_cli.params import ParameterSet, WheelModel, write_params
from bgfdi_cli.report import write_report


def _params() -> ParameterSet:
    base = ParameterSet.from_config(CFG)
    ps = base
    for w in WHEELS:
        m = base.wheels[w]
        ps = ps.with_wheel(w, WheelModel(m.params, m.delta, (0.15, 0.05, 2.0)))
    return ps


def _r_fault(t, p):
    if t < 2.0:
        return p
    return {**p, "R": p["R"] + np.array([0.0, 0.0, 0.15, 0.0])}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A healthy and a faulty (R_rl +0.15 Ω from 2 s) CSV log, and a parameter file."""
    d = tmp_path_factory.mktemp("diag")
    healthy = make_log(*simulate_chains(4.0, 500.0, seed=21), noise=True, seed=3)
    faulty = make_log(*simulate_chains(4.0, 500.0, seed=22, fault=_r_fault), noise=True, seed=4)
    write_log(healthy, d / "healthy.csv")
    write_log(faulty, d / "faulty.csv.gz")
    t, u, i, te, ts, _sp, _yr = simulate_chains(2.0, 500.0, seed=23, lift=True)
    write_log(make_log(t, u, i, te, ts, noise=True), d / "nospeed.csv")
    write_params(_params(), d / "params.toml")
    return d


def test_outputs_round_trip(files, tmp_path):
    log = read_log(files / "faulty.csv.gz", CFG)
    d = diagnose(log, _params(), None, CFG)
    assert d.verdict == "fault"
    written = write_outputs(d, tmp_path / "out", report=write_report)
    assert [p.name for p in written] == list(OUTPUT_FILES)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(OUTPUT_FILES)  # no temp left
    t = pq.read_table(tmp_path / "out" / "residuals.parquet")
    names = t.column_names
    assert names[:7] == ["time", "r1_fl", "a1_fl", "r2_fl", "a2_fl", "r3_fl", "a3_fl"]
    assert len(names) == 1 + 24 + 12 and names[-1] == "masked_r3_rr"
    assert t.schema.field("r1_rl").type == "float" and t.schema.field("time").type == "double"
    np.testing.assert_array_equal(t.column("time").to_numpy(), log.time)
    np.testing.assert_allclose(t.column("r1_rl").to_numpy(), d.residuals[:, 0, 2], rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(t.column("masked_r3_fr").to_numpy(), d.masked[:, 2, 1])
    meta = json.loads(t.schema.metadata[b"bgfdi"])
    assert meta["units"]["r1"] == "V" and meta["units"]["a3"] == "N·m"
    assert meta["log"]["sha256"] == log.provenance.sha256 and meta["tool"]["version"] == __version__
    assert meta["settings"]["persistence_s"] == 0.2 and meta["settings"]["filter_s"] > 0
    alarms = pq.read_table(tmp_path / "out" / "alarms.parquet").to_pylist()
    csv_lines = (tmp_path / "out" / "alarms.csv").read_text().splitlines()
    assert csv_lines[0] == ("wheel,residual,onset_s,start_s,end_s,peak_ratio,candidates,"
                            "magnitude,magnitude_low,magnitude_high,unit,explained")
    assert len(alarms) == len(csv_lines) - 1 == len(d.alarms) >= 1
    first = csv_lines[1].split(",")
    assert first[:2] == ["rl", "r1"] and first[4] == "" and first[6].split(";")[0] == "R_rl"  # ranked first
    assert float(first[7]) == pytest.approx(0.15, rel=0.1) and first[10] == "Ω"  # ΔR = 0.15 Ω, within 10 %
    assert float(first[8]) < float(first[7]) < float(first[9]) and 0.5 < float(first[11]) <= 1.0
    assert alarms[0]["end_s"] is None and alarms[0]["start_s"] == pytest.approx(float(first[3]))
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["verdict"] == "fault" and s["first_alarm_s"] == pytest.approx(float(first[3]))
    assert s["alarms"][0]["candidates"] == first[6] and s["residuals_alarmed"] == ["r1_rl"]
    assert s["unavailable"] == [] and any(m["reason"] == "edge" for m in s["masked"])
    assert (tmp_path / "out" / "report.pdf").read_bytes()[:5] == b"%PDF-"


def test_unavailable_r3_is_null_and_reported(files, tmp_path):
    d = diagnose(read_log(files / "nospeed.csv", CFG), _params(), None, CFG)
    write_outputs(d, tmp_path)
    assert not (tmp_path / "report.pdf").exists()
    t = pq.read_table(tmp_path / "residuals.parquet")
    assert t.column("r3_fl").null_count == t.num_rows and t.column("a3_rr").null_count == t.num_rows
    assert t.column("r1_fl").null_count == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert {u["residual"] for u in s["unavailable"]} == {f"r3_{w}" for w in WHEELS}
    assert all("speed" in u["reason"] for u in s["unavailable"])


def test_outputs_are_byte_deterministic(files, tmp_path):
    log = read_log(files / "faulty.csv.gz", CFG)
    for k in (1, 2):
        write_outputs(diagnose(log, _params(), None, CFG), tmp_path / str(k), report=write_report)
    for f in OUTPUT_FILES:
        assert (tmp_path / "1" / f).read_bytes() == (tmp_path / "2" / f).read_bytes(), f


def test_no_partial_output_on_failure(files, tmp_path):
    d = diagnose(read_log(files / "healthy.csv", CFG), _params(), None, CFG)

    def boom(*a, **k):
        raise RuntimeError("report failed")

    with pytest.raises(RuntimeError):
        write_outputs(d, tmp_path / "out", report=boom)
    assert list((tmp_path / "out").iterdir()) == []


# ---------------------------------------------------------------------------- CLI

def _run(args):
    return CliRunner().invoke(main, args, catch_exceptions=False)


def test_cli_exit_codes_and_lines(files, tmp_path):
    p = str(files / "params.toml")
    r = _run(["diagnose", str(files / "healthy.csv"), "-p", p, "-o", str(tmp_path / "h"), "--no-report"])
    assert r.exit_code == 0, r.output
    assert "healthy" in r.output and (tmp_path / "h" / "summary.json").exists()
    r = _run(["diagnose", str(files / "faulty.csv.gz"), "-p", p, "-o", str(tmp_path / "f"), "--no-report"])
    assert r.exit_code == 1 and "fault" in r.output and "r1_rl" in r.output
    r = _run(["diagnose", str(files / "faulty.csv.gz"), "-p", p, "-o", str(tmp_path / "f"), "--no-report",
              "--exit-zero"])
    assert r.exit_code == 0
    r = _run(["diagnose", str(tmp_path / "missing.csv"), "-o", str(tmp_path / "m")])
    assert r.exit_code == 2
    assert r.output.strip().count("\n") == 0 and "missing.csv" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "m").exists() or list((tmp_path / "m").iterdir()) == []
    r = _run(["diagnose", str(files / "healthy.csv"), "-p", str(tmp_path / "nope.toml"), "-o", str(tmp_path / "x")])
    assert r.exit_code == 2 and "nope.toml" in r.output
    r = _run(["diagnose", str(files / "healthy.csv"), "-o", str(tmp_path / "x"), "--persistence", "-1"])
    assert r.exit_code == 2


def test_cli_several_logs_jobs_json_and_errors_per_log(files, tmp_path):
    p = str(files / "params.toml")
    out = tmp_path / "many"
    r = _run(["diagnose", str(files / "healthy.csv"), str(files / "faulty.csv.gz"), str(files / "nospeed.csv"),
              str(tmp_path / "broken.csv"), "-p", p, "-o", str(out), "--no-report", "--jobs", "2", "--json"])
    assert r.exit_code == 2  # one log could not be read; the others were still diagnosed
    res = json.loads(r.stdout)
    assert [x["verdict"] for x in res] == ["healthy", "fault", "healthy", None]
    assert "broken.csv" in res[3]["error"] and "broken.csv" in r.stderr
    assert sorted(x.name for x in out.iterdir()) == ["faulty", "fleet.csv", "fleet.parquet", "healthy", "nospeed"]
    assert res[2]["unavailable"] == [f"r3_{w}" for w in WHEELS]
    s = json.loads((out / "faulty" / "summary.json").read_text())
    assert s["verdict"] == "fault"


def test_cli_real_process(files, tmp_path):
    out = tmp_path / "proc"
    cp = subprocess.run([sys.executable, "-m", "bgfdi_cli", "diagnose", str(files / "faulty.csv.gz"), "-p",
                         str(files / "params.toml"), "-o", str(out), "--no-report"],
                        capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert cp.returncode == 1, cp.stderr
    assert "r1_rl" in cp.stdout and "(most likely R_rl; candidates R_rl;" in cp.stdout  # most likely first
    row = Path(out / "alarms.csv").read_text(encoding="utf-8").splitlines()[1].split(",")
    assert row[6].split(";")[0] == "R_rl" and float(row[7]) == pytest.approx(0.15, rel=0.1)


@pytest.mark.parametrize("diff", ["savgol", "super-twisting"])
def test_cli_other_differentiators_and_filter(files, tmp_path, diff):
    out = tmp_path / diff
    r = _run(["diagnose", str(files / "healthy.csv"), "-p", str(files / "params.toml"), "-o", str(out),
              "--no-report", "--differentiator", diff, "--filter", "0.008", "--exit-zero"])
    assert r.exit_code == 0, r.output
    s = json.loads((out / "summary.json").read_text())
    assert s["settings"]["differentiator"] == diff and s["settings"]["filter_s"] == 0.008
    t = pq.read_table(out / "residuals.parquet")
    assert np.isfinite(t.column("r2_fl").to_numpy()).all()


def test_jobs_do_not_change_the_bytes(files, tmp_path):
    logs = [str(files / "healthy.csv"), str(files / "faulty.csv.gz")]
    p = str(files / "params.toml")
    for j in ("1", "2"):
        r = _run(["diagnose", *logs, "-p", p, "-o", str(tmp_path / j), "--no-report", "--jobs", j])
        assert r.exit_code == 1
    for stem in ("healthy", "faulty"):
        for f in ("alarms.csv", "alarms.parquet", "residuals.parquet", "summary.json"):
            assert (tmp_path / "1" / stem / f).read_bytes() == (tmp_path / "2" / stem / f).read_bytes()

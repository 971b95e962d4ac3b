"""``bgfdi simulate`` end to end, and the sample-log generator's byte-identical regeneration."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.logs import read_log

ROOT = Path(__file__).resolve().parent.parent


def _run(*args: str):
    return CliRunner().invoke(main, ["-q", "simulate", *args], catch_exceptions=False)


def test_simulate_lift_csv_gz_with_truth(tmp_path):
    out = tmp_path / "lift.csv.gz"
    r = _run("--drive", "lift", "--duration", "2", "--rate", "250", "--seed", "5", "-o", str(out))
    assert r.exit_code == 0, r.output
    log = read_log(out)
    assert log.n == 501 and log.dt == pytest.approx(0.004)
    assert log.speed is None and dict(log.vehicle) == {}  # lift: nothing to log for the vehicle
    truth = json.loads((tmp_path / "lift.truth.json").read_text())
    assert truth["simulation"]["drive"] == "lift" and truth["simulation"]["seed"] == 5
    assert truth["faults"] == [] and truth["scenario"] == "normal"
    assert truth["true_parameters"]["rl"]["R"] == 0.32 and truth["true_parameters"]["fl"]["rho"] == 0.28
    # encoder angles lie on the count grid (decimal rounding of the file aside)
    q = 2 * np.pi / 65536
    assert np.max(np.abs(log.wheel_angle / q - np.round(log.wheel_angle / q))) < 2e-3


def test_simulate_road_scenario_mcap(tmp_path):
    sc = tmp_path / "r.toml"
    sc.write_text('name = "r-step"\n[[fault]]\ntarget = "R"\nwheel = "rl"\nprofile = "step"\n'
                  'start = 3.0\nvalue = 0.3\n', encoding="utf-8")
    out = tmp_path / "run.mcap"
    r = _run("--duration", "6", "--rate", "200", "-s", str(sc), "-o", str(out))
    assert r.exit_code == 0, r.output
    log = read_log(out)
    assert log.n == 1201 and log.speed is not None and "heading" in log.vehicle
    truth = json.loads((tmp_path / "run.truth.json").read_text())
    assert truth["onsets_s"] == {"R_rl": 3.0}
    assert truth["simulation"]["profile"] == "cruise" and truth["scenario"] == "r-step"
    assert log.provenance.metadata  # the run is described in the MCAP metadata
    # the faulty wheel draws less current than its healthy neighbours after the step
    late = log.time > 5.0
    assert log.current[late, 2].mean() < log.current[late, 0].mean() - 1.0
    early = (log.time > 1.0) & (log.time < 2.9)
    assert abs(log.current[early, 2].mean() - log.current[early, 0].mean()) < 0.05


def test_simulate_is_deterministic(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    for p in (a, b):
        assert _run("--duration", "3", "--rate", "200", "--profile", "urban", "--seed", "9",
                    "-o", str(p)).exit_code == 0
    assert a.read_bytes() == b.read_bytes()
    c = tmp_path / "c.csv"
    assert _run("--duration", "3", "--rate", "200", "--profile", "urban", "--seed", "10",
                "-o", str(c)).exit_code == 0
    assert a.read_bytes() != c.read_bytes()


def test_csv_speed_profile_and_per_wheel_controller(tmp_path):
    prof = tmp_path / "p.csv"
    prof.write_text("time,speed\n0,0\n1,0\n3,2\n", encoding="utf-8")
    out = tmp_path / "p.csv.gz"
    r = _run("--duration", "8", "--rate", "200", "--profile", str(prof), "--controller", "per-wheel",
             "-o", str(out))
    assert r.exit_code == 0, r.output
    log = read_log(out)
    assert abs(np.mean(log.speed[log.time > 7.0]) - 2.0) < 0.02


@pytest.mark.parametrize("args, needle", [
    (["--profile", "moon"], "unknown speed profile 'moon'"),
    (["--drive", "flying"], "Invalid value for '--drive'"),
    (["--duration", "-1"], "duration must be > 0"),
    (["--rate", "20"], "rate must be ≥ 100 Hz"),
])
def test_usage_errors_exit_2_without_output(tmp_path, args, needle):
    out = tmp_path / "x.csv"
    r = CliRunner().invoke(main, ["simulate", *args, "-o", str(out)], catch_exceptions=False)
    assert r.exit_code == 2
    assert needle in r.output
    assert not out.exists() and not (tmp_path / "x.truth.json").exists()


def test_bad_scenario_and_profile_files_name_the_file(tmp_path):
    sc = tmp_path / "bad.toml"
    sc.write_text('[[fault]]\ntarget = "R"\nwheel = "rx"\nstart = 1.0\nvalue = 0.1\n', encoding="utf-8")
    r = CliRunner().invoke(main, ["simulate", "-s", str(sc), "-o", str(tmp_path / "x.csv")])
    assert r.exit_code == 2 and "bad.toml" in r.output and "unknown wheel 'rx'" in r.output
    prof = tmp_path / "prof.csv"
    prof.write_text("time,speed\n0,0\n0,1\n", encoding="utf-8")
    r = CliRunner().invoke(main, ["simulate", "--profile", str(prof), "-o", str(tmp_path / "y.csv")])
    assert r.exit_code == 2 and "prof.csv" in r.output and "strictly increasing" in r.output
    neg = tmp_path / "neg.toml"
    neg.write_text('[[fault]]\ntarget = "R"\nwheel = "fr"\nprofile = "ramp"\nstart = 0.5\nrate = -1.0\n',
                   encoding="utf-8")
    r = CliRunner().invoke(main, ["simulate", "--duration", "1", "-s", str(neg), "-o", str(tmp_path / "n.csv")])
    assert r.exit_code == 2 and "neg.toml" in r.output and "R_fr" in r.output and "not physical" in r.output
    # a vehicle-speed sensor fault needs the speed signal, which a lift run does not log
    sp = ROOT / "configs" / "scenarios" / "speed-bias.toml"
    r = CliRunner().invoke(main, ["simulate", "--drive", "lift", "--duration", "1", "-s", str(sp),
                                  "-o", str(tmp_path / "z.csv")])
    assert r.exit_code == 2 and "speed" in r.output


def test_shipped_scenarios_parse_and_target_rear_left():
    from bgfdi_cli.scenario import load_scenario

    names = {p.stem: load_scenario(p) for p in (ROOT / "configs" / "scenarios").glob("*.toml")}
    assert set(names) >= {"normal", "resistance-ramp-rl", "friction-ramp-rl", "puncture-rl",
                          "current-bias-rl", "speed-bias"}
    assert names["normal"].faults == ()
    r = names["resistance-ramp-rl"].faults[0]
    assert (r.target, r.wheel, r.start, r.rate) == ("R", "rl", 50.0, 0.0125)
    assert 50.0 + r.max / r.rate <= 75.0  # the cap is reached inside a 78 s run
    p = names["puncture-rl"].faults[0]
    assert (p.target, p.wheel, p.value) == ("rho", "rl", -0.02)


def _sample_script():
    spec = importlib.util.spec_from_file_location("make_sample_logs", ROOT / "scripts" / "make_sample_logs.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("make_sample_logs", mod)  # dataclasses need the module registered
    spec.loader.exec_module(mod)
    return mod


def test_sample_log_generation_is_byte_identical(tmp_path):
    mod = _sample_script()
    from dataclasses import replace

    runs = [replace(r, duration=2.0) for r in mod.RUNS if r.name in ("lift_calibration", "puncture_rl")]
    digests = []
    for d in ("a", "b"):
        out = tmp_path / d
        out.mkdir()
        files = [p for r in runs for p in mod.make_run(r, out)]
        mod.write_sums(out)
        digests.append({p.name: p.read_bytes() for p in files})
        digests[-1]["SHA256SUMS"] = (out / "SHA256SUMS").read_bytes()
    assert digests[0].keys() == digests[1].keys() and len(digests[0]) == 7
    for k in digests[0]:
        assert digests[0][k] == digests[1][k], k
    # the compact MCAP reads back as the CSV does
    a = read_log(tmp_path / "a" / "puncture_rl.mcap")
    b = read_log(tmp_path / "a" / "puncture_rl.csv.gz")
    np.testing.assert_array_equal(a.current, b.current)
    np.testing.assert_allclose(a.speed, b.speed, atol=1e-4)


def test_shipped_sample_logs_match_their_checksums():
    from bgfdi_cli._atomic import sha256_file

    folder = ROOT / "sample_logs"
    sums = (folder / "SHA256SUMS").read_text().splitlines()
    assert len(sums) == 27
    total = 0
    for line in sums:
        digest, name = line.split("  ")
        assert sha256_file(folder / name) == digest, name
        total += (folder / name).stat().st_size
    assert total <= 15_000_000


def test_params_file_and_one_off_fault(tmp_path):
    """Per-wheel parameters come from a parameter file; --fault adds a one-off fault."""
    from bgfdi_cli.params import WheelModel, load_params, write_params

    ps = load_params(None)
    m = ps.wheels["fr"]
    ps = ps.with_wheel("fr", WheelModel(params=m.params.replace(R=0.5), delta=m.delta,
                                        unstructured=m.unstructured))
    pfile = tmp_path / "p.toml"
    write_params(ps, pfile)
    out = tmp_path / "lift.csv"
    r = _run("--drive", "lift", "--duration", "4", "--rate", "200", "-p", str(pfile),
             "--fault", "Fx:rr:step:start=2,value=40", "-o", str(out))
    assert r.exit_code == 0, r.output
    truth = json.loads((tmp_path / "lift.truth.json").read_text())
    assert truth["true_parameters"]["fr"]["R"] == 0.5 and truth["true_parameters"]["fl"]["R"] == 0.32
    assert truth["onsets_s"] == {"Fx_rr": 2.0} and truth["simulation"]["params_file"] == str(pfile)
    ref = tmp_path / "ref.csv"
    assert _run("--drive", "lift", "--duration", "4", "--rate", "200", "-o", str(ref)).exit_code == 0
    a, b = read_log(out), read_log(ref)
    assert not np.array_equal(a.current[:, 1], b.current[:, 1])  # R_fr differs from the start
    np.testing.assert_array_equal(a.current[:, [0, 2]], b.current[:, [0, 2]])
    before = a.time < 2.0
    np.testing.assert_array_equal(a.wheel_angle[before, 3], b.wheel_angle[before, 3])
    # a load on the free wheel slows it down
    assert a.wheel_angle[-1, 3] < b.wheel_angle[-1, 3]


def test_shipped_sample_logs_show_what_their_readme_says(tmp_path):
    """Golden files: identify on the two calibration logs, then every scenario log raises exactly
    the alarms sample_logs/README.md promises (end to end through the CLI)."""
    folder = ROOT / "sample_logs"
    params = tmp_path / "params.toml"
    r = CliRunner().invoke(main, ["-q", "identify", str(folder / "lift_calibration.csv.gz"),
                                  "--road", str(folder / "road_calibration.csv.gz"), "-o", str(params)])
    assert r.exit_code == 0, r.output
    expected = {  # log → (exit code, {(wheel, residual)}, a candidate every alarm must name)
        "road_calibration": (0, set(), None),
        "normal": (0, set(), None),
        "resistance_ramp_rl": (1, {("rl", "r1")}, "R_rl"),
        "friction_ramp_rl": (1, {("rl", "r2")}, "fe_rl"),
        "puncture_rl": (1, {("rl", "r3")}, "rho_rl"),
        "current_bias_rl": (1, {("rl", "r1"), ("rl", "r2")}, "current_rl"),
        "speed_bias": (1, {(w, "r3") for w in ("fl", "fr", "rl", "rr")}, "speed"),
    }
    logs = [str(folder / f"{name}.mcap") for name in expected]
    out = tmp_path / "diag"
    r = CliRunner().invoke(main, ["-q", "diagnose", *logs, "-p", str(params), "-o", str(out),
                                  "--no-report", "--exit-zero"])
    assert r.exit_code == 0, r.output
    for name, (code, alarms, cand) in expected.items():
        summary = json.loads((out / name / "summary.json").read_text())
        got = {(a["wheel"], a["residual"]) for a in summary["alarms"]}
        assert summary["verdict"] == ("fault" if code else "healthy"), (name, summary["alarms"])
        assert got == alarms, (name, sorted(got))
        for a in summary["alarms"]:
            assert a["start_s"] >= 49.9, name  # nothing before the 50 s onset
            assert cand in a["candidates"].split(";"), name


def test_help_examples_run(tmp_path):
    """Every example in ``bgfdi simulate --help`` runs (shortened to 4 s, output into tmp_path)."""
    import shlex

    r = CliRunner().invoke(main, ["simulate", "--help"])
    assert r.exit_code == 0
    examples = [ln.strip() for ln in r.output.splitlines() if ln.strip().startswith("bgfdi simulate ")]
    assert len(examples) >= 4
    for k, ex in enumerate(examples):
        args = shlex.split(ex)[2:]
        i = args.index("-o")
        args[i + 1] = str(tmp_path / f"{k}_{Path(args[i + 1]).name}")
        args = [str(ROOT / a) if a.startswith("configs/") else a for a in args]
        res = CliRunner().invoke(main, ["-q", "simulate", *args, "--duration", "4"], catch_exceptions=False)
        assert res.exit_code == 0, (ex, res.output)
        assert Path(args[i + 1]).exists()

"""Field drives under test: a vehicle calibrated on the road with a late speed source (its latency
estimated by ``bgfdi identify`` and compensated by ``diagnose``), diagnosed on the field profile —
bends, wet and snow, a climb, regeneration to a standstill and restart, reversing — healthy and
with faults injected in a wet bend and while braking; hard acceleration and braking on snow and
ice against the declared road range."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.config import load_config
from bgfdi_cli.diagnosis import diagnose
from bgfdi_cli.logs import write_log
from bgfdi_cli.params import load_params
from bgfdi_cli.scenario import load_scenario, parse_scenario
from bgfdi_cli.simulation import measure, simulate

ROOT = Path(__file__).resolve().parents[1]
CFG = load_config()
REF = load_params(None, CFG)
RATE = 200.0
LATENCY = 0.02  # s
SOURCE = {"latency_s": LATENCY, "rate_hz": 25.0}
FIELD_LATE = ROOT / "configs" / "drives" / "field-late.toml"


def _with_range(*names: str):
    return dataclasses.replace(CFG, uncertainty=dataclasses.replace(CFG.uncertainty, road=names))


def _drive(doc_or_scenario, duration: float, profile: str = "field", seed: int = 4):
    sc = (doc_or_scenario if not isinstance(doc_or_scenario, dict)
          else parse_scenario(doc_or_scenario, "<test>"))
    sim = simulate(REF, "road", duration=duration, rate=RATE, seed=seed, scenario=sc, profile=profile)
    return sim, measure(sim, CFG.sensors, seed, scenario=sc)


def _alarms(d) -> list[tuple[str, float]]:
    return sorted((f"{a.residual}_{a.wheel}", a.start_s) for a in d.alarms)


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """The reference vehicle, its speed source 20 ms late at 25 Hz, identified through the CLI from
    the shipped lift run and an 80 s road calibration of its own."""
    d = tmp_path_factory.mktemp("late")
    _, road = _drive({"name": "cal", "speed_source": SOURCE}, 80.0, "calibration", seed=2)
    write_log(road, d / "road.csv.gz")
    r = CliRunner().invoke(main, ["identify", str(ROOT / "sample_logs" / "lift_calibration.csv.gz"),
                                  "--road", str(d / "road.csv.gz"), "-o", str(d / "params.toml")],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return d / "params.toml", load_params(d / "params.toml", CFG)


def test_identify_recovers_the_speed_latency_and_records_it(calibrated):
    path, ps = calibrated
    assert ps.speed_latency == pytest.approx(LATENCY, abs=0.003)
    assert "[speed_source]\nlatency_s = " in path.read_text(encoding="utf-8")


def test_healthy_field_drive_with_a_late_speed_gives_no_alarm(calibrated):
    _, ps = calibrated
    sim, log = _drive(load_scenario(FIELD_LATE), 19.0)
    # the drive is what it claims: bends, regeneration to a standstill, reversing, wet and snow
    assert sim.yaw_rate.max() > 0.24 and sim.yaw_rate.min() < -0.19
    stop = (sim.time > 11.5) & (sim.time < 13.2)
    assert np.abs(sim.speed[stop]).min() < 0.01 and sim.speed.min() < -1.4  # a standstill, then reverse
    braking = (sim.time > 9.5) & (sim.time < 11.3)
    assert (sim.current[braking] < -5.0).all()  # regeneration: the motors feed the battery
    seen = set(np.unique(sim.road_segment).tolist())
    assert seen == {-1, 0, 1, 2}  # dry, wet, the climb, snow
    d = diagnose(log, ps, None, CFG)
    assert d.verdict == "healthy", _alarms(d)
    # the latency matters: the same drive diagnosed without it known alarms on r3 while braking
    blind = diagnose(log, dataclasses.replace(ps, speed_latency=None), None, CFG)
    assert {name[:2] for name, _ in _alarms(blind)} == {"r3"}


def test_faults_in_a_wet_bend_and_while_braking_are_detected(calibrated):
    _, ps = calibrated
    faults = [
        {"target": "R", "wheel": "fr", "profile": "ramp", "start": 3.5, "rate": 0.0125, "max": 0.25},
        {"target": "rho", "wheel": "rl", "profile": "step", "start": 5.0, "value": -0.02},  # wet bend
        {"target": "current", "wheel": "fl", "kind": "bias", "start": 10.0, "value": 3.0},  # braking
    ]
    sc = dataclasses.replace(load_scenario(FIELD_LATE), faults=parse_scenario({"fault": faults}).faults)
    _, log = _drive(sc, 12.0)
    d = diagnose(log, ps, None, CFG)
    first: dict[str, float] = {}
    for name, t in _alarms(d):
        first.setdefault(name, t)
    assert 5.0 <= first["r3_rl"] <= 5.25
    assert 3.5 < first["r1_fr"] <= 8.5
    assert 10.0 <= first["r1_fl"] <= 10.2
    assert not [n for n in first if n.endswith("_rr")]  # the healthy wheel stays quiet


def _hard_profile(path: Path, accel: float, v: float = 3.0) -> float:
    """0 → v → 0 → v at ±accel [m/s²] with short holds; returns the duration [s]."""
    ta = v / accel
    pts = [(0, 0), (1, 0), (1 + ta, v), (3 + ta, v), (3 + 2 * ta, 0), (5 + 2 * ta, 0), (5 + 3 * ta, v), (7 + 3 * ta, v)]
    path.write_text("time,speed\n" + "".join(f"{t},{s}\n" for t, s in pts), encoding="utf-8")
    return 7.0 + 3.0 * ta


@pytest.mark.parametrize("surface, accel, road_range, healthy", [
    ("snow", 1.5, ("dry", "snow"), True),  # the default range: slips past snow's peak, no alarm
    ("snow", 1.5, ("dry",), False),  # a road declared dry: the same drive false-alarms
    ("ice", 0.45, ("dry", "ice"), True),  # near ice's limit of 0.05 g
    ("ice", 1.5, ("dry", "ice"), True),  # wheel spin and lock on ice
    ("ice", 0.45, ("dry", "snow"), False),  # ice is outside the default range
])
def test_hard_acceleration_and_braking_against_the_declared_road_range(tmp_path, surface, accel, road_range,
                                                                        healthy):
    duration = _hard_profile(tmp_path / "hard.csv", accel)
    sc = parse_scenario({"name": "hard", "road": [{"from_s": 0.0, "surface": surface}]}, "<test>")
    sim, log = _drive(sc, duration, str(tmp_path / "hard.csv"), seed=3)
    ro = REF.rho()[0] * sim.wheel_speed[:, 0]
    lam = (ro - sim.speed) / np.maximum(np.maximum(np.abs(ro), np.abs(sim.speed)), CFG.tire.v_eps)
    assert np.abs(lam).max() > 0.05  # at or past the friction peak (snow 0.06)
    d = diagnose(log, REF, None, _with_range(*road_range))
    assert (d.verdict == "healthy") == healthy, _alarms(d)


def test_simulate_writes_a_field_drive_and_its_road(tmp_path):
    out = tmp_path / "field.csv.gz"
    cp = subprocess.run([sys.executable, "-m", "bgfdi_cli", "simulate", "--profile", "field", "-s",
                         str(ROOT / "configs" / "drives" / "field.toml"), "--duration", "8", "--rate", "200",
                         "-o", str(out)], capture_output=True, text=True, timeout=300)
    assert cp.returncode == 0, cp.stderr
    truth = json.loads(out.with_name("field.truth.json").read_text(encoding="utf-8"))
    assert truth["simulation"]["speed_latency_s"] == 0.0 and truth["simulation"]["speed_rate_hz"] == 25.0
    assert truth["road"][0]["surface"] == "wet" and truth["road"][0]["active"] == [[3.0, 6.5]]
    assert truth["road"][2]["active"] == []  # snow from 16.5 s lies beyond the 8 s drive
    # the ground truth reads back as written
    from bgfdi_cli.truth import read_ground_truth
    assert read_ground_truth(out).to_json() == truth


def test_field_conditions_are_refused_where_they_cannot_act(tmp_path):
    r = CliRunner().invoke(main, ["simulate", "--drive", "lift", "-s", str(FIELD_LATE), "-o",
                                  str(tmp_path / "l.csv.gz")])
    assert r.exit_code == 2 and "need a road drive" in r.output
    r = CliRunner().invoke(main, ["inject", str(ROOT / "sample_logs" / "normal.csv.gz"), "-s", str(FIELD_LATE),
                                  "-o", str(tmp_path / "i.csv.gz")])
    assert r.exit_code == 2 and "inject replays a logged one" in r.output
    assert not list(tmp_path.iterdir())

"""The co-simulation on field drives: the healthy replay follows the logged drive (a climb, a
stop, a snow segment, bends), and a fault injected into a simulated field drive is diagnosed as the
same fault simulated in the plant (docs/design.md §6.1)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bgfdi_cli.config import load_config
from bgfdi_cli.diagnosis import diagnose
from bgfdi_cli.injection import drive_targets, inject_log, plant_effect
from bgfdi_cli.logs import read_log, write_log
from bgfdi_cli.params import load_params
from bgfdi_cli.scenario import load_scenario, parse_scenario
from bgfdi_cli.simulation import initial_state_from_log, measure, replay, simulate

ROOT = Path(__file__).resolve().parents[1]
CFG = load_config()
REF = load_params(None, CFG)
RATE = 200.0
#: the field drive of configs/drives/field.toml: wet bend 3-6.5 s, 5 % climb from 15 m to 27 m of
#: travel (7.3-14.2 s: the braking to a standstill and the reversing happen on it), snow from 16.5 s
FIELD = load_scenario(ROOT / "configs" / "drives" / "field.toml")
PUNCTURE = {"target": "rho", "wheel": "rl", "start": 9.0, "value": -0.02}  # braking from 4 m/s at 9.0 s


def _drive(faults: list[dict], duration: float, seed: int = 5):
    sc = dataclasses.replace(FIELD, faults=parse_scenario({"fault": faults}).faults)
    sim = simulate(REF, "road", duration=duration, rate=RATE, seed=seed, scenario=sc, profile="field")
    return sim, measure(sim, CFG.sensors, seed, scenario=sc)


@pytest.fixture(scope="module")
def healthy_drive():
    return _drive([], 19.0)


def test_healthy_replay_follows_a_field_drive_with_a_climb_a_stop_and_snow(healthy_drive):
    sim, log = healthy_drive
    eff = plant_effect(log, REF, parse_scenario({"name": "none"}), always_replay=True)
    h = eff.healthy
    # the replayed vehicle is the logged one (the speed source's 3 mm/s noise at 25 Hz, interpolated)
    assert np.abs(h.speed - sim.speed).max() < 0.02
    assert np.abs(h.yaw_rate - sim.yaw_rate).max() < 0.015
    stop = (sim.time > 11.9) & (sim.time < 13.1)  # the stop after braking, on the climb (rolling back)
    assert np.abs(h.speed[stop] - sim.speed[stop]).max() < 0.02
    # the wheels follow too (same voltages, same vehicle) until the snow: the dry model's tire
    # cannot spin the wheels as the plant's do at the restart on snow (16.7-18.5 s, at 24 V)
    ground = REF.rho()[None, :] * (h.wheel_speed - sim.wheel_speed)
    before_snow = sim.time < 16.5
    assert np.abs(ground[before_snow]).max() < 0.06
    assert np.abs(ground[~before_snow]).max() > 1.0
    # the body force is the road load the replay did not know: on the climb −m·g·sin α (±10 %)
    on_climb = (sim.road_segment == 1) & (np.abs(sim.speed) < 1.6)
    fb = np.median(h.body_force[on_climb, 0])
    m_g_sin = REF.vehicle.mass * REF.vehicle.g * np.sin(np.arctan(0.05))
    assert abs(fb + m_g_sin) < 0.1 * m_g_sin, fb
    # given the road segments it is not needed there
    with_road = plant_effect(log, REF, dataclasses.replace(FIELD, speed_source=None), always_replay=True)
    assert abs(np.median(with_road.healthy.body_force[on_climb, 0])) < 0.1 * m_g_sin
    assert np.abs(with_road.healthy.speed - sim.speed).max() < 0.02
    # and on the scenario's snow the replay's wheels spin as the plant's
    assert np.abs(REF.rho()[None, :] * (with_road.healthy.wheel_speed - sim.wheel_speed)).max() < 0.06
    # the open-loop replay (no track) drifts far from the drive: the bound above can fail
    open_loop = replay(REF, log.time, log.voltage, initial_state_from_log(log, REF), lift=False)
    assert np.abs(open_loop.speed - sim.speed).max() > 0.3


def _first(d, name: str):
    return next(a for a in sorted(d.alarms, key=lambda a: a.start_s) if f"{a.residual}_{a.wheel}" == name)


def test_puncture_injected_while_braking_matches_the_puncture_in_the_plant(healthy_drive):
    """A 2 cm puncture from 9.0 s (braking to a standstill on the climb): injected into the healthy
    drive, and simulated in the plant on the same drive (same seed)."""
    _, log = healthy_drive
    _, plant_log = _drive([PUNCTURE], 19.0)
    injected, eff = inject_log(log, REF, parse_scenario({"name": "p", "fault": [PUNCTURE]}))
    # the injected drive is the plant's within what the plant's speed controller adds: it holds its
    # speed within 0.01 m/s of the healthy drive, the co-simulation keeps the logged voltages and
    # the puncture slows its vehicle by up to 0.05 m/s (the open-loop replay was 0.9 m/s off the drive)
    assert np.abs(injected.vehicle["speed"] - plant_log.vehicle["speed"]).max() < 0.06
    for d in (diagnose(plant_log, REF, None, CFG), diagnose(injected, REF, None, CFG)):
        a = _first(d, "r3_rl")
        assert 9.0 <= a.start_s <= 9.3
        assert a.candidates[0] == "rho_rl" and d.most_likely == ("rho_rl",)
        assert a.magnitude == pytest.approx(-0.02, rel=0.05)
        assert not [x for x in d.alarms if x.wheel != "rl"]
    plant_a, inj_a = _first(diagnose(plant_log, REF, None, CFG), "r3_rl"), _first(diagnose(injected, REF, None, CFG), "r3_rl")
    assert abs(plant_a.start_s - inj_a.start_s) <= 0.05
    assert inj_a.magnitude == pytest.approx(plant_a.magnitude, rel=0.03)


def test_inject_cli_drives_both_replays_on_the_scenario_road(tmp_path, healthy_drive):
    """``bgfdi inject`` with ``[[road]]`` in the scenario (a real subprocess): the segments act in
    both replays and the ground truth says when each was in force; a [speed_source] is refused."""
    sim, log = healthy_drive
    src = tmp_path / "field.csv.gz"
    write_log(log, src)
    doc = (ROOT / "configs" / "drives" / "field.toml").read_text(encoding="utf-8").split("[speed_source]")[0]
    sc = tmp_path / "puncture.toml"
    sc.write_text(doc + '\n[[fault]]\ntarget = "rho"\nwheel = "rl"\nstart = 9.0\nvalue = -0.02\n', encoding="utf-8")
    out = tmp_path / "faulty.csv.gz"
    cp = subprocess.run([sys.executable, "-m", "bgfdi_cli", "inject", str(src), "-s", str(sc), "-o", str(out), "-q"],
                        capture_output=True, text=True, timeout=300)
    assert cp.returncode == 0, cp.stderr
    # the faulty replay runs from the start here (the climb is by distance): still nothing changes
    # before the onset, and the puncture moves the wheel's encoder after it
    a, b = read_log(src), read_log(out)
    pre = a.time < 9.0
    np.testing.assert_array_equal(a.wheel_angle[pre], b.wheel_angle[pre])
    np.testing.assert_array_equal(a.vehicle["speed"][pre], b.vehicle["speed"][pre])
    assert np.abs(b.wheel_angle[~pre, 2] - a.wheel_angle[~pre, 2]).max() > 0.1
    truth = json.loads(out.with_name("faulty.truth.json").read_text(encoding="utf-8"))
    assert [r["surface"] for r in truth["road"]] == ["wet", "dry", "snow"]
    assert truth["road"][0]["active"] == [[3.0, 6.5]] and truth["road"][2]["active"][0][0] == 16.5
    # 15-27 m of travel, on the replay's odometer: where the plant's was (within 2 samples)
    climb = np.array(truth["road"][1]["active"])
    plant_climb = sim.time[sim.road_segment == 1][[0, -1]] + [0.0, 1.0 / RATE]
    assert climb.shape == (1, 2) and np.abs(climb[0] - plant_climb).max() <= 2.0 / RATE
    late = tmp_path / "late.toml"
    late.write_text(sc.read_text(encoding="utf-8") + "\n[speed_source]\nlatency_s = 0.02\n", encoding="utf-8")
    cp = subprocess.run([sys.executable, "-m", "bgfdi_cli", "inject", str(src), "-s", str(late), "-o",
                         str(tmp_path / "late.csv.gz")], capture_output=True, text=True, timeout=300)
    assert cp.returncode == 2 and "[speed_source]" in cp.stderr and "Traceback" not in cp.stderr
    assert not (tmp_path / "late.csv.gz").exists()


def test_drive_targets_bridge_speed_dropouts_and_follow_no_missing_yaw_rate(healthy_drive):
    """Missing speed samples are bridged (the replay still follows); a log without a yaw rate
    has its yaw replayed from the model alone (no yaw moment)."""
    sim, log = healthy_drive
    gap = (log.time >= 9.5) & (log.time < 10.0)  # braking: a straight line over the gap
    speed = log.vehicle["speed"].copy()
    speed[gap] = np.nan
    holed = dataclasses.replace(log, vehicle={**log.vehicle, "speed": speed})
    target = drive_targets(holed, REF)
    assert np.isfinite(target).all()
    np.testing.assert_array_equal(target[~gap], np.column_stack([speed, log.vehicle["yaw_rate"]])[~gap])
    eff = plant_effect(holed, REF, parse_scenario({"name": "none"}), always_replay=True)
    assert np.abs(eff.healthy.speed - target[:, 0]).max() < 0.02  # it follows the bridge
    no_yaw = dataclasses.replace(log, vehicle={k: v for k, v in log.vehicle.items() if k != "yaw_rate"})
    target = drive_targets(no_yaw, REF)
    assert np.isnan(target[:, 1]).all() and np.isfinite(target[:, 0]).all()
    h = plant_effect(no_yaw, REF, parse_scenario({"name": "none"}), always_replay=True).healthy
    assert not h.body_force[:, 1].any() and np.abs(h.speed - sim.speed).max() < 0.02
    # no speed at all: the lift, open loop, no body force
    lift = dataclasses.replace(log, vehicle={})
    assert drive_targets(lift, REF) is None
    assert plant_effect(lift, REF, parse_scenario({"name": "none"}), always_replay=True).healthy.body_force is None

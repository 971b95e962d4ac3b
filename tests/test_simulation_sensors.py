"""Sensors, drives and the replay helpers of the simulator."""

from __future__ import annotations

import numpy as np
import pytest

from bgfdi_cli.config import load_config
from bgfdi_cli.errors import ConfigError
from bgfdi_cli.params import load_params
from bgfdi_cli.scenario import parse_scenario
from bgfdi_cli.simulation import (
    initial_state_from_log,
    lift_excitation,
    measure,
    quantize_angle,
    replay,
    simulate,
    speed_reference,
    vehicle_sample_index,
)


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.fixture(scope="module")
def params(cfg):
    return load_params(None, cfg)


@pytest.fixture(scope="module")
def road(params):
    return simulate(params, "road", duration=12.0, rate=500.0, profile="urban")


def test_quantize_angle_exact_cases():
    q = 2 * np.pi / 16
    th = np.array([0.0, 0.5 * q, q, 1.999 * q, -1e-12, -q, 5.5 * q])
    np.testing.assert_array_equal(quantize_angle(th, 16) / q, [0, 0, 1, 1, -1, -1, 5])


def test_vehicle_sample_index_matches_decimation():
    np.testing.assert_array_equal(vehicle_sample_index(101, 1000.0, 50.0), np.arange(0, 101, 20))
    np.testing.assert_array_equal(vehicle_sample_index(11, 200.0, 50.0), [0, 4, 8])


def test_measure_noise_levels_and_vehicle_rate(road, cfg):
    s = cfg.sensors
    log = measure(road, s, seed=21)
    dv = log.voltage - road.voltage
    di = log.current - road.current
    assert np.std(dv) == pytest.approx(s.voltage_sigma, rel=0.05)
    assert np.std(di) == pytest.approx(s.current_sigma, rel=0.05)
    assert abs(np.mean(di)) < 0.005
    qm = 2 * np.pi / s.motor_counts_per_rev
    err = road.motor_angle - log.motor_angle
    assert np.all((err >= 0) & (err < qm))
    # speed: noisy 50 Hz samples at every 10th sample (500 Hz), linear in between
    idx = vehicle_sample_index(road.n, 500.0, s.speed_rate)
    np.testing.assert_array_equal(idx, np.arange(0, road.n, 10))
    e = log.speed[idx] - road.speed[idx]
    assert np.std(e) == pytest.approx(s.speed_sigma, rel=0.2)
    mid = idx[:-1] + 5
    np.testing.assert_allclose(log.speed[mid], 0.5 * (log.speed[idx[:-1]] + log.speed[idx[1:]]), atol=1e-12)
    np.testing.assert_array_equal(log.vehicle["x"], road.x)
    assert set(log.vehicle) == {"speed", "yaw_rate", "x", "y", "heading"}


def test_sensor_faults_apply_after_noise(road, cfg):
    sc = parse_scenario({"name": "b", "fault": [
        {"target": "current", "wheel": "fr", "kind": "bias", "start": 6.0, "value": 2.0}]})
    clean = measure(road, cfg.sensors, seed=4)
    faulty = measure(road, cfg.sensors, seed=4, scenario=sc)
    d = faulty.current - clean.current
    on = road.time >= 6.0
    np.testing.assert_allclose(d[on, 1], 2.0, atol=1e-12)
    assert np.all(d[~on] == 0) and np.all(d[:, [0, 2, 3]] == 0)


def test_speed_profiles(tmp_path):
    t = np.array([0.0, 2.0, 6.0, 10.0, 50.0])
    np.testing.assert_allclose(speed_reference("cruise", t), [0, 0, 2, 4, 4])
    v = speed_reference("calibration", np.linspace(0, 120, 1201))
    assert v.max() == 5.0 and v[200:].min() >= 1.0
    u = speed_reference("urban", np.linspace(0, 100, 1001))
    assert u.max() == 3.0 and np.sum(u == 0.0) > 100  # stops
    p = tmp_path / "p.csv"
    p.write_text("time,speed\n0,1\n10,3\n", encoding="utf-8")
    np.testing.assert_allclose(speed_reference(str(p), np.array([5.0, 20.0])), [2.0, 3.0])
    with pytest.raises(ConfigError, match="unknown speed profile"):
        speed_reference("highway", t)
    p.write_text("time,speed\n0,1\n10,9\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="max_speed"):
        speed_reference(str(p), t, max_speed=5.0)
    p.write_text("t,v\n0,1\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="header"):
        speed_reference(str(p), t)


def test_lift_excitation_within_supply_and_seeded():
    t = np.arange(0, 5001) / 500.0
    a = lift_excitation(t, 1, supply_voltage=24.0)
    assert a.shape == (t.size, 4) and np.abs(a).max() <= 0.95 * 24.0
    assert np.array_equal(a, lift_excitation(t, 1, supply_voltage=24.0))
    assert not np.array_equal(a, lift_excitation(t, 2, supply_voltage=24.0))


def test_replay_from_a_measured_log_follows_the_run(road, params, cfg):
    """Replaying the logged (noisy) voltages from the log's initial state reproduces the run
    closely; this is what fault injection builds on."""
    log = measure(road, cfg.sensors, seed=8)
    x0 = initial_state_from_log(log, params)
    assert x0[20] == log.speed[0] and x0[0] == log.current[0, 0]
    rp = replay(params, log.time, log.voltage, x0, lift=False)
    assert np.max(np.abs(rp.current - road.current)) < 0.5
    assert np.max(np.abs(rp.speed - road.speed)) < 0.05
    again = replay(params, log.time, log.voltage, x0, lift=False)
    assert np.array_equal(rp.current, again.current) and np.array_equal(rp.y, again.y)


def test_initial_state_from_moving_log(params, cfg):
    sim = simulate(params, "road", duration=14.0, rate=500.0, profile="cruise")
    k = int(12.0 * 500)
    # a log that starts mid-run: slice the simulation and measure it
    from dataclasses import replace

    cut = replace(sim, **{f: getattr(sim, f)[k:] for f in (
        "time", "voltage", "current", "motor_angle", "wheel_angle", "motor_speed", "wheel_speed", "Fx",
        "speed", "yaw_rate", "x", "y", "heading")})
    cut = replace(cut, time=cut.time - cut.time[0])
    log = measure(cut, cfg.sensors, seed=1)
    x0 = initial_state_from_log(log, params)
    np.testing.assert_allclose(x0[2:20:5], sim.motor_speed[k], rtol=2e-3)
    np.testing.assert_allclose(x0[4:20:5], sim.wheel_speed[k], rtol=2e-3)
    assert x0[20] == pytest.approx(sim.speed[k], abs=0.02)


def test_initial_state_does_not_depend_on_the_memory_layout(params, cfg):
    # read_log returns column-major wheel arrays, other producers row-major: the replay's initial
    # state (slopes of the first samples) must be the same to the bit either way
    from dataclasses import replace

    sim = simulate(params, "road", duration=9.0, rate=500.0, profile="cruise")
    k = 8 * 500  # moving at the first sample
    cut = replace(sim, **{f: getattr(sim, f)[k:] for f in (
        "time", "voltage", "current", "motor_angle", "wheel_angle", "motor_speed", "wheel_speed", "Fx",
        "speed", "yaw_rate", "x", "y", "heading")})
    log = measure(replace(cut, time=cut.time - cut.time[0]), cfg.sensors, seed=2)
    stems = ("voltage", "current", "motor_angle", "wheel_angle")
    c_log = replace(log, **{s: np.ascontiguousarray(getattr(log, s)) for s in stems})
    f_log = replace(log, **{s: np.asfortranarray(getattr(log, s)) for s in stems})
    assert c_log.motor_angle.flags.c_contiguous and not f_log.motor_angle.flags.c_contiguous
    x_c = initial_state_from_log(c_log, params)
    x_f = initial_state_from_log(f_log, params)
    assert np.array_equal(x_c, x_f)
    assert np.all(np.abs(x_c[2:20:5]) > 1.0)  # really moving: the slopes are not trivial zeros

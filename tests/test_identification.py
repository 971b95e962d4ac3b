"""Identification: filters, estimators, observers, bounds and the must-show accuracy.

Oracle: :mod:`_support.synthetic_lift`, the exact zero-order-hold response of the linear lift
model (docs/design.md §5), sampled, quantized (16384 / 65536 counts/rev) and with the configured
current and voltage noise — independent of the identification code and of the simulator. Also
checked on the simulator's lift runs (:mod:`bgfdi_cli.simulation`). The kernels against a plain
evaluation of the model: ``test_identification_model.py``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _support.synthetic_lift import lift_run

from bgfdi_cli import WHEELS
from bgfdi_cli.config import CHAIN_KEYS, load_config
from bgfdi_cli.errors import IdentificationError
from bgfdi_cli.identification import (
    IdentifySettings,
    gaussian_kernels,
    gradient_batch,
    gradient_gain,
    gradient_step,
    identify,
    least_squares,
    rls_batch,
    rls_step,
    smooth_derivatives,
    sto1_batch,
    sto1_step,
    sto2_batch,
    sto2_step,
    sto_gains,
)

CFG = load_config()
#: must-show tolerances with least squares (relative)
TOL = {"L": 0.02, "R": 0.02, "ke": 0.02, "Je": 0.05, "K": 0.05, "Js": 0.05, "fe": 0.20, "fs": 0.20}


def perturbed(seed: int) -> dict:
    """Each wheel's chain off the reference by a random ±10 % per parameter (seeded)."""
    rng = np.random.default_rng(1000 + seed)
    return {w: CFG.chain.from_array(CFG.chain.as_array() * (1 + rng.uniform(-0.1, 0.1, 8)))
            for w in WHEELS}


def rel_errors(res, true) -> dict[str, np.ndarray]:
    """Relative error of each parameter, per wheel: key → shape (4,)."""
    return {k: np.array([getattr(res.wheels[w].params, k) / getattr(true[w], k) - 1 for w in WHEELS])
            for k in CHAIN_KEYS}


# ----------------------------------------------------------------------------------------------
# filters


def test_kernels_have_exact_moments():
    for s in (0.7, 2.5, 5.0):
        w0, w1, w2 = gaussian_kernels(s)
        n = np.arange(w0.size) - w0.size // 2
        assert np.isclose(w0.sum(), 1.0, atol=1e-14)
        assert abs(w1.sum()) < 1e-14 and np.isclose((n * w1).sum(), 1.0, atol=1e-13)
        assert abs(w2.sum()) < 1e-12 and abs((n * w2).sum()) < 1e-12
        assert np.isclose((n * n * w2).sum(), 2.0, atol=1e-12)


def test_derivatives_exact_on_quadratic_with_large_offset():
    # an unwrapped encoder angle of 1e5 rad: the derivatives must not see the offset
    dt = 1e-3
    t = np.arange(3000) * dt
    x = 1e5 + 30.0 * t + 50.0 * t**2
    f0, f1, f2 = smooth_derivatives(x, dt, 5e-3)
    sl = slice(100, -100)
    assert np.allclose(f1[sl], 30.0 + 100.0 * t[sl], rtol=0, atol=1e-6)
    assert np.allclose(f2[sl], 100.0, rtol=0, atol=1e-4)


def test_derivatives_consistent_on_sine():
    # the three outputs are the smoothed sine and its exact derivatives: same gain, zero phase
    dt, s, f = 1e-3, 5e-3, 7.0
    t = np.arange(4000) * dt
    w = 2 * np.pi * f
    f0, f1, f2 = smooth_derivatives(np.sin(w * t), dt, s)
    sl = slice(100, -100)
    G = np.linalg.lstsq(np.sin(w * t[sl])[:, None], f0[sl], rcond=None)[0][0]
    assert abs(G / np.exp(-((w * s) ** 2) / 2) - 1) < 1e-4  # the Gaussian's gain at f
    assert np.allclose(f0[sl], G * np.sin(w * t[sl]), atol=1e-6)
    assert np.allclose(f1[sl], G * w * np.cos(w * t[sl]), atol=1e-4 * w)
    assert np.allclose(f2[sl], -G * w * w * np.sin(w * t[sl]), atol=1e-4 * w * w)


# ----------------------------------------------------------------------------------------------
# estimators: step kernels vs batch drivers vs least squares


@pytest.fixture(scope="module")
def regression():
    rng = np.random.default_rng(7)
    n, p = 3000, 4
    psi = rng.normal(size=(n, p)) * np.array([1.0, 10.0, 0.1, 1.0])
    theta = np.array([1.5, -0.2, 30.0, 0.7])
    y = psi @ theta + rng.normal(0, 0.01, n)
    return psi, y, theta


def test_rls_lambda_one_equals_least_squares(regression):
    psi, y, _ = regression
    ls = least_squares(psi, y)
    traj, _ = rls_batch(psi, y, np.zeros(4), np.eye(4) * 1e8, 1.0)
    assert np.allclose(traj[-1], ls.theta, rtol=1e-6, atol=0)


def test_rls_step_equals_batch(regression):
    psi, y, _ = regression
    th, P = np.zeros(4), np.eye(4) * 1e3
    for k in range(200):
        th, P = rls_step(th, P, psi[k], y[k], 0.999)
    traj, Pb = rls_batch(psi[:200], y[:200], np.zeros(4), np.eye(4) * 1e3, 0.999)
    assert np.array_equal(traj[-1], th) and np.array_equal(Pb, P)


def test_gradient_step_equals_batch_and_converges(regression):
    psi, y, theta = regression
    Lam = gradient_gain(psi, 100.0)
    th = np.zeros(4)
    for k in range(300):
        th = gradient_step(th, psi[k], y[k], 1e-3, Lam)
    assert np.array_equal(gradient_batch(psi[:300], y[:300], np.zeros(4), 1e-3, Lam, 1)[-1], th)
    # Te = 0.01: time constant ≈ p/Te = 400 samples; 3000 samples ≈ 7.5 time constants
    est = gradient_batch(psi, y, np.zeros(4), 1e-2, Lam, 1)[-1]
    assert np.allclose(est, theta, rtol=2e-3)


def test_least_squares_exact_and_standard_errors(regression):
    psi, y, theta = regression
    fit = least_squares(psi, y)
    assert np.all(np.abs(fit.theta - theta) < 5 * fit.se)
    exact = least_squares(psi, psi @ theta)
    assert np.allclose(exact.theta, theta, rtol=1e-12)


# ----------------------------------------------------------------------------------------------
# super-twisting observers on exact systems with a known unknown input


def test_sto2_recovers_unknown_input_and_step_equals_batch():
    dt, n = 1e-3, 6000
    t = np.arange(n) * dt
    d = 0.5 * np.sin(2 * np.pi * 0.5 * t) + 0.2  # unknown input, acceleration units
    c = -2.0
    a = 3.0 * np.cos(2 * np.pi * 1.3 * t)  # known input
    # exact trajectory of x'' = a + c·x' + d, integrated finely (trapezoid on a 10× grid)
    tf = np.arange(10 * n) * (dt / 10)
    af = np.interp(tf, t, a + d)
    v = np.zeros(tf.size)
    x = np.zeros(tf.size)
    h = dt / 10
    for k in range(tf.size - 1):  # oracle integration, test only
        v[k + 1] = (v[k] * (1 + 0.5 * h * c) + 0.5 * h * (af[k] + af[k + 1])) / (1 - 0.5 * h * c)
        x[k + 1] = x[k] + 0.5 * h * (v[k] + v[k + 1])
    x1 = x[::10]
    lam, alpha = sto_gains(2.0)
    st = sto2_batch(x1, a, c, lam, alpha, dt, 0.02, 8, np.zeros(3))
    est = st[:, 2]
    sl = slice(1000, None)
    lag = 0.02  # first-order low-pass lag of a slow signal
    d_lag = 0.5 * np.sin(2 * np.pi * 0.5 * (t - lag)) + 0.2
    assert np.max(np.abs(est[sl] - d_lag[sl])) < 0.06  # 12 % of the amplitude 0.5
    s = np.zeros(3)
    for k in range(50):
        s = sto2_step(s, x1[max(k - 1, 0)], x1[k], a[k], c, lam, alpha, dt, dt / 0.02, 8)
    assert np.array_equal(s, sto2_batch(x1[:50], a[:50], c, lam, alpha, dt, 0.02, 8, np.zeros(3))[-1])


def test_sto1_recovers_unknown_input():
    dt, n = 1e-3, 5000
    t = np.arange(n) * dt
    d = 0.3 + 0.1 * np.sin(2 * np.pi * 0.3 * t)
    c, a = -4.0, 2.0 * np.sin(2 * np.pi * 2.0 * t)
    # exact: x' = a + c·x + d on a fine grid
    h = dt / 10
    tf = np.arange(10 * n) * h
    g = np.interp(tf, t, a + d)
    x = np.zeros(tf.size)
    for k in range(tf.size - 1):  # oracle integration, test only
        x[k + 1] = (x[k] * (1 + 0.5 * h * c) + 0.5 * h * (g[k] + g[k + 1])) / (1 - 0.5 * h * c)
    lam, alpha = sto_gains(1.0)
    st = sto1_batch(x[::10], a, c, lam, alpha, dt, 0.02, 8, np.zeros(3))
    d_lag = 0.3 + 0.1 * np.sin(2 * np.pi * 0.3 * (t - 0.02))
    assert np.max(np.abs(st[1000:, 2] - d_lag[1000:])) < 0.01
    s = np.zeros(3)
    for k in range(30):
        s = sto1_step(s, x[10 * max(k - 1, 0)], x[10 * k], a[k], c, lam, alpha, dt, dt / 0.02, 8)
    assert np.array_equal(s, st[29])


# ----------------------------------------------------------------------------------------------
# must show: accuracy


def test_noise_free_least_squares_recovers_parameters_to_half_percent():
    true = perturbed(0)
    log = lift_run(CFG, true, duration=20.0, seed=11, noise=False, quantize=False)
    res = identify([log], CFG, IdentifySettings(method="ls"))
    err = rel_errors(res, true)
    worst = max(float(np.max(np.abs(e))) for e in err.values())
    assert worst < 0.005, err


@pytest.fixture(scope="module")
def noisy_runs():
    """Three seeds, each wheel off the reference by up to ±10 %; two 20 s runs per seed."""
    out = []
    for seed in (1, 2, 3):
        true = perturbed(seed)
        logs = [lift_run(CFG, true, duration=20.0, seed=10 * seed + k, path=f"lift{seed}{k}.csv")
                for k in range(2)]
        out.append((true, logs))
    return out


@pytest.mark.parametrize("method,factor", [("ls", 1.0), ("rls", 2.0), ("gradient", 2.0)])
def test_noisy_quantized_runs_within_tolerance(noisy_runs, method, factor):
    for true, logs in noisy_runs:
        res = identify(logs, CFG, IdentifySettings(method=method))
        err = rel_errors(res, true)
        for k in CHAIN_KEYS:
            assert np.all(np.abs(err[k]) < factor * TOL[k]), (method, k, err[k])


def test_zoh_voltage_logs_also_identified():
    # a log that pairs the held voltage command with the state at the sample instant
    true = perturbed(4)
    log = lift_run(CFG, true, duration=20.0, seed=5, input_hold="zoh")
    err = rel_errors(identify([log], CFG), true)
    for k in CHAIN_KEYS:
        assert np.all(np.abs(err[k]) < TOL[k]), (k, err[k])


def test_simulator_lift_run_identified():
    from bgfdi_cli.params import ParameterSet
    from bgfdi_cli.simulation import measure, simulate

    true = perturbed(5)
    ps = ParameterSet.from_config(CFG)
    for w in WHEELS:
        ps = ps.with_wheel(w, dataclasses.replace(ps.wheels[w], params=true[w]))
    log = measure(simulate(ps, "lift", duration=20.0, rate=1000.0, seed=3), CFG.sensors, seed=3, lift=True)
    err = rel_errors(identify([log], CFG), true)
    for k in CHAIN_KEYS:
        assert np.all(np.abs(err[k]) < TOL[k]), (k, err[k])


# ----------------------------------------------------------------------------------------------
# bounds


def test_structured_bounds_follow_max_minus_mean_rule_and_floor(noisy_runs):
    true, logs = noisy_runs[0]
    res = identify(logs, CFG, IdentifySettings(method="ls", windows=4))
    for w in WHEELS:
        r = res.wheels[w]
        assert r.window_estimates.shape == (8, 8)  # 4 windows × 2 runs, all excited
        for k, key in enumerate(CHAIN_KEYS):
            floor = CFG.uncertainty.floor[key]
            ok = r.window_rel_se[:, k] <= 0.5 * floor  # windows resolving the parameter
            col = r.window_estimates[ok, k]
            nominal = getattr(r.params, key)
            rule = (np.max(np.abs(col - col.mean())) if ok.sum() >= 2
                    else 3 * getattr(r.rel_se, key) * nominal) / nominal
            assert np.isclose(getattr(r.delta, key), max(rule, floor))
            # the true value lies within the bound around the estimate (estimates are this good)
            assert abs(getattr(true[w], key) / nominal - 1) <= getattr(r.delta, key)


def test_structured_bounds_ignore_windows_that_do_not_resolve_a_parameter():
    from bgfdi_cli.identification import structured_bounds

    theta = np.ones(8)
    rel = np.full(8, 0.001)
    floor = np.full(8, 0.01)
    wins = np.ones((4, 8))
    wins[:, 0] = [1.002, 0.998, 1.0, 1.3]  # the last window is noisy for parameter 0 ...
    wrel = np.full((4, 8), 0.001)
    wrel[3, 0] = 0.2  # ... and says so
    d = structured_bounds(theta, rel, wins, wrel, None, floor)
    assert np.isclose(d[0], 0.01)  # max − mean of the three resolving windows (0.002) → floor
    wrel[:, 1] = 0.2  # no window resolves parameter 1: three standard errors of the estimate
    rel[1] = 0.05
    assert np.isclose(structured_bounds(theta, rel, wins, wrel, None, floor)[1], 0.15)
    traj = np.ones((10, 8))
    traj[0, 2] = 1.5  # a recursive trajectory's spread counts too
    assert np.isclose(structured_bounds(theta, rel, wins, wrel, traj, floor)[2], 0.45)


def test_healthy_calibration_data_raise_no_alarm(noisy_runs):
    from bgfdi_cli.diagnosis import diagnose
    from bgfdi_cli.residuals import evaluate

    _, logs = noisy_runs[1]
    res = identify(logs, CFG)
    ps = res.to_parameter_set(CFG, "1970-01-01T00:00:00Z")
    for log in logs:
        assert diagnose(log, ps, None, CFG).alarms == ()
    w = ps.unstructured()
    assert np.all(w[:, :2] > 0) and np.all(np.isfinite(w))
    # w̄ is the largest of the observer, residual-engine and encoder-resolution candidates
    for name in WHEELS:
        r = res.wheels[name]
        assert r.unstructured == tuple(max(a, b, c) for a, b, c in
                                       zip(r.w_observer, r.w_residual, r.w_quantization, strict=True))
        # the encoder floor: K·(qe + N·qs) in ARR2, N times that in ARR3
        q = 2 * np.pi / CFG.sensors.motor_counts_per_rev + 10.0 * 2 * np.pi / CFG.sensors.wheel_counts_per_rev
        assert np.allclose(r.w_quantization, (0.0, r.params.K * q, 10.0 * r.params.K * q))
    # sized for no persistence, the envelope holds on every sample
    res0 = identify(logs, CFG, IdentifySettings(persistence_s=0.0))
    ps0 = res0.to_parameter_set(CFG, "x")
    assert np.all(ps0.unstructured() >= w)
    for log in logs:
        rs = evaluate(log, ps0, CFG)
        assert ((np.abs(rs.r) <= rs.a) | rs.masked | ~np.isfinite(rs.r)).all()


def test_sustained_peak_against_brute_force():
    from bgfdi_cli.identification import sustained_peak

    rng = np.random.default_rng(3)
    for window in (1, 2, 5, 8):
        x = rng.normal(size=(60, 3))
        x[rng.random((60, 3)) < 0.1] = -np.inf
        ref = [max(x[k:k + window, c].min() for k in range(60 - window + 1)) for c in range(3)]
        assert np.array_equal(sustained_peak(x, window), np.array(ref))


def test_road_drive_calibrates_radius_and_speed_uncertainty():
    from bgfdi_cli.diagnosis import diagnose
    from bgfdi_cli.params import ParameterSet
    from bgfdi_cli.simulation import measure, simulate

    rng = np.random.default_rng(9)
    ps = ParameterSet.from_config(CFG)
    rho_true = 0.28 * (1 + rng.uniform(-0.015, 0.015, 4))
    for j, w in enumerate(WHEELS):
        ps = ps.with_wheel(w, dataclasses.replace(ps.wheels[w], rho=float(rho_true[j])))
    lift = measure(simulate(ps, "lift", duration=20.0, rate=1000.0, seed=1), CFG.sensors, seed=1, lift=True)
    road = measure(simulate(ps, "road", duration=40.0, rate=1000.0, seed=2), CFG.sensors, seed=2, lift=False)
    speed = road.speed.copy()
    speed[:2000] = np.nan  # the vehicle topic starts 2 s late
    road = dataclasses.replace(road, vehicle={**road.vehicle, "speed": speed})
    res = identify([lift], CFG, IdentifySettings(), [road])
    assert np.all(np.isfinite(res.to_parameter_set(CFG, "x").unstructured()))
    rho = np.array([res.wheels[w].rho for w in WHEELS])
    assert np.allclose(rho, rho_true, rtol=2e-4)
    assert res.speed_uncertainty >= CFG.sensors.speed_uncertainty
    out = res.to_parameter_set(CFG, "x")
    assert np.allclose(out.rho(), rho)
    assert np.all(out.rho_bound() >= 0.002)
    assert diagnose(road, out, None, CFG).alarms == ()


# ----------------------------------------------------------------------------------------------
# rejection


def test_lift_log_with_speed_is_rejected():
    log = lift_run(CFG, duration=10.0, seed=1, speed=1.5, path="moving.csv")
    with pytest.raises(IdentificationError, match=r"moving\.csv: speed reaches 1\.50 m/s: not a lift run"):
        identify([log], CFG)


def test_loaded_wheel_is_rejected():
    log = lift_run(CFG, duration=10.0, seed=1, load_torque=20.0, path="ground.csv")
    with pytest.raises(IdentificationError, match=r"ground\.csv: wheel fl: .*the wheel is loaded"):
        identify([log], CFG)


def test_poor_excitation_names_parameter_and_wheel():
    log = lift_run(CFG, duration=10.0, seed=1, path="flat.csv")
    # wheel rr: motor not turning (a constant voltage, a blocked or disconnected motor)
    n = log.n
    u = log.voltage.copy()
    rng = np.random.default_rng(0)
    u[:, 3] = 12.0 + rng.normal(0, CFG.sensors.voltage_sigma, n)
    i = log.current.copy()
    i[:, 3] = rng.normal(0, CFG.sensors.current_sigma, n)
    te = log.motor_angle.copy()
    te[:, 3] = 0.0
    ts = log.wheel_angle.copy()
    ts[:, 3] = 0.0
    bad = dataclasses.replace(log, voltage=u, current=i, motor_angle=te, wheel_angle=ts)
    with pytest.raises(IdentificationError, match=r"flat\.csv: wheel rr: .*parameter \w+ is not identifiable"):
        identify([bad], CFG)


def test_one_motor_per_run_calibration():
    # a calibration protocol that excites one motor per run: each run identifies one wheel only
    true = perturbed(6)
    logs = [lift_run(CFG, true, duration=12.0, seed=20 + j, excited=(w,), path=f"only_{w}.csv")
            for j, w in enumerate(WHEELS)]
    res = identify(logs, CFG)
    err = rel_errors(res, true)
    for k in CHAIN_KEYS:
        assert np.all(np.abs(err[k]) < TOL[k]), (k, err[k])
    assert len(res.notes) == 12  # each run left out for the three wheels it does not excite
    assert all("run left out for wheel" in n for n in res.notes)
    assert any(n.startswith("only_fl.csv: wheel fr: parameter") for n in res.notes)
    # with only the fl run, wheel fr cannot be identified: the error names run, wheel, parameter
    with pytest.raises(IdentificationError, match=r"only_fl\.csv: wheel fr: parameter L is not identifiable: "
                       r"the run has no di/dt to identify it from \(is this wheel's motor driven"):
        identify(logs[:1], CFG)


def test_sensor_offsets_and_pretwist_do_not_bias():
    # constant current/voltage sensor offsets and an encoder zero offset (pre-twisted shaft)
    true = perturbed(7)
    log = lift_run(CFG, true, duration=20.0, seed=8)
    off = dataclasses.replace(log, current=log.current + 0.3, voltage=log.voltage - 0.2,
                              motor_angle=log.motor_angle + 0.01)
    err = rel_errors(identify([off], CFG), true)
    for k in CHAIN_KEYS:
        assert np.all(np.abs(err[k]) < TOL[k] / 2), (k, err[k])


def test_gaps_and_nan_runs_are_skipped():
    # a 0.5 s stretch of garbage (NaN current, a jump in the wheel angle) marked invalid, as the
    # loader does for gaps: the estimate is as good as without it
    true = perturbed(8)
    log = lift_run(CFG, true, duration=20.0, seed=9)
    cur, ts, valid = log.current.copy(), log.wheel_angle.copy(), log.valid.copy()
    bad = slice(8000, 8500)
    cur[bad, 1] = np.nan
    ts[bad, :] += 5.0
    valid[bad] = False
    gap = dataclasses.replace(log, current=cur, wheel_angle=ts, valid=valid)
    plain_max = IdentifySettings(persistence_s=0.0)  # w̄ from the plain peak: restarts show
    res = identify([gap], CFG, plain_max)
    err = rel_errors(res, true)
    for k in CHAIN_KEYS:
        assert np.all(np.abs(err[k]) < TOL[k]), (k, err[k])
    w_gap = res.to_parameter_set(CFG, "x").unstructured()
    w_clean = identify([log], CFG, plain_max).to_parameter_set(CFG, "x").unstructured()
    assert np.all(np.isfinite(w_gap))
    assert np.all(w_gap <= 1.2 * w_clean)  # the observers restart after the gap


def test_jittered_time_base_is_resampled():
    # sample instants jitter by up to ±0.2 ms on a 1 ms period (true times logged): treated as
    # uniform, the angles would carry errors of θ̇·δt (tens of counts) and eq3 would not fit
    true = perturbed(9)
    log = lift_run(CFG, true, duration=20.0, seed=4, oversample=10, jitter=2)
    assert np.std(np.diff(log.time)) > 1e-4
    err = rel_errors(identify([log], CFG), true)
    for k in CHAIN_KEYS:
        assert np.all(np.abs(err[k]) < TOL[k]), (k, err[k])


def test_rest_at_start_does_not_blow_up_structured_bounds():
    # 10 s at rest then 20 s of excitation: the rest windows identify nothing and are left out
    true = perturbed(10)
    log = lift_run(CFG, true, duration=30.0, seed=12, rest_s=10.0)
    res = identify([log], CFG)
    err = rel_errors(res, true)
    for k in CHAIN_KEYS:
        assert np.all(np.abs(err[k]) < TOL[k]), (k, err[k])
        assert np.all(res_bound(res, k) <= 3 * CFG.uncertainty.floor[k]), (k, res_bound(res, k))
    assert sum("windows without enough excitation" in n for n in res.notes) == 4


def res_bound(res, key: str) -> np.ndarray:
    """δ̄ of ``key`` per wheel, shape (4,)."""
    return np.array([getattr(res.wheels[w].delta, key) for w in WHEELS])


@pytest.mark.parametrize("method,factor", [("ls", 1.0), ("rls", 2.0), ("gradient", 2.0)])
def test_vehicle_far_from_the_configuration(method, factor):
    # an unseen vehicle: gear 15, a stiffer shaft (33 Hz resonance), every parameter 2–7× off the
    # configured chain the recursive estimators start from
    from bgfdi_cli.config import ChainParams

    cfg = dataclasses.replace(CFG, vehicle=dataclasses.replace(CFG.vehicle, N=15.0))
    p = ChainParams(L=0.01, R=0.1, ke=0.05, Je=5e-3, fe=3e-3, K=100.0, Js=1.0, fs=0.2)
    true = {w: p for w in WHEELS}
    logs = [lift_run(cfg, true, duration=20.0, seed=s) for s in (1, 2)]
    err = rel_errors(identify(logs, cfg, IdentifySettings(method=method)), true)
    for k in CHAIN_KEYS:
        assert np.all(np.abs(err[k]) < factor * TOL[k]), (method, k, err[k])


def test_gap_in_the_time_base_is_not_interpolated_over():
    # 1 s of samples missing (a logger stall) in a jittered log: no resampled sample inside the
    # hole counts as valid, so the estimates stay as good
    true = perturbed(11)
    log = lift_run(CFG, true, duration=20.0, seed=6, oversample=10, jitter=1)
    keep = np.ones(log.n, dtype=bool)
    keep[9000:10000] = False
    holed = dataclasses.replace(
        log, time=log.time[keep], voltage=log.voltage[keep], current=log.current[keep],
        motor_angle=log.motor_angle[keep], wheel_angle=log.wheel_angle[keep], valid=log.valid[keep])
    err = rel_errors(identify([holed], CFG), true)
    for k in CHAIN_KEYS:
        assert np.all(np.abs(err[k]) < TOL[k]), (k, err[k])


# ----------------------------------------------------------------------------------------------
# the compiled fast paths of identify are the reference computations, bit for bit


@pytest.mark.parametrize("gap", [False, True])
def test_window_statistics_equal_those_of_the_stacked_regressors(gap):
    from bgfdi_cli.identification._estimators import ls_stats
    from bgfdi_cli.identification._regressors import filter_signals, lift_regressors
    from bgfdi_cli.identification._windows import lift_run_stats

    log = lift_run(CFG, perturbed(31), duration=6.0, seed=31)
    if gap:  # kept samples not contiguous: indexed, not sliced
        valid = log.valid.copy()
        valid[2500:2600] = False
        log = dataclasses.replace(log, valid=valid)
    N, sigma = CFG.vehicle.N, 5e-3
    f = filter_signals(log, sigma, N)
    regs = lift_regressors(log, N, sigma, f)
    run = lift_run_stats(log, N, sigma, f, lambda m: 3)
    assert run.m == regs.m and np.array_equal(run.time, regs.time)
    bounds = np.linspace(0, regs.m, 4).astype(int)
    for j in range(4):
        for eq in range(3):
            psi, y = regs.psi[eq][j], regs.y[eq][j]
            assert np.array_equal(run.psi(eq, j), psi) and np.array_equal(run.lhs(eq, j), y)
            for w, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
                ref, got = ls_stats(psi[a:b], y[a:b]), run.windows[j][w][eq]
                assert np.array_equal(got.G, ref.G) and np.array_equal(got.b, ref.b)
                assert got.yy == ref.yy and got.n == ref.n
        ref = ls_stats(regs.psi[2][j], regs.y[2][j])
        assert np.array_equal(run.eq3[j].G, ref.G) and run.eq3[j].yy == ref.yy
        assert np.array_equal(run.eq3[j].b, ref.b) and run.eq3[j].n == ref.n


@pytest.mark.parametrize("p", [3, 4])
def test_unrolled_gradient_equals_the_reference_kernel(regression, p):
    from bgfdi_cli.identification._estimators import _gradient3, _gradient4, _mean_squares, _scaled_columns

    psi, y, _ = regression
    psi = np.ascontiguousarray(psi[:, -p:])
    cols = tuple(np.ascontiguousarray(psi[:, a]) for a in range(p))
    ms = np.empty(p)
    _mean_squares(cols, ms)
    assert np.array_equal(ms, np.mean(psi * psi, axis=0))
    s = np.sqrt(ms)
    A = np.empty_like(psi)
    _scaled_columns(cols, s, A)
    assert np.array_equal(A, psi / s)
    th0 = np.linspace(0.5, 1.5, p)
    out = np.empty((p, y.size))
    Lam = gradient_gain(A, 100.0)
    (_gradient4 if p == 4 else _gradient3)(A, y, th0, 1e-2, Lam, out)
    assert np.array_equal(out, gradient_batch(A, y, th0, 1e-2, Lam, 1).T)


@pytest.mark.parametrize("p", [3, 4])
def test_unrolled_rls_equals_the_reference_kernel(regression, p):
    from bgfdi_cli.identification._rls_unrolled import rls3_columns, rls4_columns

    psi, y, _ = regression
    psi = np.ascontiguousarray(psi[:, -p:])
    cols = tuple(np.ascontiguousarray(psi[:, a]) for a in range(p))
    s = np.sqrt(np.mean(psi * psi, axis=0))
    th0 = np.linspace(0.5, 1.5, p)
    P0 = np.eye(p) * 1e3 * np.mean(y * y)
    out = np.empty((p, y.size))
    (rls4_columns if p == 4 else rls3_columns)(*cols, s, y, th0, P0, 0.9995, out)
    ref, _ = rls_batch(psi / s, y, th0, P0, 0.9995)
    assert np.isfinite(ref).all() and not np.array_equal(ref[-1], th0)
    assert np.array_equal(out, ref.T)


def test_peak_kernels_equal_the_array_computation():
    from bgfdi_cli.identification import sustained_peak
    from bgfdi_cli.identification._peaks import excess_peak as _excess_peak
    from bgfdi_cli.identification._peaks import observer_peak as _observer_peak

    rng = np.random.default_rng(5)
    n = 700
    for layout in ("residual-major", "C"):
        def arr(x, layout=layout):
            return np.ascontiguousarray(np.moveaxis(x, 0, -1)).transpose(2, 0, 1) if layout != "C" else x
        r = arr(rng.normal(size=(n, 3, 4)))
        a_s = arr(np.abs(rng.normal(size=(n, 3, 4))))
        a_s[:, 2, 3] = np.nan  # an unavailable residual
        masked = arr(rng.random((n, 3, 4)) < 0.05)
        for window in (1, 7, 41):
            ex = np.abs(r) - a_s
            ex[masked | ~np.isfinite(ex)] = -np.inf
            assert np.array_equal(_excess_peak(r, a_s, masked, window), sustained_peak(ex, window))
            d = r * 3.0
            keep = rng.random(n) > 0.1
            keep[100:300] = True  # windows of kept samples only
            dd = np.abs(d)
            dd[~keep] = -np.inf
            assert np.array_equal(_observer_peak(d, keep, None, None, window), sustained_peak(dd, window))
            # road: (|d3| − a3)+ outside the mask
            a3 = np.abs(rng.normal(size=(n, 4)))
            a3[:, 1] = 1e6  # every sample clipped: the peak is exactly 0
            m3 = rng.random((n, 4)) < 0.2
            dd = np.abs(d)
            dd[:, 2, :] = np.where(m3, 0.0, np.clip(dd[:, 2, :] - a3, 0.0, None))
            dd[~keep] = -np.inf
            got = _observer_peak(d, keep, a3, m3, window)
            assert np.array_equal(got, sustained_peak(dd, window)) and got[2, 1] == 0.0
    # a NaN estimate on a kept sample: the array computation's NaN ordering
    d = rng.normal(size=(n, 3, 4))
    d[10, 1, 2] = np.nan
    keep = np.ones(n, dtype=bool)
    assert np.array_equal(_observer_peak(d, keep, None, None, 5), sustained_peak(np.abs(d), 5),
                          equal_nan=True)


def test_interleaved_observers_equal_the_step_kernels():
    from bgfdi_cli.identification._observer import _three_observers

    rng = np.random.default_rng(8)
    n, dt, N, tau = 600, 1e-3, CFG.vehicle.N, 0.02
    u = rng.normal(10, 2, n)
    i = np.cumsum(rng.normal(0, 0.1, n)) + 5
    te = np.cumsum(rng.normal(2, 0.1, n)) * dt * 50
    ts = te / N + rng.normal(0, 1e-4, n)
    e1, s1, rfx = rng.normal(100, 5, n), rng.normal(10, 1, n), rng.normal(0, 3, n)
    seg = np.array([[5, 300], [320, 590]], dtype=np.int64)
    L, R, ke, Je, fe, K, Js, fs = CFG.chain.as_array()
    tw = te - N * ts
    a = ((u - ke * e1) / L, (ke * i - K * tw) / Je, (N * K * tw - rfx) / Js)
    c = np.array([-R / L, -fe / Je, -fs / Js])
    J = np.array([L, Je, Js])
    gains = np.array([sto_gains(F) for F in (50.0, 800.0, 300.0)])
    j = 2
    for substeps in (4, 3):
        d = np.zeros((n, 3, 4))
        _three_observers((i, te, ts), (e1, s1), a, c, J, seg, gains, dt, tau, substeps, d, j,
                         np.ones(2, dtype=bool), np.zeros(11))
        # in two blocks split inside the first segment, the state carried: the same numbers
        db, state, cut = np.zeros((n, 3, 4)), np.zeros(11), 150
        _three_observers((i, te, ts), (e1, s1), a, c, J, np.array([[5, cut]]), gains, dt, tau, substeps, db,
                         j, np.ones(1, dtype=bool), state)
        _three_observers((i, te, ts), (e1, s1), a, c, J, np.array([[cut, 300], [320, 590]]), gains, dt, tau,
                         substeps, db, j, np.array([False, True]), state)
        assert np.array_equal(db, d), substeps
        ref = np.zeros((n, 3, 4))
        beta = dt / tau
        for b0, b1 in seg:
            st1 = np.array([i[b0], 0.0, 0.0])
            st2 = np.array([0.0, e1[b0], 0.0])
            st3 = np.array([0.0, s1[b0], 0.0])
            te0, ts0 = te[b0], ts[b0]
            for k in range(b0, b1):
                kp = k - 1 if k > b0 else b0
                st1 = sto1_step(st1, i[kp], i[k], a[0][k], c[0], gains[0, 0], gains[0, 1], dt, beta, substeps)
                st2 = sto2_step(st2, te[kp] - te0, te[k] - te0, a[1][k], c[1], gains[1, 0], gains[1, 1], dt,
                                beta, substeps)
                st3 = sto2_step(st3, ts[kp] - ts0, ts[k] - ts0, a[2][k], c[2], gains[2, 0], gains[2, 1], dt,
                                beta, substeps)
                ref[k, :, j] = L * st1[2], Je * st2[2], Js * st3[2]
        assert np.array_equal(d, ref), substeps
        assert np.abs(d[seg[0, 0] + 100:seg[0, 1], :, j]).max() > 0  # the observers did run

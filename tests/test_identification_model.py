"""Identification fed from the model: its compiled kernels against a plain evaluation of
:mod:`bgfdi_cli.model` on simulated lift runs and road drives.

* the window statistics against the lift regressions written term by term from
  ``model.REGRESSIONS`` (inputs filtered by scipy's ``correlate1d``, sums in sample order);
* the residual peaks against ``model.residual`` (and bit for bit against the observer form's
  terms summed in their order);
* the observers' known inputs against ``model.residual`` with the inertia and damping terms of
  ``model.OBSERVERS`` set to zero;
* the road's tire torque against ``model.residual`` of the ARR with the tire term;
* the chain solved from the regressions, the kernels' fixed shapes failing loudly on another
  model, the warm-up's exact runs.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.ndimage import correlate1d

from bgfdi_cli import WHEELS, model
from bgfdi_cli.config import CHAIN_KEYS, load_config
from bgfdi_cli.filters import edge
from bgfdi_cli.identification import gaussian_kernels
from bgfdi_cli.identification._regressors import filter_signals, kept_samples
from bgfdi_cli.identification._unstructured import _residual_peaks, known_input, peak_terms
from bgfdi_cli.identification._windows import lift_run_stats
from bgfdi_cli.params import ParameterSet

CFG = load_config()
N = float(CFG.vehicle.N)
SIGMA = 5e-3


@pytest.fixture(scope="module")
def runs():
    """Parameters (each wheel ±10 % off the configuration, seeded), a simulated 8 s lift run and a
    10 s road drive at 500 Hz, measured (noise, quantization)."""
    from bgfdi_cli.simulation import measure, simulate

    rng = np.random.default_rng(77)
    ps = ParameterSet.from_config(CFG)
    for w in WHEELS:
        p = CFG.chain.from_array(CFG.chain.as_array() * (1 + rng.uniform(-0.1, 0.1, 8)))
        ps = ps.with_wheel(w, dataclasses.replace(ps.wheels[w], params=p))
    lift = measure(simulate(ps, "lift", duration=8.0, rate=500.0, seed=4), CFG.sensors, seed=4, lift=True)
    road = measure(simulate(ps, "road", duration=10.0, rate=500.0, seed=5), CFG.sensors, seed=5, lift=False)
    return ps, lift, road


def theta_of(ps: ParameterSet, j: int) -> dict[str, float]:
    return {k: float(ps.nominal(k)[j]) for k in CHAIN_KEYS}


def raw(log, signal: str, j: int) -> np.ndarray:
    """Wheel j's measured signal, the twist θe − N·θs for ``twist``."""
    if signal == "twist":
        return log.motor_angle[:, j] - N * log.wheel_angle[:, j]
    return np.asarray(getattr(log, signal))[:, j]


def scipy_inputs(log, j: int):
    """x(signal, order): wheel j's signal filtered by scipy (the oracle of the compiled filter)."""
    ks = gaussian_kernels(SIGMA / log.dt)

    def x(s: str, o: int) -> np.ndarray:
        # the offset removed first and added back to the smoothed signal, as the package's filter
        # does (an unwrapped angle of hundreds of rad would otherwise cost digits in θ̈)
        v = np.ascontiguousarray(raw(log, s, j))
        y = correlate1d(v - v[0], ks[o], mode="nearest") / log.dt**o
        return y + v[0] if o == 0 else y

    return x


def road_tire_torque(log, ps: ParameterSet, f) -> np.ndarray:
    """ρn·Fx(ρn, θ̇s, vw) (4, n) as the observers take it (filtered wheel speed and vw)."""
    from bgfdi_cli.identification import smooth_derivatives
    from bgfdi_cli.model import tire_force, wheel_ground_speed

    vw = wheel_ground_speed(log.speed, log.yaw_rate, ps.vehicle.track)
    vw, = smooth_derivatives(np.ascontiguousarray(vw.T), log.dt, SIGMA, (0,), axis=-1)
    fx = tire_force(f("wheel_angle", 1).T, vw.T, ps.rho(), ps.vehicle.Fz, ps.tire).T
    return ps.rho()[:, None] * fx


def sequential_sum(x: np.ndarray) -> float:
    """Σ x in index order (np.sum sums pairwise; the kernels add sample after sample)."""
    return float(np.cumsum(x)[-1])


def test_window_statistics_are_the_model_regressions(runs):
    _, lift, _ = runs
    f = filter_signals(lift, SIGMA, N)
    run = lift_run_stats(lift, N, SIGMA, f, lambda m: 3)
    bounds = np.linspace(0, run.m, 4).astype(int)
    for j in range(4):
        oracle = scipy_inputs(lift, j)

        def x(s: str, o: int, j: int = j, oracle=oracle) -> np.ndarray:
            """The package's filtered input, checked against scipy's (the filter's own test is
            tests/test_filters.py); the kernel's sums must then be the model's to the bit."""
            got, ref = f(s, o)[j], oracle(s, o)
            # rounding of a sum of products is relative to the sum of their magnitudes,
            # Σ|h|·|x − x0| / dtᵏ (a second derivative of a long unwrapped angle cancels a lot)
            v = raw(lift, s, j)
            scale = np.abs(gaussian_kernels(SIGMA / lift.dt)[o]).sum() * np.abs(v - v[0]).max() / lift.dt**o
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * scale)
            return got

        for eq, reg in enumerate(model.REGRESSIONS):
            # Ψ and Υ written term by term from the model's regression
            psi = np.stack([x(t.signal, t.order)[run.sel] for t in reg.columns] + [np.ones(run.m)], axis=1)
            y = reg.lhs_gain(N) * x(reg.lhs.signal, reg.lhs.order)[run.sel]
            assert np.array_equal(run.psi(eq, j), psi) and np.array_equal(run.lhs(eq, j), y)
            for w, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
                got = run.windows[j][w][eq]
                p, yw = psi[a:b], y[a:b]
                G = np.array([[sequential_sum(p[:, r] * p[:, c]) for c in range(p.shape[1])]
                              for r in range(p.shape[1])])
                assert np.array_equal(got.G, G), (j, eq, w)
                assert np.array_equal(got.b, [sequential_sum(p[:, r] * yw) for r in range(p.shape[1])])
                assert got.yy == sequential_sum(yw * yw) and got.n == b - a
                np.testing.assert_allclose(got.G, p.T @ p, rtol=1e-12)
        # the wheel-side regression over the whole run (the lift check)
        reg = model.REGRESSIONS[2]
        p = np.stack([x(t.signal, t.order)[run.sel] for t in reg.columns] + [np.ones(run.m)], axis=1)
        assert np.allclose(run.eq3[j].G, p.T @ p, rtol=1e-12, atol=0)


def test_residual_peaks_are_the_model_residuals(runs):
    ps, lift, road = runs
    for log in (lift, road):
        f = filter_signals(log, SIGMA, N)
        rfx = road_tire_torque(log, ps, f) if log.speed is not None else np.zeros((4, log.n))
        keep = kept_samples(np.asarray(log.valid, dtype=bool), edge(log.dt, SIGMA))
        for j in range(4):
            theta, x, tt = theta_of(ps, j), f.wheel(j), np.ascontiguousarray(rfx[j])
            got = _residual_peaks(*peak_terms(theta, N, x, tt), keep, 3)
            for k, a in enumerate(model.ARRS):
                r = model.residual(a, theta, N, x, tire_torque=tt if a.tire else None)
                peak = np.max(np.abs(r[keep]))
                assert got[k] == pytest.approx(peak, rel=1e-12, abs=1e-12 * np.max(np.abs(r))), (j, a.name)
                # the observer form's order d = Σ known − J·x⁽ᵒ⁾ − c·x⁽ᵒ⁻¹⁾, term by term: bit for bit
                form = model.OBSERVERS[k]
                d = 0.0
                for t in (*form.known, form.inertia, form.damping):
                    d = d + (t.sign * tt if isinstance(t, model.TireTerm)
                             else t.sign * t.coefficient(theta, N) * x(t.signal, t.order))
                assert got[k] == np.max(np.abs(d[keep])), (j, a.name)
            assert got[0] > 0 and got[1] > 0 and got[2] > 0


def test_observer_known_inputs_are_the_model(runs):
    ps, lift, road = runs
    for log in (lift, road):
        f = filter_signals(log, SIGMA, N)
        rfx = road_tire_torque(log, ps, f) if log.speed is not None else np.zeros((4, log.n))
        for j in range(4):
            theta, x, tt = theta_of(ps, j), f.wheel(j), rfx[j]
            for a, form in zip(model.ARRS, model.OBSERVERS, strict=True):
                got = known_input(form, theta, N, lambda s, j=j, log=log: raw(log, s, j), x, tt)
                zero = {(form.inertia.signal, form.inertia.order), (form.damping.signal, form.damping.order)}

                def inputs(s, o, zero=zero, j=j, log=log, x=x):
                    # the observers track raw signals: order 0 raw, derivatives filtered
                    if (s, o) in zero:
                        return np.zeros(log.n)
                    return raw(log, s, j) if o == 0 else x(s, o)

                # Σ known = the ARR with its inertia and damping terms set to zero
                want = model.residual(a, theta, N, inputs, tire_torque=tt if a.tire else None)
                assert np.array_equal(got, want / form.inertia.coefficient(theta, N)), (j, a.name)


def test_road_tire_torque_is_the_wheel_side_arr(runs):
    from bgfdi_cli.identification._road import tire_torque

    ps, _, road = runs
    f = filter_signals(road, SIGMA, N)
    got = tire_torque(f, ps)
    assert got.shape == (road.n, 4)
    for j in range(4):
        want = model.residual(model.ARR3, theta_of(ps, j), N, f.wheel(j), tire_torque=np.zeros(road.n))
        assert np.array_equal(got[:, j], want)
    assert np.abs(got).max() > 0


def test_chain_from_the_regressions():
    from bgfdi_cli.identification._chain import chain_from_ratios, initial_ratios, rel_chain
    from bgfdi_cli.identification._estimators import LSFit

    p = CFG.chain
    ratios = initial_ratios(p)
    assert [r.size for r in ratios] == [len(r.names) for r in model.REGRESSIONS]
    assert np.allclose(ratios[1][:3], [p.Je / p.ke, p.fe / p.ke, p.K / p.ke], rtol=0, atol=0)
    np.testing.assert_allclose(chain_from_ratios(ratios), p.as_array(), rtol=1e-15)
    # relative standard errors: the factors' relative variances add
    rng = np.random.default_rng(2)
    fits = [LSFit(theta=r, se=np.abs(r) * rng.uniform(1e-3, 1e-2, r.size), cond=1.0, rms_residual=0.0,
                  rms_y=1.0) for r in ratios]
    _, rel, _ = rel_chain(fits)
    r1, r2, r3 = (np.abs(f.se[:-1] / f.theta[:-1]) for f in fits)  # the intercepts are 0
    want = [r1[0], r1[1], r1[2], np.hypot(r2[0], r1[2]), np.hypot(r2[1], r1[2]), np.hypot(r2[2], r1[2]),
            np.hypot(r3[0], np.hypot(r2[2], r1[2])), np.hypot(r3[1], np.hypot(r2[2], r1[2]))]
    np.testing.assert_allclose(rel, want, rtol=1e-15)


def test_fixed_shape_kernels_refuse_another_model(runs, monkeypatch):
    from bgfdi_cli.identification import _recursive, _unstructured, _windows
    from bgfdi_cli.identification._results import IdentifySettings

    ps, lift, _ = runs
    f = filter_signals(lift, SIGMA, N)
    # a wheel-side regression with one more column: the window kernel is written for 3, 3, 2
    r3 = model.REGRESSIONS[2]
    longer = dataclasses.replace(r3, columns=(*r3.columns, model.Term(-1, "K", "twist", 0)))
    monkeypatch.setattr(_windows, "REGRESSIONS", (*model.REGRESSIONS[:2], longer))
    with pytest.raises(AssertionError, match="_window_grams is written for"):
        lift_run_stats(lift, N, SIGMA, f, lambda m: 2)
    monkeypatch.undo()
    # a first observer of order 2: the fused kernel integrates orders (1, 2, 2)
    o1 = model.OBSERVERS[0]
    other = dataclasses.replace(o1, inertia=dataclasses.replace(o1.inertia, order=2))
    monkeypatch.setattr(_unstructured, "OBSERVERS", (other, *model.OBSERVERS[1:]))
    with pytest.raises(AssertionError, match="_three_observers integrates"):
        _unstructured.observer_estimates(lift, ps, SIGMA, 0.02, filtered=f)
    monkeypatch.undo()
    # five parameters: the gradient is unrolled for 3 and 4
    cols = tuple(np.linspace(1, 2, 50) ** k for k in range(5))
    with pytest.raises(AssertionError, match="unrolled for"):
        _recursive.recursive_regression(cols, np.ones(50), np.zeros(5), "gradient", 1e-3,
                                        IdentifySettings(method="gradient"))


def test_default_persistence_is_diagnoses():
    from bgfdi_cli.diagnosis import DiagnoseSettings
    from bgfdi_cli.identification import DEFAULT_PERSISTENCE_S, IdentifySettings

    assert DEFAULT_PERSISTENCE_S == DiagnoseSettings().persistence_s
    assert IdentifySettings().persistence == DEFAULT_PERSISTENCE_S
    assert IdentifySettings(persistence_s=0.0).persistence == 0.0


def test_warm_up_runs_satisfy_the_arrs_exactly():
    from bgfdi_cli.identification._warmup import _derivative, _values, chain_signals, tiny_runs

    theta = {k: getattr(CFG.chain, k) for k in CHAIN_KEYS}
    t = np.linspace(0.0, 3.0, 400)
    sig = chain_signals(theta, N, {("sin", 5.0): 1.0, ("cos", 13.0): 0.05, ("t", 1): 2.0})

    def x(s, o):
        return _values(_derivative(sig[s], o), t)

    for a in model.ARRS:
        r = model.residual(a, theta, N, x, tire_torque=np.zeros(t.size) if a.tire else None)
        scale = max(np.abs(x(tt.signal, tt.order)).max() * abs(tt.coefficient(theta, N)) for tt in a.linear)
        assert np.abs(r).max() < 1e-12 * scale, a.name
    np.testing.assert_allclose(x("twist", 0), x("motor_angle", 0) - N * x("wheel_angle", 0), atol=1e-12)
    lifts, roads = tiny_runs(CFG)
    assert lifts[0].voltage.flags.f_contiguous and lifts[0].speed is None
    assert roads[0].speed is not None and np.all(roads[0].wheel_angle[-1] > 100.0)
    assert tiny_runs(CFG, road=False)[1] == []


WARM_UP_CHECK = r"""
import sys
import numba
from bgfdi_cli.config import load_config
from bgfdi_cli.identification import IdentifySettings, identify, warm_up
from bgfdi_cli.logs import read_log

def signatures():
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("bgfdi_cli"):
            for attr, obj in vars(mod).items():
                if isinstance(obj, numba.core.registry.CPUDispatcher):
                    out[id(obj)] = (f"{obj.py_func.__module__}.{obj.__name__}", frozenset(obj.signatures))
    return out

cfg = load_config()
lift = read_log("sample_logs/lift_calibration.mcap", cfg)
road = read_log("sample_logs/road_calibration.mcap", cfg)
from bgfdi_cli.identification import _estimators, _observer, _rls_unrolled, _windows
warm_up("ls", road=True, cfg=cfg)
assert not _estimators._gradient4.signatures, "ls warmed the gradient"
for method in ("ls", "rls", "gradient"):
    warm_up(method, road=True, cfg=cfg)
    before = signatures()
    identify([lift], cfg, IdentifySettings(method=method), [road])
    after = signatures()
    new = {after[k][0]: sorted(map(str, after[k][1] - before.get(k, ("", frozenset()))[1])) for k in after}
    new = {k: v for k, v in new.items() if v}
    assert not new, f"{method}: identify compiled {new} after warm_up"
for kernel in (_windows._window_grams, _observer._three_observers, _estimators._gradient4,
               _rls_unrolled.rls4_columns, _rls_unrolled.rls3_columns):
    assert kernel.signatures, kernel
print("ok")
"""


@pytest.mark.slow
def test_warm_up_compiles_what_identify_runs():
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "-c", WARM_UP_CHECK], cwd=root, capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stdout + r.stderr

"""The residual engine against a plain evaluation of the model of the ARRs.

On realistic data (the Radau oracle of the chains, with the configured sensor noise and encoder
quantization, and parameters off their nominal values so that the residuals are not zero) the
engine's r, a_structured and a must equal ``model.residual`` / ``model.structured_threshold``
evaluated term by term in numpy, on inputs filtered independently of the engine:

* with scipy's ``correlate1d`` (mode "nearest") and the moment-corrected Gaussian kernels, by the
  engine's filter plan (E at 4σ for r1, F for r2, G = F∘F for r3's linear terms, F0 of the tire
  torque computed from F1·θs with the model's tire force and the four corners of the interval term);
* with the engine's own differentiators for each option (the combination of the terms only).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _support.chains import CFG, make_log, simulate_chains
from scipy.ndimage import correlate1d

from bgfdi_cli import WHEELS, model
from bgfdi_cli.filters import gaussian_kernels
from bgfdi_cli.model.tire import peak, surface
from bgfdi_cli.params import ParameterSet, WheelModel
from bgfdi_cli.residuals import R1_SCALE, Differentiator, evaluate

N = CFG.vehicle.N


@pytest.fixture(scope="module")
def case():
    """A noisy road log of chains whose parameters differ from the nominal ones, and its params."""
    rng = np.random.default_rng(17)
    base = ParameterSet.from_config(CFG)
    chain = {k: np.array([getattr(CFG.chain, k) * (1 + 0.1 * rng.uniform(-1, 1)) for _ in WHEELS])
             for k in model.CHAIN_KEYS}
    sim = simulate_chains(3.0, 1000.0, chain=chain, rho=np.array([0.281, 0.279, 0.2805, 0.28]), seed=8)
    log = make_log(*sim, noise=True, seed=9)
    wheels = {w: WheelModel(base.wheels[w].params, base.wheels[w].delta, (0.02 * (j + 1), 0.01, 0.3 + j),
                            rho=0.28 + 0.001 * j, delta_rho=0.01 + 0.002 * j) for j, w in enumerate(WHEELS)}
    ps = ParameterSet(vehicle=base.vehicle, tire=base.tire, wheels=wheels, delta_rho=base.delta_rho,
                      delta_Fx=0.05, speed_uncertainty=0.02)
    return log, ps


def _sources(log, w: int) -> dict[str, np.ndarray]:
    x = {s: np.asarray(getattr(log, s)[:, w], dtype=float) for s in model.WHEEL_SENSORS}
    x["twist"] = x["motor_angle"] - N * x["wheel_angle"]
    return x


def _correlate(x: np.ndarray, dt: float, sigma_s: float, order: int, magnitude: bool = False) -> np.ndarray:
    """Gaussian filter of order k by scipy: correlate1d with the kernel, divided by dtᵏ.

    magnitude: Σ|w|·|x − x₀| / dtᵏ (+ |x₀|) instead, the size of what the filter's sum adds up
    (its rounding is relative to that: the second derivative of an angle of hundreds of rad is a
    small difference of large products)."""
    w = gaussian_kernels(sigma_s / dt)[order]
    if magnitude:
        return correlate1d(np.abs(x - x[0]), np.abs(w), mode="nearest") / dt**order + (abs(x[0]) if order == 0 else 0.0)
    return correlate1d(x - x[0], w, mode="nearest") / dt**order + (x[0] if order == 0 else 0.0)


def _tire_terms(omega, vw, rho, d_rho, ps):
    """ρn·Fx(ρn, vw) and D = max over the corners and the declared road surfaces (and a surface's
    friction peak inside the corners' slip interval) of |ρ·Fx(ρ, v) − ρn·Fx(ρn, vw)|, numpy, (n,)."""
    Fz = ps.vehicle.Fz
    f = rho * model.tire_force(omega[:, None], vw[:, None], rho, Fz, ps.tire)[:, 0]
    box = [(rc, sv) for rc in (rho * (1 - d_rho), rho * (1 + d_rho))
           for sv in (-ps.speed_uncertainty, ps.speed_uncertainty)]
    tires = [ps.tire, *(dataclasses.replace(ps.tire, c1=c[0], c2=c[1], c3=c[2])
                        for c in (surface(name) for name in CFG.uncertainty.road))]
    corners = [rc * model.tire_force(omega[:, None], (vw + sv)[:, None], rc, Fz, t)[:, 0]
               for t in tires for rc, sv in box]
    lams = np.array([model.slip(rc * omega, vw + sv, ps.tire.v_eps) for rc, sv in box])
    lo, hi = lams.min(axis=0), lams.max(axis=0)
    for t in tires[1:]:
        lam_p, mu_p = peak(t.c1, t.c2, t.c3)
        for sg in (-1.0, 1.0):
            inside = (lo <= sg * lam_p) & (sg * lam_p <= hi)
            for rc in (rho * (1 - d_rho), rho * (1 + d_rho)):
                corners.append(np.where(inside, rc * Fz * sg * mu_p, f))
    return f, np.max(np.abs(np.array(corners) - f), axis=0)


def _plain(log, ps, filt, size_of=None):
    """r, a_structured and the size Σ|c|·|x| (+ |tire torque|) of every ARR and wheel, each shape
    (n, 3, 4), by the model, term by term; filt(x, level, order) filters a signal at level E, F or
    G; size_of(x, level, order) is the size of a filtered input (default |filt(…)|)."""
    size_of = size_of if size_of is not None else (lambda x, lv, o: np.abs(filt(x, lv, o)))
    n = log.n
    r, a_s, size, size_a = (np.full((n, 3, 4), np.nan) for _ in range(4))
    v0 = filt(np.asarray(log.speed, dtype=float), "F", 0)
    yaw0 = filt(np.asarray(log.yaw_rate, dtype=float), "F", 0)
    vw = model.wheel_ground_speed(v0, yaw0, ps.vehicle.track)
    levels = {"r1": "E", "r2": "F", "r3": "G"}
    for w in range(4):
        src = _sources(log, w)
        theta = {k: ps.nominal(k)[w] for k in model.CHAIN_KEYS}
        delta = {k: ps.bound(k)[w] for k in model.CHAIN_KEYS}
        for k, arr in enumerate(model.ARRS):
            lv = levels[arr.name]

            def x(signal: str, order: int, lv=lv, src=src) -> np.ndarray:
                return filt(src[signal], lv, order)

            torque = bound = None
            if arr.tire is not None:
                omega = filt(src["wheel_angle"], "F", 1)
                f, D = _tire_terms(omega, vw[:, w], ps.rho()[w], ps.rho_bound()[w], ps)
                torque = filt(f, "F", 0)
                bound = filt(D, "F", 0) + ps.delta_Fx * filt(np.abs(f), "F", 0)
            r[:, k, w] = model.residual(arr, theta, N, x, tire_torque=torque)
            a_s[:, k, w] = model.structured_threshold(arr, theta, delta, N, x, tire_bound=bound)
            sizes = [size_of(src[t.signal], lv, t.order) for t in arr.linear]
            size[:, k, w] = sum(t.coefficient(theta, N) * z for t, z in zip(arr.linear, sizes, strict=True))
            size_a[:, k, w] = sum(t.bound(theta, delta, N) * z for t, z in zip(arr.linear, sizes, strict=True))
            if torque is not None:
                size[:, k, w] += size_of(f, "F", 0)
                size_a[:, k, w] += size_of(D, "F", 0) + ps.delta_Fx * size_of(np.abs(f), "F", 0)
    return r, a_s, size, size_a


def _check(rs, r, a_s, size, size_a, ps, rtol: float) -> None:
    m = ~rs.masked
    wbar = ps.unstructured().T[None, :, :]  # (1, 3, 4)
    for k in range(3):
        mk = m[:, k, :]
        # a residual is a difference of larger terms: its rounding is relative to their size Σ|cⱼ·xⱼ|
        assert np.max(np.abs(rs.r[:, k, :] - r[:, k, :])[mk] / size[:, k, :][mk]) < rtol, f"r{k + 1}"
        assert np.max(np.abs(rs.a_structured[:, k, :] - a_s[:, k, :])[mk] / size_a[:, k, :][mk]) < rtol, f"a{k + 1}_s"
        a = a_s[:, k, :] + wbar[:, k, :]
        assert np.max(np.abs(rs.a[:, k, :] - a)[mk] / (size_a[:, k, :] + wbar[:, k, :])[mk]) < rtol, f"a{k + 1}"
    # the residuals are not trivially zero here: the chains are off their nominal values
    assert all(np.max(np.abs(r[:, k, :])[m[:, k, :]]) > 10 * rtol for k in range(3))


def test_the_engine_equals_the_model_on_inputs_filtered_by_scipy(case):
    log, ps = case
    rs = evaluate(log, ps)
    assert rs.differentiator == "gaussian" and rs.available.all()
    dt, sigma = log.dt, rs.filter_s

    def filt(x: np.ndarray, level: str, order: int, magnitude: bool = False) -> np.ndarray:
        if level == "E":
            return _correlate(x, dt, R1_SCALE * sigma, order, magnitude)
        if level == "G":  # G = F∘F
            return _correlate(_correlate(x, dt, sigma, 0, magnitude), dt, sigma, order, magnitude)
        return _correlate(x, dt, sigma, order, magnitude)

    _check(rs, *_plain(log, ps, filt, lambda x, lv, o: filt(x, lv, o, magnitude=True)), ps, rtol=1e-12)


@pytest.mark.parametrize("name", ["gaussian", "savgol", "super-twisting"])
def test_the_engine_combines_the_terms_as_the_model_for_every_differentiator(case, name):
    log, ps = case
    rs = evaluate(log, ps, differentiator=name)
    E = Differentiator(name, log.dt, rs.time_scales[0])
    F = Differentiator(name, log.dt, rs.time_scales[1])

    def filt(x: np.ndarray, level: str, order: int) -> np.ndarray:
        if level == "G":
            (x,) = F.apply(x, (0,))
        (y,) = (E if level == "E" else F).apply(x, (order,))
        return y

    _check(rs, *_plain(log, ps, filt), ps, rtol=1e-12)

"""Adaptive thresholds: hand computation on exact signals, and the LFT envelope property."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _support.chains import CFG, make_log, simulate_chains

from bgfdi_cli import WHEELS
from bgfdi_cli.config import ChainParams
from bgfdi_cli.params import ParameterSet, WheelModel
from bgfdi_cli.residuals import evaluate

PS = ParameterSet.from_config(CFG)
KEYS = ("L", "R", "ke", "Je", "fe", "K", "Js", "fs")


#: Burckhardt sets of the default road range (dry asphalt, snow), typed from the published table
SNOW = (0.1946, 94.129, 0.0646)


def _burckhardt_Fx(rho, omega, v, c=None):
    """Independent scalar Burckhardt force (docs/design.md §2) for the hand computation."""
    c1, c2, c3 = (CFG.tire.c1, CFG.tire.c2, CFG.tire.c3) if c is None else c
    veps = CFG.tire.v_eps
    lam = (rho * omega - v) / max(abs(rho * omega), abs(v), veps)
    mu = np.sign(lam) * (c1 * (1 - np.exp(-c2 * abs(lam))) - c3 * abs(lam))
    return CFG.vehicle.mass * CFG.vehicle.g / 4 * mu


def test_a1_a2_by_hand_on_quadratic_signals():
    """On quadratics the Gaussian filters are exact: g*x = x + c·σ², g'*x = x', g''*x = 2c.

    (g*x to ~1e-5·c·σ²: the kernel is truncated at 5σ, hence abs=1e-6 on r of terms ~100.)
    """
    dt, n = 1e-3, 1500
    t = np.arange(n) * dt
    rng = np.random.default_rng(7)
    co = rng.uniform(-1, 1, (4, 3, 4)) * np.array([10.0, 5.0, 80.0, 8.0])[:, None, None]  # u i θe θs
    sig = [co[s, 0] + co[s, 1] * t[:, None] + co[s, 2] * t[:, None] ** 2 for s in range(4)]
    u, i, te, ts = sig
    log = make_log(t, u, i, te, ts)
    rs = evaluate(log, PS, CFG)
    s1, s2 = rs.time_scales[0], rs.time_scales[1]
    N = CFG.vehicle.N
    c = CFG.chain
    d = CFG.uncertainty.delta
    w1, w2, _ = CFG.uncertainty.unstructured
    for j in (300, 700, 1100):
        tj = t[j]
        for w in range(4):
            cu, ci, ce, cs = co[0, :, w], co[1, :, w], co[2, :, w], co[3, :, w]
            i_E0 = ci[0] + ci[1] * tj + ci[2] * tj**2 + ci[2] * s1**2
            u_E0 = cu[0] + cu[1] * tj + cu[2] * tj**2 + cu[2] * s1**2
            di = ci[1] + 2 * ci[2] * tj
            dte = ce[1] + 2 * ce[2] * tj
            ddte = 2 * ce[2]
            i_F0 = ci[0] + ci[1] * tj + ci[2] * tj**2 + ci[2] * s2**2
            tw = (ce[0] - N * cs[0]) + (ce[1] - N * cs[1]) * tj + (ce[2] - N * cs[2]) * (tj**2 + s2**2)
            r1 = u_E0 - c.L * di - c.R * i_E0 - c.ke * dte
            a1 = abs(d["L"] * c.L * di) + abs(d["R"] * c.R * i_E0) + abs(d["ke"] * c.ke * dte) + w1
            r2 = c.ke * i_F0 - c.Je * ddte - c.fe * dte - c.K * tw
            a2 = (abs(d["ke"] * c.ke * i_F0) + abs(d["Je"] * c.Je * ddte) + abs(d["fe"] * c.fe * dte)
                  + abs(d["K"] * c.K * tw) + w2)
            assert rs.r[j, 0, w] == pytest.approx(r1, abs=1e-6)
            assert rs.a[j, 0, w] == pytest.approx(a1, rel=1e-7)
            assert rs.a_structured[j, 0, w] == pytest.approx(a1 - w1, rel=1e-6)
            assert rs.r[j, 1, w] == pytest.approx(r2, abs=1e-6)
            assert rs.a[j, 1, w] == pytest.approx(a2, rel=1e-7)


def test_a3_by_hand_at_constant_speed_with_the_interval_term():
    """Constant wheel speed, vehicle speed and twist: every filter is the identity, a3 is explicit."""
    dt, n = 1e-3, 1200
    t = np.arange(n) * dt
    N = CFG.vehicle.N
    omega = np.array([14.5, 14.2, 14.35, 14.6])  # rad/s: slips of a few %, both signs at 4 m/s
    tw = np.array([0.02, -0.01, 0.015, 0.03])  # rad
    v = 4.0
    ts = omega * t[:, None]
    te = N * ts + tw
    u = np.full((n, 4), 12.0)
    i = np.full((n, 4), 3.0)
    ps = dataclasses.replace(PS, delta_rho=0.01, speed_uncertainty=0.02, delta_Fx=0.05)
    assert CFG.uncertainty.road == ("dry", "snow")
    rs = evaluate(make_log(t, u, i, te, ts, np.full(n, v)), ps, CFG)
    rs_dry = evaluate(make_log(t, u, i, te, ts, np.full(n, v)), ps,
                      dataclasses.replace(CFG, uncertainty=dataclasses.replace(CFG.uncertainty, road=("dry",))))
    c, d = CFG.chain, CFG.uncertainty.delta
    rho = CFG.vehicle.rho
    w3 = CFG.uncertainty.unstructured[2]
    j = n // 2
    grew = []
    for w in range(4):
        F = _burckhardt_Fx(rho, omega[w], v)
        corners = [(rc, vc) for rc in (rho * 0.99, rho * 1.01) for vc in (v - 0.02, v + 0.02)]
        D_dry = max(abs(rc * _burckhardt_Fx(rc, omega[w], vc) - rho * F) for rc, vc in corners)
        # the road range: the force may follow snow's μ(λ) too (slips here stay below snow's peak 0.06)
        D = max(D_dry, *(abs(rc * _burckhardt_Fx(rc, omega[w], vc, SNOW) - rho * F) for rc, vc in corners))
        r3 = N * c.K * tw[w] - c.fs * omega[w] - rho * F
        rest = abs(N * d["K"] * c.K * tw[w]) + abs(d["fs"] * c.fs * omega[w]) + 0.05 * abs(rho * F) + w3
        assert rs.r[j, 2, w] == pytest.approx(r3, rel=1e-7)
        assert rs.a[j, 2, w] == pytest.approx(rest + D, rel=1e-7)
        assert rs_dry.a[j, 2, w] == pytest.approx(rest + D_dry, rel=1e-7)
        grew.append(D > 1.2 * D_dry)  # where the slip is large, snow's force is far below dry's
        # the slip part dominates: a 1 % radius error is worth tens of N·m at 4 m/s
        assert D > 20.0
    assert any(grew) and not all(grew)


def _perturbed(seed: int, frac: float):
    """True chain/radius within `frac` of the bounds (nominal = reference), and the bounds."""
    rng = np.random.default_rng(seed)
    base = CFG.chain
    delta = ChainParams(**{k: CFG.uncertainty.delta[k] for k in KEYS})
    true = {k: np.array([getattr(base, k) * (1 + frac * getattr(delta, k) * rng.uniform(-1, 1))
                         for _ in WHEELS]) for k in KEYS}
    d_rho = 0.005
    rho = CFG.vehicle.rho * (1 + frac * d_rho * rng.uniform(-1, 1, 4))
    wm = WheelModel(params=base, delta=delta, unstructured=(0.0, 0.0, 0.0))
    ps = dataclasses.replace(PS, wheels={w: wm for w in WHEELS}, delta_rho=d_rho, delta_Fx=0.0,
                             speed_uncertainty=0.01)
    return true, rho, ps


@pytest.fixture(scope="module")
def inside_run():
    true, rho, ps = _perturbed(11, 0.9)
    sim = simulate_chains(4.0, 1000.0, chain=true, rho=rho, seed=5)
    return sim, ps, rho


def test_structured_envelope_contains_the_residual_of_any_vehicle_within_the_bounds(inside_run):
    """LFT property: true parameters inside δ̄, speed error inside δv, w̄ = 0 → |r| ≤ a_structured."""
    (t, u, i, te, ts, sp, yr), ps, _rho = inside_run
    sp_meas = sp + 0.009 * np.sin(2 * np.pi * 0.37 * t)  # |speed error| < δv = 0.01 m/s
    rs = evaluate(make_log(t, u, i, te, ts, sp_meas, yr), ps, CFG)
    m = ~rs.masked
    ratio = np.abs(rs.r) / rs.a_structured
    for k in range(3):
        assert np.max(ratio[:, k, :][m[:, k, :]]) <= 1.0 + 1e-6, f"r{k + 1}"
    # and the envelope is not vacuous: the residuals use a good part of it
    assert np.max(ratio[:, 0, :][m[:, 0, :]]) > 0.2 and np.max(ratio[:, 2, :][m[:, 2, :]]) > 0.2


def test_a_radius_outside_its_bound_leaves_the_r3_envelope(inside_run):
    (t, u, i, te, ts, sp, yr), ps, rho = inside_run
    # the same data diagnosed with a nominal radius 3·δ̄ρ away from the truth
    # on a road declared dry (the road range's own cost in sensitivity is measured in test_field_*)
    ps_wrong = dataclasses.replace(ps, vehicle=dataclasses.replace(ps.vehicle, rho=float(np.mean(rho)) * 1.015))
    dry = dataclasses.replace(CFG, uncertainty=dataclasses.replace(CFG.uncertainty, road=("dry",)))
    rs = evaluate(make_log(t, u, i, te, ts, sp, yr), ps_wrong, dry)
    m = ~rs.masked[:, 2, :]
    assert np.max((np.abs(rs.r[:, 2, :]) / rs.a_structured[:, 2, :])[m]) > 1.5

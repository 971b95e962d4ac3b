"""Identification driver: lift runs (and road drives) → nominal parameters and uncertainty bounds.

Pipeline per wheel (DESIGN §5, issue 4):

1. **Regressions** (:mod:`._regressors`): eq1 → L, R, ke; eq2 with ke → Je, fe, K; eq3 with K → Js,
   fs; every term of an equation filtered by the same Gaussian (σ = 5 ms by default).
2. **Estimator** (``method``): ``ls`` batch least squares over all lift runs (default, the most
   accurate); ``rls`` recursive least squares with forgetting (memory 30 s); ``gradient`` the
   paper's normalized gradient (eq. (11)), Λ = γ·(ΨᵀΨ/n)⁻¹, γ = 100. Recursive estimators start
   from the configured chain and run through the runs in order; their final value is the estimate.
3. **Structured bounds** (paper §V.A): the additive uncertainty of a parameter is the difference
   between its maximum and its mean estimate. Estimates are taken on windows (each run cut into
   ``windows`` pieces, default one per 5 s, 2 to 8) of every run — windows that cannot identify
   the wheel (rest, too little excitation: standard errors over 3× the run limits) are left out,
   with a note, and a parameter's spread uses only the windows that resolve it (standard error
   ≤ half its floor; else three standard errors of the whole estimate), see
   :func:`structured_bounds` — and, for the recursive methods, also along the converged second
   half of the recursive trajectory:
   ``δ̄ = max(|θ̂_w − mean_w θ̂_w|) / θn``, never below ``[uncertainty.floor]`` of the configuration.
4. **Unstructured bounds**: a super-twisting observer per ARR (:mod:`._observer`) with the
   identified nominal model estimates the lumped unknown input d̂k. Gains α = 1.1·F, λ = 1.5·√F
   from the bound F = 2·max|rk|/J on the unknown input (rk the consistent-filter residual of the
   identified model, J = L, Je, Js); the estimate is the 20 ms low-pass of the injection. The
   observers restart (initialized from the filtered signals) on every stretch between gaps and
   their first 0.5 s + 5τ (reaching time and low-pass settling) are dropped.
   ``w̄k = margin·max|d̂k|`` (margin 1.5) over the lift runs and road drives (on road drives, for
   ARR3, max(|d̂3| − a3,structured)+ outside the residual engine's standstill mask: the speed and
   radius part is a3's interval term), and never less than ``margin·max(|rk| − ak,structured)+``
   of the residual engine (:func:`bgfdi_cli.residuals.evaluate`, default differentiator) over the
   same data, so that the calibration data, diagnosed with the written parameters, raise no
   alarm. "max" is the *sustained* peak (:func:`sustained_peak`): the largest level held for the
   alarm persistence time (``persistence_s``, default that of ``diagnose``, 0.2 s; 0 gives the
   plain maximum); and never below the encoder-resolution floor (:func:`quantization_bounds`:
   K·(qe + N·qs) for ARR2, N times that for ARR3). Excursions shorter than the persistence raise
   no alarm by design, and without
   this the lift excitation's voltage steps (a 10 V step, logged as a held sample, is a
   half-sample timing error the differentiator spreads into a 20 ms spike of ~0.2 V in r1 and
   d̂1) would set w̄1 — and blind r1 on the road, where the voltage has no such steps. Logs whose time stamps jitter are resampled onto a uniform grid for
   identification (:func:`bgfdi_cli.logs._uniform.uniform_time_base`, shared with ``diagnose``); the residual engine sees them as ``diagnose`` will.
5. **Road drives** (``--road``): per-wheel rolling radius ρw from small-slip cruise, corrected for
   the slip the identified wheel torque needs (see :func:`_road_radius`), its bound
   δ̄ρw = margin·max deviation of the medians of up to 8 pieces of the data (floor 0.2 %), and the
   speed uncertainty δv = margin·(99.9th percentile of |vw − vw,predicted| over the same samples),
   never below the configured ``sensors.speed_uncertainty``. δ̄ρw holds for the load state of the
   drive; without ``--road`` δ̄ρ = (ρ − ρmin)/ρ of the configuration.

Rejection (:class:`~bgfdi_cli.errors.IdentificationError`, naming file, wheel, parameter and why):
a lift log whose ``speed`` exceeds 0.1 m/s (99th percentile), or whose wheel-side equation leaves
more than 20 % of N·Δθ unexplained on a wheel whose motor turns (RMS speed > 1 rad/s: the wheel is loaded, Fx ≠ 0);
a wheel that no run identifies: in each run, some parameter's relative standard error
(corrected for the filter's noise correlation) exceeds its limit (5 % for L, R, ke, Je, K, Js; 50 %
for fe, fs) or whose estimate is not positive: not enough excitation.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from bgfdi_cli import WHEELS, __version__
from bgfdi_cli.config import CHAIN_KEYS, ChainParams, VehicleConfig
from bgfdi_cli.errors import IdentificationError
from bgfdi_cli.identification._estimators import (
    LSStats,
    _gradient3,
    _gradient4,
    _mean_squares,
    _rls3_cols,
    _rls4_cols,
    _scaled_columns,
    forgetting_factor,
    gradient_batch,
    gradient_gain,
    least_squares_stats,
    rls_batch,
)
from bgfdi_cli.identification._filters import edge, smooth_derivatives
from bgfdi_cli.identification._observer import sto_gains
from bgfdi_cli.identification._regressors import (
    EQ_COLUMNS,
    FilteredSignals,
    LiftRun,
    default_sigma,
    filter_signals,
    kept_samples,
    lift_run_stats,
)
from bgfdi_cli.logs._types import Log
from bgfdi_cli.logs._uniform import uniform_time_base
from bgfdi_cli.params import ParameterSet, WheelModel

METHODS: tuple[str, ...] = ("ls", "rls", "gradient")
#: windows are a few seconds of a run: their identifiability limits are this much wider
WINDOW_SLACK = 3.0

#: relative standard error above which a parameter counts as not identified
#: (a rich 20 s lift run gives 0.03–0.2 %: the limits only catch runs that cannot identify)
MAX_REL_SE: dict[str, float] = {"L": 0.05, "R": 0.05, "ke": 0.05, "Je": 0.05, "fe": 0.5,
                                "K": 0.05, "Js": 0.05, "fs": 0.5}


@dataclass(frozen=True)
class IdentifySettings:
    """Options of one identification (see the module doc for their meaning)."""

    method: str = "ls"
    sigma_s: float | None = None  # Gaussian filter σ [s]; None: default_sigma(dt)
    windows: int | None = None  # windows per run for the structured bounds; None: 1 per 5 s
    margin: float = 1.5  # on w̄, δ̄ρ and δv
    rls_memory_s: float = 30.0
    gradient_gamma: float = 100.0
    sto_tau_s: float = 0.02
    max_lift_speed: float = 0.1  # m/s
    max_unexplained: float = 0.2  # eq3 relative RMS residual on the lift
    persistence_s: float | None = None  # alarm persistence the w̄ are sized for; None: diagnose's default


@dataclass(frozen=True)
class WheelResult:
    """Identification of one wheel.

    params : nominal Θ;  delta : relative bounds δ̄;  rel_se : relative standard errors (LS)
    window_estimates, window_rel_se : ndarray (n_windows, 8) — the window estimates behind δ̄ and
        their relative standard errors
    unstructured : (w̄1 [V], w̄2 [N·m], w̄3 [N·m])
    w_observer, w_residual, w_quantization : the candidates behind w̄ (observer, residual engine,
        encoder resolution)
    rho, delta_rho : road-calibrated rolling radius [m] and its relative bound (None: no road)
    """

    params: ChainParams
    delta: ChainParams
    rel_se: ChainParams
    window_estimates: np.ndarray
    window_rel_se: np.ndarray
    unstructured: tuple[float, float, float]
    w_observer: tuple[float, float, float]
    w_residual: tuple[float, float, float]
    w_quantization: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rho: float | None = None
    delta_rho: float | None = None


@dataclass(frozen=True)
class IdentificationResult:
    """Everything :func:`identify` found, and the traces the report draws.

    traces[wheel] holds: ``trajectory`` (time (m,), theta (m, 8)) of the recursive estimator
    (physical units, scaled by the final ke and K; absent for ``ls``), ``fit`` per equation
    (time, y, ŷ) of the first run, and ``observer`` (time, d̂ (n, 3)) of the first run.
    """

    wheels: dict[str, WheelResult]
    method: str
    sigma_s: float
    sources: tuple[tuple[str, str, str], ...]  # (role, path, sha256)
    speed_uncertainty: float | None
    settings: IdentifySettings
    traces: dict[str, dict[str, Any]] = field(default_factory=dict)
    notes: tuple[str, ...] = ()  # runs left out for a wheel, and why
    persistence_s: float = 0.2  # the alarm persistence the w̄ were sized for [s]
    rate_hz: float | None = None  # sample rate of the runs (w̄ depend on it: diagnose warns on another)

    def to_parameter_set(self, cfg: VehicleConfig, created_utc: str) -> ParameterSet:
        """The parameter file contents (DESIGN §5)."""
        base = ParameterSet.from_config(cfg)
        wheels = {w: WheelModel(params=r.params, delta=r.delta, unstructured=r.unstructured,
                                rho=r.rho, delta_rho=r.delta_rho) for w, r in self.wheels.items()}
        meta = {
            "tool": "bgfdi",
            "version": __version__,
            "method": self.method,
            "filter_sigma_s": float(self.sigma_s),
            "margin": float(self.settings.margin),
            "persistence_s": float(self.persistence_s),
            **({"rate_hz": float(self.rate_hz)} if self.rate_hz else {}),
            "config": cfg.name,
            "created_utc": created_utc,
            "sources": [{"role": role, "path": p, "sha256": h} for role, p, h in self.sources],
        }
        if self.notes:
            meta["notes"] = list(self.notes)
        return dataclasses.replace(
            base, wheels=wheels, meta=meta,
            speed_uncertainty=(self.speed_uncertainty if self.speed_uncertainty is not None
                               else base.speed_uncertainty),
        )


# ----------------------------------------------------------------------------------------------
# chain solving


def _chain_from_eqs(t1: np.ndarray, t2: np.ndarray, t3: np.ndarray) -> np.ndarray:
    """Θ (…, 8) from eq1 [L, R, ke], eq2 [Je/ke, fe/ke, K/ke, c2], eq3 [Js/K, fs/K, c3] (…, p)."""
    ke = t1[..., 2]
    K = t2[..., 2] * ke
    return np.stack([t1[..., 0], t1[..., 1], ke, t2[..., 0] * ke, t2[..., 1] * ke, K,
                     t3[..., 0] * K, t3[..., 1] * K], axis=-1)


def _columns(regs: Sequence[LiftRun], eq: int, j: int) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """The columns of Ψ (contiguous, (m,) each) and Υ of eq for wheel j over the runs, in order."""
    p = len(EQ_COLUMNS[eq])
    if len(regs) == 1:
        r = regs[0]
        return (tuple(np.ascontiguousarray(r.column(eq, c, j)) for c in range(p)),
                np.ascontiguousarray(r.lhs(eq, j)))
    cols = tuple(np.concatenate([r.column(eq, c, j) for r in regs]) for c in range(p))
    return cols, np.concatenate([r.lhs(eq, j) for r in regs])


def _ls_chain(stats: Sequence[LSStats], corr: float) -> tuple[np.ndarray, np.ndarray, list]:
    """LS of eq1..eq3 from their statistics → (Θ (8,), relative SE (8,), fits of eq1..eq3)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        fits = [least_squares_stats(stats[eq], corr) for eq in range(3)]
        return _rel_chain(fits)


def _rel_chain(fits: list) -> tuple[np.ndarray, np.ndarray, list]:
    """Θ, relative SE (the ratios' relative variances add in products, first order), fits."""
    theta = _chain_from_eqs(fits[0].theta, fits[1].theta, fits[2].theta)
    r1 = np.abs(fits[0].se / np.where(fits[0].theta != 0, fits[0].theta, np.inf))
    r2 = np.abs(fits[1].se / np.where(fits[1].theta != 0, fits[1].theta, np.inf))
    r3 = np.abs(fits[2].se / np.where(fits[2].theta != 0, fits[2].theta, np.inf))
    rke, rK = r1[2], np.hypot(r2[2], r1[2])
    rel = np.array([r1[0], r1[1], rke, np.hypot(r2[0], rke), np.hypot(r2[1], rke), rK,
                    np.hypot(r3[0], rK), np.hypot(r3[1], rK)])
    return theta, rel, fits


def _init_ratios(p: ChainParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (np.array([p.L, p.R, p.ke, 0.0]), np.array([p.Je / p.ke, p.fe / p.ke, p.K / p.ke, 0.0]),
            np.array([p.Js / p.K, p.fs / p.K, 0.0]))


def _recursive_eq_cols(cols: tuple[np.ndarray, ...], y: np.ndarray, theta0: np.ndarray, method: str,
                       dt: float, st: IdentifySettings) -> tuple[np.ndarray, np.ndarray]:
    """The recursive estimator on one equation, columns c of Ψ RMS-normalized (c / s): returns
    (trajectory (p, n) in normalized coordinates, s (p,)); trajectory / s[:, None] is the estimate.

    The same operations as :func:`rls_batch` / :func:`gradient_batch` on ``psi / s`` with
    ``s = sqrt(mean(psi², axis=0))`` of the stacked Ψ (bit for bit), without stacking it for RLS."""
    p = len(cols)
    ms = np.empty(p)
    _mean_squares(cols, ms)
    scale = np.sqrt(ms)
    scale = np.where(scale > 0, scale, 1.0)
    th0 = theta0 * scale
    out = np.empty((p, y.shape[0]))  # parameter-major: the callers read it by parameter
    if method == "rls":
        P0 = np.eye(p) * 1e3 * np.mean(y * y)
        lam = forgetting_factor(dt, st.rls_memory_s)
        if p == 4:
            _rls4_cols(cols[0], cols[1], cols[2], cols[3], scale, y, th0, P0, lam, out)
        elif p == 3:
            _rls3_cols(cols[0], cols[1], cols[2], scale, y, th0, P0, lam, out)
        else:
            A = np.empty((y.shape[0], p))
            _scaled_columns(cols, scale, A)
            out = rls_batch(A, y, th0, P0, lam)[0].T
    else:
        A = np.empty((y.shape[0], p))
        _scaled_columns(cols, scale, A)
        Lam = gradient_gain(A, st.gradient_gamma)
        if p == 4:
            _gradient4(A, y, th0, dt, Lam, out)
        elif p == 3:
            _gradient3(A, y, th0, dt, Lam, out)
        else:
            out = gradient_batch(A, y, th0, dt, Lam, 1).T
    return out, scale


#: fewest samples a window asked for with ``windows`` may hold (each fits up to 4 parameters)
MIN_WINDOW_SAMPLES = 50


def _windows(n_samples: int, dt: float, windows: int | None, path: str | None = None) -> int:
    if windows is not None:
        if n_samples < MIN_WINDOW_SAMPLES * int(windows):
            raise IdentificationError(f"--windows {windows} leaves fewer than {MIN_WINDOW_SAMPLES} samples "
                                      f"per window ({n_samples} usable samples in the run); ask for at most "
                                      f"{max(n_samples // MIN_WINDOW_SAMPLES, 1)}", path)
        return max(int(windows), 1)
    return int(np.clip(round(n_samples * dt / 5.0), 2, 8))


# ----------------------------------------------------------------------------------------------
# unstructured bounds


def observer_estimates(log: Log, ps: ParameterSet, sigma_s: float, tau_s: float,
                       rho: np.ndarray | None = None,
                       filtered: FilteredSignals | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Super-twisting estimates of the unknown inputs d̂1 [V], d̂2, d̂3 [N·m] of every wheel.

    Returns (d̂ shape (n, 3, 4), keep mask shape (n,) of samples away from edges and gaps). The
    known parts of the dynamics use the filtered signals (σ = ``sigma_s``); the observers track the
    raw measured current, motor angle and wheel angle. ARR3 includes ρ·Fx when the log has
    ``speed`` (road drive).
    """
    from bgfdi_cli.residuals import tire_force, wheel_ground_speed

    dt = log.dt
    N = float(ps.vehicle.N)
    f = filtered if filtered is not None else filter_signals(log, sigma_s, N)
    tw = f.tw0  # (4, n)
    rho_w = ps.rho() if rho is None else rho
    fx = np.zeros_like(tw)
    if log.speed is not None:
        # non-finite speed (outside the vehicle topic's span) counts as 0 here: the residual
        # engine masks those samples of r3, and so does the w̄3 computation
        vw = wheel_ground_speed(np.nan_to_num(log.speed), None if log.yaw_rate is None
                                else np.nan_to_num(log.yaw_rate), ps.vehicle.track)
        vw, = smooth_derivatives(np.ascontiguousarray(vw.T), dt, sigma_s, (0,), axis=-1)
        fx = tire_force(f.s1.T, vw.T, rho_w, ps.vehicle.Fz, ps.tire).T
    keep = kept_samples(np.asarray(log.valid, dtype=bool), edge(dt, sigma_s))
    # contiguous stretches of kept samples [b0, b1)
    edges_ = np.flatnonzero(np.diff(np.concatenate([[0], keep.astype(np.int8), [0]])))
    segments = [(int(b0), int(b1)) for b0, b1 in zip(edges_[::2], edges_[1::2], strict=True)]
    seg = np.array(segments, dtype=np.int64).reshape(-1, 2)
    d = np.zeros((3, 4, log.n)).transpose(2, 0, 1)  # each wheel's columns contiguous
    sig = tuple(np.asarray(x, dtype=float) for x in (log.voltage, log.current, log.motor_angle,
                                                     log.wheel_angle))
    any_keep = bool(keep.any())

    def wheel(j: int) -> None:
        p = np.array([float(ps.nominal(k)[j]) for k in CHAIN_KEYS])
        L, R, ke, Je, fe, K, Js, fs = p
        rfx = np.ascontiguousarray(rho_w[j] * fx[j])
        # peaks of the consistent-filter residuals of the nominal model (DESIGN §3): they bound
        # the unknown input
        peaks = _residual_peaks(f.u0[j], f.i0[j], f.i1[j], f.e1[j], f.e2[j], f.s1[j], f.s2[j],
                                tw[j], rfx, keep, p, N)
        gains = np.zeros((3, 2))
        for k, J in enumerate((L, Je, Js)):
            # bound F for the gains (α = 1.1·F, λ = 1.5·√F), from the peak of the residual
            F = 2.0 * float(peaks[k]) / J if any_keep else 1.0
            gains[k] = sto_gains(F)
        _wheel_observers(*sig, j, f.e1[j], f.s1[j], rfx, seg, p, N, gains, dt, tau_s, 4, d)

    # the wheels' observers release the GIL: two at a time
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(wheel, range(4)))
    # the observers start at each segment's first sample: drop their transient. The injection
    # reaches the unknown input within (max|d|/J)/α ≤ 1/2.2 s (α = 1.1·F, F = 2·max|d|/J), then
    # the low-pass settles in 5τ
    settle = int(np.ceil((0.5 + 5 * tau_s) / dt))
    for b0, b1 in segments:
        keep[b0:min(b0 + settle, b1)] = False
    return d, keep


@njit(cache=True, nogil=True)
def _residual_peaks(u0: np.ndarray, i0: np.ndarray, i1: np.ndarray, e1: np.ndarray,
                    e2: np.ndarray, s1: np.ndarray, s2: np.ndarray, tw: np.ndarray,
                    rfx: np.ndarray, keep: np.ndarray, p: np.ndarray, N: float) -> np.ndarray:
    """max over kept samples of |r1|, |r2|, |r3|, the nominal-model residuals of the filtered
    signals (shape (3,); 0 without kept samples, NaN if one is NaN), p = CHAIN_KEYS values:

        r1 = u − ke·θ̇e − L·i' − R·i,  r2 = ke·i − K·Δθ − Je·θ̈e − fe·θ̇e,
        r3 = N·K·Δθ − ρ·Fx − Js·θ̈s − fs·θ̇s"""
    L, R, ke, Je, fe, K, Js, fs = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
    NK = N * K
    out = np.zeros(3)
    for k in range(u0.shape[0]):
        if not keep[k]:
            continue
        r = (abs(u0[k] - ke * e1[k] - L * i1[k] - R * i0[k]),
             abs(ke * i0[k] - K * tw[k] - Je * e2[k] - fe * e1[k]),
             abs(NK * tw[k] - rfx[k] - Js * s2[k] - fs * s1[k]))
        for m in range(3):
            v = r[m]
            if v > out[m] or v != v:  # NaN sticks, as in np.max
                out[m] = v
    return out


@njit(cache=True, nogil=True)
def _wheel_observers(u: np.ndarray, i: np.ndarray, te: np.ndarray, ts: np.ndarray, j: int,
                     e1: np.ndarray, s1: np.ndarray, rfx: np.ndarray, seg: np.ndarray,
                     p: np.ndarray, N: float, gains: np.ndarray, h: float, tau: float,
                     substeps: int, d: np.ndarray) -> None:
    """The three observers of wheel ``j`` over every segment [seg[q, 0], seg[q, 1]) of kept
    samples (restarting at each), writing d̂ into d[:, :, j] (d shape (n, 3, 4)). u, i, te, ts
    raw signals (n, 4); e1, s1 filtered speeds, rfx = ρ·Fx (n,); gains[k] = (λ, α) of ARR k+1.

    Known inputs from the raw measurements (Δθ = θe − N·θs): a1 = (u − ke·θ̇e_f)/L,
    a2 = (ke·i − K·Δθ)/Je, a3 = (N·K·Δθ − ρ·Fx)/Js. The motor current is tracked absolute, the
    angles shifted to 0 at each segment's start (only their rate enters)."""
    L, R, ke, Je, fe, K, Js, fs = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
    NK = N * K
    beta = h / tau
    bl = min(beta, 1.0)
    c1, c2, c3 = -R / L, -fe / Je, -fs / Js
    lam1, al1 = gains[0, 0], gains[0, 1]
    lam2, al2 = gains[1, 0], gains[1, 1]
    lam3, al3 = gains[2, 0], gains[2, 1]
    hs = h / substeps
    # x / substeps is x · (1 / substeps) exactly when substeps is a power of 2 (no division)
    pow2 = substeps > 0 and (substeps & (substeps - 1)) == 0
    inv = 1.0 / substeps
    # the three observers of _sto1_update / _sto2_update (state in registers), their sub-steps
    # interleaved so that the three dependency chains overlap; every operation as there
    for q in range(seg.shape[0]):
        b0, b1 = seg[q, 0], seg[q, 1]
        xh, z, d1 = i[b0, j], 0.0, 0.0
        y1, y2, d2 = 0.0, e1[b0], 0.0
        w1, w2, d3 = 0.0, s1[b0], 0.0
        te0, ts0 = te[b0, j], ts[b0, j]
        for k in range(b0, b1):
            kp = k - 1 if k > b0 else b0
            tw_raw = te[k, j] - N * ts[k, j]
            a1 = (u[k, j] - ke * e1[k]) / L
            a2 = (ke * i[k, j] - K * tw_raw) / Je
            a3 = (NK * tw_raw - rfx[k]) / Js
            xp, xk = i[kp, j], i[k, j]
            ep, ek = te[kp, j] - te0, te[k, j] - te0
            sp, sk = ts[kp, j] - ts0, ts[k, j] - ts0
            inj2 = 0.0
            inj3 = 0.0
            for m in range(substeps):
                if pow2:
                    ea = xp + (xk - xp) * (m + 1) * inv - xh
                    eb = ep + (ek - ep) * (m + 1) * inv - y1
                    ec = sp + (sk - sp) * (m + 1) * inv - w1
                else:
                    ea = xp + (xk - xp) * (m + 1) / substeps - xh
                    eb = ep + (ek - ep) * (m + 1) / substeps - y1
                    ec = sp + (sk - sp) * (m + 1) / substeps - w1
                sa = 1.0 if ea > 0 else (-1.0 if ea < 0 else 0.0)
                sb = 1.0 if eb > 0 else (-1.0 if eb < 0 else 0.0)
                sc = 1.0 if ec > 0 else (-1.0 if ec < 0 else 0.0)
                xh += hs * (a1 + c1 * xh + lam1 * np.sqrt(abs(ea)) * sa + z)
                z += hs * al1 * sa
                ib = al2 * sb
                y1 += hs * (y2 + lam2 * np.sqrt(abs(eb)) * sb)
                y2 += hs * (a2 + c2 * y2 + ib)
                inj2 += ib
                ic = al3 * sc
                w1 += hs * (w2 + lam3 * np.sqrt(abs(ec)) * sc)
                w2 += hs * (a3 + c3 * w2 + ic)
                inj3 += ic
            d1 += bl * (z - d1)
            if pow2:
                d2 += bl * (inj2 * inv - d2)
                d3 += bl * (inj3 * inv - d3)
            else:
                d2 += bl * (inj2 / substeps - d2)
                d3 += bl * (inj3 / substeps - d3)
            d[k, 0, j] = L * d1
            d[k, 1, j] = Je * d2
            d[k, 2, j] = Js * d3


# ----------------------------------------------------------------------------------------------
# checks


def _check_lift(log: Log, regs: LiftRun, st: IdentifySettings) -> None:
    path = log.provenance.path
    v = log.speed
    if v is not None:
        # 99th percentile: a lone speed spike (GNSS glitch) does not make a run a road drive
        vmax = float(np.nanpercentile(np.abs(v), 99)) if np.isfinite(v).any() else 0.0
        if vmax > st.max_lift_speed:
            raise IdentificationError(
                f"speed reaches {vmax:.2f} m/s: not a lift run (the wheels must be off the ground, "
                f"Fx = 0); pass road drives with --road", path)
    for j, w in enumerate(WHEELS):
        if not _excited(regs, j):  # a motor at rest: nothing to check (nor to identify)
            continue
        fit = least_squares_stats(regs.eq3[j], regs.corr_samples)
        if fit.rms_y == 0.0:
            continue
        ratio = fit.rms_residual / fit.rms_y
        if ratio > st.max_unexplained:
            raise IdentificationError(
                f"wheel {w}: the wheel-side equation N·K·Δθ = Js·θ̈s + fs·θ̇s leaves "
                f"{100 * ratio:.0f} % of the shaft torque unexplained: the wheel is loaded "
                f"(on the ground or braked, Fx ≠ 0), not free on a lift", path)


def _excited(regs: LiftRun, j: int) -> bool:
    """Whether wheel j's motor turns in this run: RMS filtered motor speed above 1 rad/s."""
    e1 = regs.column(0, 2, j)
    return bool(np.sqrt(np.mean(e1 * e1)) > 1.0)


def _identifiability_problem(w: str, theta: np.ndarray, rel: np.ndarray,
                             slack: float = 1.0) -> str | None:
    """Why wheel ``w``'s run cannot identify a parameter (limits × ``slack``), or None."""
    for k, key in enumerate(CHAIN_KEYS):
        if not np.isfinite(theta[k]) or theta[k] <= 0:
            return (f"wheel {w}: parameter {key} is not identifiable (estimate {theta[k]:.3g} ≤ 0): "
                    f"not enough excitation of {_WHY[key]}")
        limit = slack * MAX_REL_SE[key]
        if not np.isfinite(rel[k]):  # a singular regression: nothing in the run moves this term
            return (f"wheel {w}: parameter {key} is not identifiable: the run has no "
                    f"{_WHY[key]} to identify it from (is this wheel's motor driven in the run?)")
        if rel[k] > limit:
            return (f"wheel {w}: parameter {key} is not identifiable: relative standard error "
                    f"{100 * rel[k]:.1f} % > {100 * limit:.0f} % (not enough excitation "
                    f"of {_WHY[key]})")
    return None


_WHY = {"L": "di/dt", "R": "current", "ke": "motor speed", "Je": "motor acceleration",
        "fe": "motor speed", "K": "shaft twist", "Js": "wheel acceleration", "fs": "wheel speed"}


# ----------------------------------------------------------------------------------------------
# road


def _road_radius(logs: Sequence[Log], ps: ParameterSet, sigma_s: float, cfg: VehicleConfig,
                 margin: float, filt: dict[int, FilteredSignals]) -> tuple[np.ndarray, np.ndarray, float]:
    """Per-wheel rolling radius ρw [m], its relative bound, and δv [m/s] from road drives.

    On cruise samples (|vw| > 1 m/s, |θ̇s| > 1 rad/s) the tire force is taken from the identified
    wheel-side equation, ρ·Fx = N·K·Δθ − Js·θ̈s − fs·θ̇s, and the slip it needs from the linear
    part of the Burckhardt curve, λ = Fx/(Fz·(c1·c2 − c3)); samples with |λ| < 0.005 give
    ρ = vw/(θ̇s·(1 − λ)) (λ ≥ 0) or vw·(1 + λ)/θ̇s (λ < 0), exact inverses of the slip definition.
    """
    from bgfdi_cli.residuals import wheel_ground_speed

    ratios: list[list[np.ndarray]] = [[] for _ in WHEELS]
    vws: list[list[np.ndarray]] = [[] for _ in WHEELS]
    oms: list[list[np.ndarray]] = [[] for _ in WHEELS]
    lams: list[list[np.ndarray]] = [[] for _ in WHEELS]
    N = float(ps.vehicle.N)
    K, Js, fs = ps.nominal("K"), ps.nominal("Js"), ps.nominal("fs")
    tire = ps.tire
    stiff = ps.vehicle.Fz * (tire.c1 * tire.c2 - tire.c3)  # N per unit slip, near λ = 0
    for log in logs:
        path = log.provenance.path
        if log.speed is None:
            raise IdentificationError("road drive without a speed signal: cannot calibrate the "
                                      "rolling radius nor the speed uncertainty", path)
        dt = log.dt
        f = filt[id(log)]
        tw0, s1, s2 = f.tw0.T, f.s1.T, f.s2.T  # (n, 4) views
        vw = wheel_ground_speed(np.nan_to_num(log.speed), None if log.yaw_rate is None
                                else np.nan_to_num(log.yaw_rate), ps.vehicle.track)
        vw, = smooth_derivatives(vw, dt, sigma_s, (0,))
        rho_fx = N * K * tw0 - Js * s2 - fs * s1  # ρ·Fx [N·m], ARR3 with Fx unknown
        lam = rho_fx / ps.rho() / stiff
        keep = kept_samples(np.asarray(log.valid, dtype=bool) & np.isfinite(log.speed),
                            edge(dt, sigma_s))
        for j, w in enumerate(WHEELS):
            sel = keep & (np.abs(vw[:, j]) > 1.0) & (np.abs(s1[:, j]) > 1.0) & (np.abs(lam[:, j]) < 0.005)
            if sel.sum() < 100:
                raise IdentificationError(f"wheel {w}: fewer than 100 samples of cruise above 1 m/s "
                                          "with small slip: cannot calibrate the rolling radius", path)
            lj, vj, oj = lam[sel, j], vw[sel, j], s1[sel, j]
            ratios[j].append(np.where(lj >= 0, vj / (oj * (1.0 - lj)), vj * (1.0 + lj) / oj))
            vws[j].append(vj)
            oms[j].append(oj)
            lams[j].append(lj)
    rho = np.empty(4)
    drho = np.empty(4)
    dv = cfg.sensors.speed_uncertainty
    for j in range(4):
        allr = np.concatenate(ratios[j])
        rho[j] = float(np.median(allr))
        parts = np.array_split(allr, min(8, max(2, allr.size // 500)))
        dev = max(abs(float(np.median(p)) - rho[j]) for p in parts)
        drho[j] = max(margin * dev / rho[j], 0.002)
        lj, oj, vj = np.concatenate(lams[j]), np.concatenate(oms[j]), np.concatenate(vws[j])
        pred = np.where(lj >= 0, rho[j] * oj * (1.0 - lj), rho[j] * oj / (1.0 + lj))  # vw from ρ, λ
        dv = max(dv, margin * float(np.quantile(np.abs(vj - pred), 0.999)))
    return rho, drho, dv


# ----------------------------------------------------------------------------------------------


#: plausible road-calibrated radii: RHO_BAND[0]·rho_min ≤ ρ ≤ RHO_BAND[1]·rho of the configuration
RHO_BAND = (0.5, 2.0)


def _check_radius(rho: np.ndarray, cfg: VehicleConfig, road_logs: Sequence[Log]) -> None:
    """A radius ≤ 0 or far from the configuration's comes from a speed signal whose sign, unit or
    scale does not match the wheels' (e.g. km/h, or reversed): refuse it rather than write it."""
    lo, hi = RHO_BAND[0] * cfg.vehicle.rho_min, RHO_BAND[1] * cfg.vehicle.rho
    names = ", ".join(str(lg.provenance.path) for lg in road_logs)
    for j, w in enumerate(WHEELS):
        r = float(rho[j])
        if not (np.isfinite(r) and lo <= r <= hi):
            raise IdentificationError(
                f"wheel {w}: the road drive(s) give a rolling radius rho = {r:.6g} m, outside the plausible "
                f"{lo:.4g} to {hi:.4g} m ({RHO_BAND[0]:g}·rho_min to {RHO_BAND[1]:g}·rho of the configuration): "
                "is the speed signal's sign, unit or scale inconsistent with the wheel encoders?",
                names)


def identify(lift_logs: Sequence[Log], cfg: VehicleConfig, settings: IdentifySettings | None = None,
             road_logs: Sequence[Log] = ()) -> IdentificationResult:
    """Identify every wheel's chain and its uncertainty bounds from lift runs (and road drives).

    Parameters
    ----------
    lift_logs : sequence of Log — calibration runs on the lift (Fx = 0), signals (n, 4)
    cfg : VehicleConfig — gear ratio N, floors of δ̄, defaults
    settings : IdentifySettings
    road_logs : sequence of Log — healthy road drives with ``speed`` (optional)

    Raises
    ------
    IdentificationError — see the module doc. A run that does not identify some wheel (e.g. a
    calibration that excites one motor per run) is left out for that wheel only, with a note in
    ``result.notes``; the error is raised when no run identifies a wheel.
    """
    st = settings or IdentifySettings()
    if st.method not in METHODS:
        raise IdentificationError(f"unknown method {st.method!r} (one of {', '.join(METHODS)})")
    if not lift_logs:
        raise IdentificationError("no lift run given")
    # the residual engine sees the logs as diagnose will; the identification a uniform time base
    lift_raw = [_sanitize(log) for log in lift_logs]
    road_raw = [_sanitize(log) for log in road_logs]
    lift_logs = [uniform_time_base(log) for log in lift_raw]
    road_logs = [uniform_time_base(log) for log in road_raw]
    dt = lift_logs[0].dt
    sigma = st.sigma_s if st.sigma_s is not None else default_sigma(dt)
    N = cfg.vehicle.N
    for log in lift_logs:  # a filter wider than the run: say so before paying for the filtering
        if log.n < 20 * edge(dt, sigma):
            raise IdentificationError(f"filter σ = {sigma * 1e3:g} ms needs at least {20 * edge(dt, sigma)} "
                                      f"samples, the run has {log.n}: the run is too short for this filter",
                                      log.provenance.path)
    filt = {id(log): filter_signals(log, sigma, N) for log in (*lift_logs, *road_logs)
            if abs(log.dt - dt) <= 1e-3 * dt}
    regs: list[LiftRun] = []
    for log in lift_logs:
        path = log.provenance.path
        if abs(log.dt - dt) > 1e-3 * dt:
            raise IdentificationError(f"sample period {log.dt:g} s differs from the first run's "
                                      f"{dt:g} s", path)
        r = lift_run_stats(log, N, sigma, filt[id(log)],
                           lambda m, path=path: _windows(m, dt, st.windows, path))
        if r.m < 20 * edge(dt, sigma):
            raise IdentificationError(f"only {r.m} usable samples after trimming the filter edges "
                                      "and gaps: the run is too short", path)
        _check_lift(log, r, st)
        regs.append(r)
    for log in road_logs:
        if id(log) not in filt:
            raise IdentificationError(f"sample period {log.dt:g} s differs from the first lift "
                                      f"run's {dt:g} s", log.provenance.path)

    floor = cfg.uncertainty.floor
    init = _init_ratios(cfg.chain)
    corr = regs[0].corr_samples
    wheels: dict[str, WheelResult] = {}
    traces: dict[str, dict[str, Any]] = {}
    notes: list[str] = []
    found: dict[str, tuple] = {}  # per wheel: runs used, LS estimate, rel. SE, fits, windows
    for j, w in enumerate(WHEELS):
        # sufficient statistics per window of every run; runs and the whole data are their sums
        win_all = [r.windows[j] for r in regs]  # [run][window][eq]
        # runs that identify this wheel; the others are left out for it, with a note
        use: list[int] = []
        problems: list[tuple[str, str]] = []
        for ri, (wr, log) in enumerate(zip(win_all, lift_logs, strict=True)):
            rs = [sum((ws[eq] for ws in wr[1:]), wr[0][eq]) for eq in range(3)]
            th_run, rel_run, _ = _ls_chain(rs, corr)
            why = _identifiability_problem(w, th_run, rel_run)
            if why is None:
                use.append(ri)
            else:
                problems.append((log.provenance.path, why))
        if not use:
            path, why = problems[0]
            raise IdentificationError(why + ("" if len(problems) == 1 else
                                             f" (and in the {len(problems) - 1} other run(s))"), path)
        for path, why in problems:
            notes.append(f"{path}: {why}: run left out for wheel {w}")
        win_stats = [win_all[ri] for ri in use]
        regs_w = [regs[ri] for ri in use]
        all_stats = [sum((ws[eq] for wr in win_stats for ws in wr), LSStats.zero(win_stats[0][0][eq]))
                     for eq in range(3)]
        theta_ls, rel, fits = _ls_chain(all_stats, corr)
        if (why := _identifiability_problem(w, theta_ls, rel)) is not None:  # cannot happen
            raise IdentificationError(why, lift_logs[use[0]].provenance.path)
        # window estimates (paper: max − mean)
        wins, wins_rel, skipped = [], [], 0
        for wr in win_stats:
            for ws in wr:
                th_w, rel_w, _ = _ls_chain(ws, corr)
                # a window of rest (or too little excitation) says nothing about the spread
                if _identifiability_problem(w, th_w, rel_w, slack=WINDOW_SLACK) is None:
                    wins.append(th_w)
                    wins_rel.append(rel_w)
                else:
                    skipped += 1
        if skipped:
            notes.append(f"wheel {w}: {skipped} of {skipped + len(wins)} windows without enough "
                         "excitation left out of the structured bounds")
        wins_a = np.array(wins).reshape(-1, 8)
        wins_rel_a = np.array(wins_rel).reshape(-1, 8)
        found[w] = (regs_w, theta_ls, rel, fits, wins_a, wins_rel_a)
    floors = np.array([floor[k] for k in CHAIN_KEYS])

    def recursive(j: int) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """Wheel j's recursive estimate, its structured bounds and trajectory trace."""
        regs_w, theta_ls, rel, fits, wins_a, wins_rel_a = found[WHEELS[j]]
        (T1, S1), (T2, S2), (T3, S3) = (
            _recursive_eq_cols(*_columns(regs_w, eq, j), init[eq], st.method, dt, st) for eq in range(3))
        n_tr = T1.shape[1]
        # physical trajectories with the final ke and K (the ratios converge individually):
        # [L, R, ke, (Je, fe, K)/ke · ke_f, (Js, fs)/K · K_f], only for the rows needed
        ke_f = T1[2, -1] / S1[2]
        K_f = T2[2, -1] / S2[2] * ke_f

        def phys(rows: slice) -> np.ndarray:
            # column-major: structured_bounds reduces it column by column
            h = len(range(*rows.indices(n_tr)))
            out = np.empty((h, 8), order="F")
            for c in range(3):
                np.divide(T1[c, rows], S1[c], out=out[:, c])
                np.multiply(np.divide(T2[c, rows], S2[c], out=out[:, 3 + c]), ke_f, out=out[:, 3 + c])
            for c in range(2):
                np.multiply(np.divide(T3[c, rows], S3[c], out=out[:, 6 + c]), K_f, out=out[:, 6 + c])
            return out

        theta = phys(slice(n_tr - 1, n_tr))[0]
        offsets = np.cumsum([0.0] + [r.time[-1] - r.time[0] + dt for r in regs_w[:-1]])
        tt = np.concatenate([r.time - r.time[0] + o for r, o in zip(regs_w, offsets, strict=True)])
        step = max(1, n_tr // 4000)
        traj_trace = (tt[::step], phys(slice(None, None, step)))
        delta = structured_bounds(theta, rel, wins_a, wins_rel_a, phys(slice(n_tr // 2, None)), floors)
        return theta, delta, traj_trace

    # the recursive estimators (4 wheels × 3 equations, compiled, GIL released) on two threads
    rec: dict[int, tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]] = {}
    if st.method != "ls":
        with ThreadPoolExecutor(2) as pool:
            rec = dict(enumerate(pool.map(recursive, range(4))))
    for j, w in enumerate(WHEELS):
        regs_w, theta_ls, rel, fits, wins_a, wins_rel_a = found[w]
        trace: dict[str, Any] = {}
        if st.method == "ls":
            theta = theta_ls
            delta = structured_bounds(theta, rel, wins_a, wins_rel_a, None, floors)
        else:
            theta, delta, trace["trajectory"] = rec[j]
        # fits of the first run used (for the report)
        r0 = regs_w[0]
        step = max(1, r0.m // 4000)
        rows = slice(None, None, step)
        trace["fit"] = [(r0.time[rows], r0.lhs(eq, j)[rows], r0.psi(eq, j, rows) @ fits[eq].theta)
                        for eq in range(3)]
        traces[w] = trace
        wheels[w] = WheelResult(
            params=ChainParams.from_array(theta), delta=ChainParams.from_array(delta),
            rel_se=ChainParams.from_array(rel), window_estimates=wins_a, window_rel_se=wins_rel_a,
            unstructured=(0.0, 0.0, 0.0), w_observer=(0.0, 0.0, 0.0), w_residual=(0.0, 0.0, 0.0))

    # road: rolling radius and speed uncertainty
    ps0 = _param_set(cfg, wheels)
    dv = None
    if road_logs:
        rho, drho, dv = _road_radius(road_logs, ps0, sigma, cfg, st.margin, filt)
        _check_radius(rho, cfg, road_logs)
        wheels = {w: dataclasses.replace(wheels[w], rho=float(rho[j]), delta_rho=float(drho[j]))
                  for j, w in enumerate(WHEELS)}
        ps0 = _param_set(cfg, wheels, dv)

    # unstructured bounds: observer and residual-engine candidates over all calibration data
    from bgfdi_cli.residuals import evaluate

    all_logs = list(lift_logs) + list(road_logs)
    raw_logs = list(lift_raw) + list(road_raw)
    if st.persistence_s is not None:
        persistence = float(st.persistence_s)
    else:
        from bgfdi_cli.diagnosis import DiagnoseSettings

        persistence = float(DiagnoseSettings().persistence_s)
    ps_zero = _param_set(cfg, wheels, dv, w=np.zeros((4, 3)))
    w_obs = np.zeros((4, 3))
    w_res = np.zeros((4, 3))
    for li, (log, raw) in enumerate(zip(all_logs, raw_logs, strict=True)):
        # the residual engine and the observers are independent: the engine on a thread of its
        # own while the observers run (both release the GIL in their compiled passes; the
        # serial parts of one fill the other's idle core). An engine error is raised first, as
        # when they ran in sequence.
        with ThreadPoolExecutor(1) as engine:
            fut = engine.submit(evaluate, raw, ps_zero, None, cfg)
            try:
                d, keep = observer_estimates(log, ps0, sigma, st.sto_tau_s, filtered=filt[id(log)])
                # a lift run's observer peak needs nothing of the engine: while it still runs
                lift_peak = (_observer_peak(d, keep, None, None, _window(log, persistence))
                             if log.speed is None and keep.any() else None)
            except BaseException:
                fut.result()
                raise
            rs = fut.result()
        # sustained peak of the excess |r| − a_structured (masked or unavailable: never alarms)
        peak = _excess_peak(rs.r, rs.a_structured, rs.masked, _window(raw, persistence))
        w_res = np.maximum(w_res, st.margin * np.clip(np.nan_to_num(peak, neginf=0.0), 0.0, None).T)
        a3 = m3 = None
        if log.speed is not None:
            # road: the speed-measurement and radius part of ARR3 is the a3 structured term
            # (interval over ρ ± δ̄ρ, v ± δv): w̄3 bounds what is left, outside standstill
            a3 = np.nan_to_num(rs.a_structured[:, 2, :])
            m3 = rs.masked[:, 2, :]
            if raw is not log:  # resampled: bring the engine's a3 and mask onto the uniform grid
                a3 = np.stack([np.interp(log.time, raw.time, a3[:, j]) for j in range(4)], axis=1)
                near = np.clip(np.searchsorted(raw.time, log.time), 0, raw.n - 1)
                m3 = m3[near] | m3[np.maximum(near - 1, 0)]
        if keep.any():
            peak = lift_peak if lift_peak is not None else _observer_peak(d, keep, a3, m3,
                                                                          _window(log, persistence))
            w_obs = np.maximum(w_obs, st.margin * np.clip(np.nan_to_num(peak, neginf=0.0), 0.0, None).T)
        if li == 0:
            stp = max(1, log.n // 4000)
            kept = np.flatnonzero(keep)[::stp]
            for j, w in enumerate(WHEELS):
                traces[w]["observer"] = (log.time[kept], d[kept, :, j])
    w_q = quantization_bounds(ps0, cfg)
    wbar = np.maximum(np.maximum(w_obs, w_res), w_q)
    wheels = {w: dataclasses.replace(wheels[w], unstructured=tuple(float(x) for x in wbar[j]),
                                     w_observer=tuple(float(x) for x in w_obs[j]),
                                     w_residual=tuple(float(x) for x in w_res[j]),
                                     w_quantization=tuple(float(x) for x in w_q[j]))
              for j, w in enumerate(WHEELS)}
    sources = tuple(("lift", log.provenance.path, log.provenance.sha256) for log in lift_logs) + \
        tuple(("road", log.provenance.path, log.provenance.sha256) for log in road_logs)
    return IdentificationResult(wheels=wheels, method=st.method, sigma_s=sigma, sources=sources,
                                speed_uncertainty=dv, settings=st, traces=traces,
                                notes=tuple(notes), persistence_s=persistence,
                                rate_hz=round(1.0 / dt, 9))


def quantization_bounds(ps: ParameterSet, cfg: VehicleConfig) -> np.ndarray:
    """Encoder-resolution floor of w̄, shape (4, 3) [V, N·m, N·m].

    The twist Δθ = θe − N·θs is the difference of two quantized angles, so its error spans up to
    qe + N·qs (q = 2π/counts per rev). Where the angles change slowly against the sample rate (a
    steady cruise) that error is slow too — a drifting sawtooth no differentiator filters out —
    and it enters ARR2 as K·Δθ and ARR3 as N·K·Δθ: w̄2 ≥ K·(qe + N·qs), w̄3 ≥ N·K·(qe + N·qs).
    (Lift runs, whose speeds keep changing, do not show it; road cruise does.) ARR1 sees the
    angles only differentiated: no floor.
    """
    N = float(ps.vehicle.N)
    qe = 2 * np.pi / cfg.sensors.motor_counts_per_rev
    qs = 2 * np.pi / cfg.sensors.wheel_counts_per_rev
    K = ps.nominal("K")
    out = np.zeros((4, 3))
    out[:, 1] = K * (qe + N * qs)
    out[:, 2] = N * K * (qe + N * qs)
    return out


def sustained_peak(x: np.ndarray, window: int) -> np.ndarray:
    """The largest level x stays above for ``window`` consecutive samples: max over k of
    min(x[k : k + window]) along axis 0; shape ``x.shape[1:]``. ``-inf`` samples (masked) break
    a stretch; ``window = 1`` is the plain maximum.

    An alarm needs the residual outside its envelope for the persistence time (DESIGN §3): an
    unstructured bound w̄ at least the sustained peak of the excess over the structured envelope
    raises no alarm on that data, while excursions shorter than the persistence (the voltage
    steps of a lift excitation, seen through the differentiator) do not inflate w̄.
    """
    if window <= 1:
        return np.max(x, axis=0)
    xc = np.ascontiguousarray(x, dtype=float).reshape(x.shape[0], -1)
    if np.isnan(xc).any():  # NaN ordering: as scipy's running minimum has it
        from scipy.ndimage import minimum_filter1d

        # centred windows; those reaching past either end see −inf: every full window counted once
        xt = np.ascontiguousarray(np.moveaxis(x, 0, -1))
        lo = minimum_filter1d(xt, size=window, axis=-1, mode="constant", cval=-np.inf)
        return np.max(lo, axis=-1)
    return _max_of_running_min(xc, int(window)).reshape(x.shape[1:])


@njit(cache=True, nogil=True)
def _max_of_running_min(x: np.ndarray, w: int) -> np.ndarray:
    """max over k ≤ n − w of min(x[k : k + w]) per column of x (n, C) (−inf when n < w), in one
    pass along time (van Herk / Gil–Werman: blocks of w samples; a window is the suffix minimum of
    its first sample's block and the prefix minimum of the next block)."""
    n, C = x.shape
    out = np.full(C, -np.inf)
    if n < w:
        return out
    suf = np.empty((w, C))  # suffix minima of the current block
    pre = np.empty(C)  # prefix minimum of the next block
    for s in range(0, n - w + 1, w):
        e = min(s + w, n)  # block [s, e)
        for c in range(C):
            suf[e - 1 - s, c] = x[e - 1, c]
        for k in range(e - 2, s - 1, -1):
            for c in range(C):
                v = x[k, c]
                u = suf[k + 1 - s, c]
                suf[k - s, c] = v if v < u else u
        # window [s, s + w) is the whole block
        for c in range(C):
            v = suf[0, c]
            if v > out[c]:
                out[c] = v
        for k in range(s + 1, min(e, n - w + 1)):
            r = k + w - 1  # in the next block
            for c in range(C):
                v = x[r, c]
                if r == s + w or v < pre[c]:
                    pre[c] = v
                u = suf[k - s, c]
                m = u if u < pre[c] else pre[c]
                if m > out[c]:
                    out[c] = m
    return out


def _excess_peak(r: np.ndarray, a_s: np.ndarray, masked: np.ndarray, window: int) -> np.ndarray:
    """:func:`sustained_peak` of |r| − a_s (shape (3, 4)), masked or non-finite samples −inf;
    r, a_s, masked shape (n, 3, 4), any layout; no full-size temporaries, the twelve columns
    on two threads."""
    out = np.empty((3, 4))
    cols = np.array([(k, j) for k in range(3) for j in range(4)], dtype=np.int64)
    w = max(int(window), 1)
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(lambda h: _excess_peak_kernel(r, a_s, masked, w, cols[h::2], out), range(2)))
    return out


@njit(cache=True, nogil=True)
def _excess_peak_kernel(r: np.ndarray, a_s: np.ndarray, masked: np.ndarray, w: int,
                        cols: np.ndarray, out: np.ndarray) -> None:
    n = r.shape[0]
    buf = np.empty(n)
    for c in range(cols.shape[0]):
        k, j = cols[c, 0], cols[c, 1]
        for q in range(n):
            v = abs(r[q, k, j]) - a_s[q, k, j]
            if masked[q, k, j] or not np.isfinite(v):
                v = -np.inf
            buf[q] = v
        out[k, j] = _max_run_min_1d(buf, w)


def _observer_peak(d: np.ndarray, keep: np.ndarray, a3: np.ndarray | None, m3: np.ndarray | None,
                   window: int) -> np.ndarray:
    """:func:`sustained_peak` (shape (3, 4)) of |d̂| (n, 3, 4) over the kept samples; on a road
    drive (a3, m3 (n, 4) given) of (|d̂3| − a3)+ outside the mask m3 (there 0). Columns on two
    threads."""
    out = np.empty((3, 4))
    road = a3 is not None and m3 is not None
    a3_ = np.asarray(a3, dtype=float) if road else np.zeros((1, 4))
    m3_ = np.asarray(m3, dtype=np.bool_) if road else np.zeros((1, 4), dtype=np.bool_)
    cols = np.array([(k, j) for k in range(3) for j in range(4)], dtype=np.int64)
    w = max(int(window), 1)
    with ThreadPoolExecutor(2) as pool:
        nan = list(pool.map(lambda h: _observer_peak_kernel(d, keep, road, a3_, m3_, w, cols[h::2], out),
                            range(2)))
    if any(nan):
        # a NaN estimate: NaN ordering as sustained_peak has it
        dd = np.abs(d)
        if road:
            dd[:, 2, :] = np.where(m3_, 0.0, np.clip(dd[:, 2, :] - a3_, 0.0, None))
        dd[~keep] = -np.inf
        return sustained_peak(dd, window)
    return out


@njit(cache=True, nogil=True)
def _observer_peak_kernel(d: np.ndarray, keep: np.ndarray, road: bool, a3: np.ndarray,
                          m3: np.ndarray, w: int, cols: np.ndarray, out: np.ndarray) -> bool:
    """The peaks of :func:`_observer_peak` of columns cols (c, 2) into out; True (out not valid)
    when a kept value is NaN."""
    n = d.shape[0]
    buf = np.empty(n)
    for c in range(cols.shape[0]):
        k, j = cols[c, 0], cols[c, 1]
        for q in range(n):
            v = abs(d[q, k, j])
            if road and k == 2:
                if m3[q, j]:
                    v = 0.0
                else:
                    v -= a3[q, j]
                    if not v > 0.0 and v == v:  # np.clip(v, 0, None), NaN kept
                        v = 0.0
            if not keep[q]:
                v = -np.inf
            elif v != v:
                return True
            buf[q] = v
        out[k, j] = _max_run_min_1d(buf, w)
    return False


@njit(cache=True, nogil=True)
def _max_run_min_1d(x: np.ndarray, w: int) -> float:
    """:func:`_max_of_running_min` of one column x (n,) (no NaN)."""
    n = x.shape[0]
    out = -np.inf
    if n < w:
        return out
    suf = np.empty(w)
    for s in range(0, n - w + 1, w):
        e = min(s + w, n)
        suf[e - 1 - s] = x[e - 1]
        for k in range(e - 2, s - 1, -1):
            v = x[k]
            u = suf[k + 1 - s]
            suf[k - s] = v if v < u else u
        if suf[0] > out:
            out = suf[0]
        pre = np.inf
        for k in range(s + 1, min(e, n - w + 1)):
            v = x[k + w - 1]
            if v < pre:
                pre = v
            u = suf[k - s]
            m = u if u < pre else pre
            if m > out:
                out = m
    return out


def _window(log: Log, persistence_s: float) -> int:
    """Samples spanning ``persistence_s`` (an alarm needs t[k] − t[s] ≥ persistence: k − s + 1)."""
    if persistence_s <= 0:
        return 1
    return int(np.ceil(persistence_s / log.dt - 1e-9)) + 1


#: a window takes part in a parameter's spread when its standard error is below this fraction of
#: the parameter's floor: its own estimation noise then adds at most about the floor to max − mean
RESOLVE = 0.5


def structured_bounds(theta: np.ndarray, rel: np.ndarray, windows: np.ndarray, windows_rel: np.ndarray,
                      trajectory: np.ndarray | None, floor: np.ndarray) -> np.ndarray:
    """Relative structured bounds δ̄ (8,), the paper's rule: (max − mean)/θn of the estimates.

    theta, rel : the estimate Θ (8,) and its relative standard errors; windows, windows_rel :
    window estimates and their relative standard errors (m, 8); trajectory : the converged part
    of a recursive estimate (k, 8) or None; floor : configured floors (8,).

    Per parameter, only windows that resolve it (relative SE ≤ RESOLVE·floor) enter max − mean:
    a short, weakly excited window's own estimation noise is not parameter uncertainty. With fewer
    than two such windows the spread is taken as three standard errors of the whole estimate.
    ``δ̄ = max(|θ̂_w − mean θ̂_w|, |θ̂_traj − mean θ̂_traj|) / θn``, never below the floor.
    """
    delta = np.empty(8)
    for k in range(8):
        ok = windows_rel[:, k] <= RESOLVE * floor[k]
        if ok.sum() >= 2:
            col = windows[ok, k]
            dev = float(np.max(np.abs(col - col.mean())))
        else:
            dev = 3.0 * float(rel[k]) * abs(float(theta[k]))
        if trajectory is not None:
            col = trajectory[:, k]
            dev = max(dev, _max_abs_dev(col, float(col.mean())))
        delta[k] = max(dev / abs(float(theta[k])), float(floor[k]))
    return delta


@njit(cache=True, nogil=True)
def _max_abs_dev(x: np.ndarray, mean: float) -> float:
    """``np.max(np.abs(x - mean))`` in one pass (NaN if x holds one)."""
    out = -np.inf
    for k in range(x.shape[0]):
        v = abs(x[k] - mean)
        if v != v:
            return v
        if v > out:
            out = v
    return float(out)


def _sanitize(log: Log) -> Log:
    """The log with non-finite samples of the chain signals filled by linear interpolation and
    marked invalid (so filters and observers never see NaN; kept-sample masks skip them)."""
    arrays = {k: np.asarray(getattr(log, k), dtype=float)
              for k in ("voltage", "current", "motor_angle", "wheel_angle")}
    if _all_finite(*arrays.values()):
        return log
    bad = np.zeros(log.n, dtype=bool)
    for x in arrays.values():
        bad |= ~np.isfinite(x).all(axis=1)
    if not bad.any():
        return log
    idx = np.arange(log.n)
    filled = {}
    for k, x in arrays.items():
        x = x.copy(order="K")  # the log's layout kept (column-major from read_log)
        for j in range(x.shape[1]):
            ok = np.isfinite(x[:, j])
            x[:, j] = np.interp(idx, idx[ok], x[ok, j]) if ok.any() else 0.0
        filled[k] = x
    return dataclasses.replace(log, **filled, valid=np.asarray(log.valid, dtype=bool) & ~bad)


def _all_finite(*xs: np.ndarray) -> bool:
    """Whether every sample of the signals (n, 4) is finite (one pass each, no temporaries)."""
    return all(_finite_2d(x) for x in xs)


@njit(cache=True, nogil=True)
def _finite_2d(x: np.ndarray) -> bool:
    for k in range(x.shape[0]):
        for j in range(x.shape[1]):
            if not np.isfinite(x[k, j]):
                return False
    return True


def _param_set(cfg: VehicleConfig, wheels: dict[str, WheelResult], dv: float | None = None,
               w: np.ndarray | None = None) -> ParameterSet:
    base = ParameterSet.from_config(cfg)
    models = {}
    for j, name in enumerate(WHEELS):
        r = wheels[name]
        un = tuple(float(x) for x in w[j]) if w is not None else r.unstructured
        models[name] = WheelModel(params=r.params, delta=r.delta, unstructured=un,  # type: ignore[arg-type]
                                  rho=r.rho, delta_rho=r.delta_rho)
    return dataclasses.replace(base, wheels=models,
                               speed_uncertainty=dv if dv is not None else base.speed_uncertainty)

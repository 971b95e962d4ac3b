"""Unstructured bounds w̄1..w̄3 (docs/design.md §5): super-twisting observers of each ARR's lumped
unknown input, the residual engine's excess over its structured threshold, and the encoders'
resolution.

A super-twisting observer per ARR (:mod:`._observer`) with the identified nominal model estimates
the lumped unknown input d̂k of the ARR's observer form (:data:`bgfdi_cli.model.OBSERVERS`,
``J·x⁽ᵒ⁾ = Σ known − c·x⁽ᵒ⁻¹⁾ + d``). Gains α = 1.1·F, λ = 1.5·√F from the bound F = 2·max|rk|/J on
the unknown input (rk the consistent-filter residual of the identified model, J = L, Je, Js); the
estimate is the 20 ms low-pass of the injection. The observers restart (initialized from the
filtered signals) on every stretch between gaps and their first 0.5 s + 5τ (reaching time and
low-pass settling) are dropped.

``w̄k = margin·max|d̂k|`` (margin 1.5) over the lift runs and road drives (on road drives, for
ARR3, max(|d̂3| − a3,structured)+ outside the residual engine's standstill mask: the speed and
radius part is a3's interval term), and never less than ``margin·max(|rk| − ak,structured)+`` of
the residual engine (:func:`bgfdi_cli.residuals.evaluate`, default differentiator) over the same
data, so that the calibration data, diagnosed with the written parameters, raise no alarm. "max"
is the *sustained* peak (:func:`~._peaks.sustained_peak`): the largest level held for the alarm
persistence time (0.2 s by default; 0 gives the plain maximum); and never below the
encoder-resolution floor (:func:`quantization_bounds`). Excursions shorter than the persistence
raise no alarm by design, and without this the lift excitation's voltage steps (a 10 V step,
logged as a held sample, is a half-sample timing error the differentiator spreads into a 20 ms
spike of ~0.2 V in r1 and d̂1) would set w̄1 — and blind r1 on the road, where the voltage has no
such steps.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit

from bgfdi_cli.config import CHAIN_KEYS, VehicleConfig
from bgfdi_cli.filters import edge, smooth_derivatives
from bgfdi_cli.identification._observer import _three_observers, sto_gains
from bgfdi_cli.identification._peaks import TIRE_ARR, excess_peak, observer_peak, window_samples
from bgfdi_cli.identification._regressors import FilteredSignals, filter_signals, kept_samples, raw_signal
from bgfdi_cli.logs import Log
from bgfdi_cli.model import ARRS, OBSERVERS, ObserverForm, TireTerm
from bgfdi_cli.params import ParameterSet

#: the observer orders :func:`~._observer._three_observers` is written for, one per ARR
OBSERVER_ORDERS = (1, 2, 2)


def _check_observer_orders() -> None:
    """An AssertionError when the model's observer forms are not what the fused kernel integrates."""
    orders = tuple(o.order for o in OBSERVERS)
    if orders != OBSERVER_ORDERS:
        raise AssertionError(f"_three_observers integrates observers of orders {OBSERVER_ORDERS}, "
                             f"the model's observer forms have {orders}")


def peak_terms(theta: Mapping[str, float], N: float, x: Callable[[str, int], np.ndarray],
               tire_torque: np.ndarray) -> tuple[tuple[np.ndarray, ...], np.ndarray, np.ndarray]:
    """The terms of every ARR in its observer form's order — the known terms, the inertia term,
    the damping term: ``d = Σ known − J·x⁽ᵒ⁾ − c·x⁽ᵒ⁻¹⁾`` —, as :func:`_residual_peaks` takes them:
    (inputs (n,) each: the filtered ``x(signal, order)``, ``tire_torque`` = ρ·Fx for the tire
    term; signed coefficients (T,); the ARR of each term (T,))."""
    inputs, coef, which = [], [], []
    for k, form in enumerate(OBSERVERS):
        for t in (*form.known, form.inertia, form.damping):
            if isinstance(t, TireTerm):
                inputs.append(tire_torque)
                coef.append(float(t.sign))
            else:
                inputs.append(x(t.signal, t.order))
                coef.append(t.sign * t.coefficient(theta, N))
            which.append(k)
    return tuple(inputs), np.array(coef), np.array(which, dtype=np.int64)


@njit(cache=True, nogil=True)
def _residual_peaks(x: tuple, coef: np.ndarray, which: np.ndarray, keep: np.ndarray,
                    n_res: int) -> np.ndarray:
    """max over kept samples of |r_m| = |Σ_{t: which[t] = m} coef[t]·x[t]|, the terms summed in
    their order (shape (n_res,); 0 without kept samples, NaN if one is NaN)."""
    out = np.zeros(n_res)
    r = np.empty(n_res)
    for k in range(keep.shape[0]):
        if not keep[k]:
            continue
        r[:] = 0.0
        for t in range(coef.shape[0]):
            r[which[t]] += coef[t] * x[t][k]
        for m in range(n_res):
            v = abs(r[m])
            if v > out[m] or v != v:  # NaN sticks, as in np.max
                out[m] = v
    return out


def known_input(form: ObserverForm, theta: Mapping[str, float], N: float, raw: Callable[[str], np.ndarray],
                x: Callable[[str, int], np.ndarray], tire_torque: np.ndarray) -> np.ndarray:
    """The observer's known input a = (Σ known)/J, shape (n,): terms of order 0 from the raw
    measurements (the observers track the raw signals), derivatives filtered, and the tire term's
    ρ·Fx (``tire_torque``): a1 = (u − ke·θ̇e)/L, a2 = (ke·i − K·Δθ)/Je, a3 = (N·K·Δθ − ρ·Fx)/Js."""
    acc: np.ndarray | None = None
    for t in form.known:
        if isinstance(t, TireTerm):
            v = t.sign * tire_torque
        else:
            v = (t.sign * t.coefficient(theta, N)) * (raw(t.signal) if t.order == 0 else x(t.signal, t.order))
        acc = v if acc is None else acc + v
    assert acc is not None
    return np.ascontiguousarray(acc / form.inertia.coefficient(theta, N))


class WheelObserver:
    """The three observers of wheel j on one log (or block of it): x the wheel's filtered signals
    ``(signal, order)`` → (n,), the raw measurements from ``log``, rfx = ρ·Fx (n,)."""

    def __init__(self, ps: ParameterSet, j: int, x: Callable[[str, int], np.ndarray], log: Log,
                 rfx: np.ndarray) -> None:
        self.N = N = float(ps.vehicle.N)
        self.theta = theta = {k: float(ps.nominal(k)[j]) for k in CHAIN_KEYS}
        self.j, self.x, self.log, self.rfx = j, x, log, rfx
        self.J = np.array([o.inertia.coefficient(theta, N) for o in OBSERVERS])
        self.c = np.array([-o.damping.coefficient(theta, N) / o.inertia.coefficient(theta, N) for o in OBSERVERS])

    def raw(self, signal: str) -> np.ndarray:
        return np.ascontiguousarray(raw_signal(self.log, signal, self.N, self.j))

    def residual_peaks(self, keep: np.ndarray) -> np.ndarray:
        """Peaks (3,) of the consistent-filter residuals of the nominal model over the kept samples
        (docs/design.md §3): they bound the unknown input."""
        return _residual_peaks(*peak_terms(self.theta, self.N, self.x, self.rfx), keep, len(OBSERVERS))

    def gains(self, peaks: np.ndarray | None) -> np.ndarray:
        """(λ, α) of each observer (3, 2) from the bound F = 2·peak/J (α = 1.1·F, λ = 1.5·√F);
        peaks None (no kept sample): F = 1."""
        gains = np.zeros((len(OBSERVERS), 2))
        for k in range(len(OBSERVERS)):
            F = 2.0 * float(peaks[k]) / self.J[k] if peaks is not None else 1.0
            gains[k] = sto_gains(F)
        return gains

    def run(self, seg: np.ndarray, fresh: np.ndarray, state: np.ndarray, gains: np.ndarray, dt: float,
            tau_s: float, d: np.ndarray) -> None:
        """The observers over the segments seg (see :func:`~._observer._three_observers`) into d."""
        tracked = tuple(self.raw(o.inertia.signal) for o in OBSERVERS)
        rates = tuple(self.x(o.inertia.signal, 1) for o in OBSERVERS[1:])  # initial x̂2 of the angles
        a = tuple(known_input(o, self.theta, self.N, self.raw, self.x, self.rfx) for o in OBSERVERS)
        _three_observers(tracked, rates, a, self.c, self.J, seg, gains, dt, tau_s, SUBSTEPS, d, self.j,
                         fresh, state)


#: sub-steps of the observers' Euler integration per sample period
SUBSTEPS = 4


def settle_samples(dt: float, tau_s: float) -> int:
    """Samples dropped at each segment's start: the injection reaches the unknown input within
    (max|d|/J)/α ≤ 1/2.2 s (α = 1.1·F, F = 2·max|d|/J), then the low-pass settles in 5τ."""
    return int(np.ceil((0.5 + 5 * tau_s) / dt))


def observer_estimates(log: Log, ps: ParameterSet, sigma_s: float, tau_s: float,
                       rho: np.ndarray | None = None,
                       filtered: FilteredSignals | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Super-twisting estimates of the unknown inputs d̂1 [V], d̂2, d̂3 [N·m] of every wheel.

    Returns (d̂ shape (n, 3, 4), keep mask shape (n,) of samples away from edges and gaps). The
    known parts of the dynamics use the filtered signals (σ = ``sigma_s``) for derivatives; the
    observers track the raw measured current, motor angle and wheel angle. ARR3 includes ρ·Fx when
    the log has ``speed`` (road drive).
    """
    from bgfdi_cli.model import tire_force, wheel_ground_speed

    _check_observer_orders()
    dt = log.dt
    N = float(ps.vehicle.N)
    f = filtered if filtered is not None else filter_signals(log, sigma_s, N)
    rho_w = ps.rho() if rho is None else rho
    ws = f("wheel_angle", 1)  # θ̇s, the tire term's wheel speed (4, n)
    fx = np.zeros_like(ws)
    if log.speed is not None:
        # non-finite speed (outside the vehicle topic's span) counts as 0 here: the residual
        # engine masks those samples of r3, and so does the w̄3 computation
        vw = wheel_ground_speed(np.nan_to_num(log.speed), None if log.yaw_rate is None
                                else np.nan_to_num(log.yaw_rate), ps.vehicle.track)
        vw, = smooth_derivatives(np.ascontiguousarray(vw.T), dt, sigma_s, (0,), axis=-1)
        fx = tire_force(ws.T, vw.T, rho_w, ps.vehicle.Fz, ps.tire).T
    keep = kept_samples(np.asarray(log.valid, dtype=bool), edge(dt, sigma_s))
    # contiguous stretches of kept samples [b0, b1)
    edges_ = np.flatnonzero(np.diff(np.concatenate([[0], keep.astype(np.int8), [0]])))
    segments = [(int(b0), int(b1)) for b0, b1 in zip(edges_[::2], edges_[1::2], strict=True)]
    seg = np.array(segments, dtype=np.int64).reshape(-1, 2)
    d = np.zeros((3, 4, log.n)).transpose(2, 0, 1)  # each wheel's columns contiguous
    any_keep = bool(keep.any())

    def wheel(j: int) -> None:
        ob = WheelObserver(ps, j, f.wheel(j), log, np.ascontiguousarray(rho_w[j] * fx[j]))
        gains = ob.gains(ob.residual_peaks(keep) if any_keep else None)
        ob.run(seg, np.ones(seg.shape[0], dtype=np.bool_), np.zeros(11), gains, dt, tau_s, d)

    # the wheels' observers release the GIL: two at a time
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(wheel, range(4)))
    # the observers start at each segment's first sample: drop their transient. The injection
    # reaches the unknown input within (max|d|/J)/α ≤ 1/2.2 s (α = 1.1·F, F = 2·max|d|/J), then
    # the low-pass settles in 5τ
    settle = settle_samples(dt, tau_s)
    for b0, b1 in segments:
        keep[b0:min(b0 + settle, b1)] = False
    return d, keep


def quantization_bounds(ps: ParameterSet, cfg: VehicleConfig) -> np.ndarray:
    """Encoder-resolution floor of w̄, shape (4, 3) [V, N·m, N·m].

    An angle term of order 0 carries the encoder's quantization: q = 2π/counts per rev, and the
    twist Δθ = θe − N·θs, the difference of two quantized angles, spans up to qe + N·qs. Where the
    angles change slowly against the sample rate (a steady cruise) that error is slow too — a
    drifting sawtooth no differentiator filters out — and it enters ARR2 as K·Δθ and ARR3 as
    N·K·Δθ: w̄2 ≥ K·(qe + N·qs), w̄3 ≥ N·K·(qe + N·qs). (Lift runs, whose speeds keep changing, do
    not show it; road cruise does.) ARR1 sees the angles only differentiated: no floor.
    """
    N = float(ps.vehicle.N)
    qe = 2 * np.pi / cfg.sensors.motor_counts_per_rev
    qs = 2 * np.pi / cfg.sensors.wheel_counts_per_rev
    q = {"motor_angle": qe, "wheel_angle": qs, "twist": qe + N * qs}
    out = np.zeros((4, len(ARRS)))
    for k, a in enumerate(ARRS):
        for t in a.linear:
            if t.order == 0 and t.signal in q and t.param is not None:
                c = ps.nominal(t.param)
                out[:, k] += (N * c if t.geared else c) * q[t.signal]
    return out


def unstructured_bounds(logs: Sequence[Log], raws: Sequence[Log], ps: ParameterSet, ps_zero: ParameterSet,
                        cfg: VehicleConfig, margin: float, tau_s: float, sigma_s: float,
                        filt: Mapping[int, FilteredSignals], persistence_s: float
                        ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """The observer and residual-engine candidates of w̄ over all calibration data, each (4, 3),
    and the first log's observer trace (time (k,), d̂ (k, 3, 4)).

    logs : the logs on a uniform time base (what the observers see), raws : the same logs as
    ``diagnose`` sees them (what the residual engine sees); ps : the identified parameters,
    ps_zero : the same with w̄ = 0 (the engine's structured threshold)."""
    from bgfdi_cli.residuals import evaluate

    w_obs = np.zeros((4, len(ARRS)))
    w_res = np.zeros((4, len(ARRS)))
    trace: tuple[np.ndarray, np.ndarray] = (np.empty(0), np.empty((0, len(ARRS), 4)))
    for li, (log, raw) in enumerate(zip(logs, raws, strict=True)):
        # the residual engine and the observers are independent: the engine on a thread of its
        # own while the observers run (both release the GIL in their compiled passes; the
        # serial parts of one fill the other's idle core). An engine error is raised first, as
        # when they ran in sequence.
        with ThreadPoolExecutor(1) as engine:
            fut = engine.submit(evaluate, raw, ps_zero, cfg)
            try:
                d, keep = observer_estimates(log, ps, sigma_s, tau_s, filtered=filt[id(log)])
                # a lift run's observer peak needs nothing of the engine: while it still runs
                lift_peak = (observer_peak(d, keep, None, None, window_samples(log, persistence_s))
                             if log.speed is None and keep.any() else None)
            except BaseException:
                fut.result()
                raise
            rs = fut.result()
        # sustained peak of the excess |r| − a_structured (masked or unavailable: never alarms)
        peak = excess_peak(rs.r, rs.a_structured, rs.masked, window_samples(raw, persistence_s))
        w_res = np.maximum(w_res, margin * np.clip(np.nan_to_num(peak, neginf=0.0), 0.0, None).T)
        a3 = m3 = None
        if log.speed is not None:
            # road: the speed-measurement and radius part of ARR3 is the a3 structured term
            # (interval over ρ ± δ̄ρ, v ± δv): w̄3 bounds what is left, outside standstill
            a3 = np.nan_to_num(rs.a_structured[:, TIRE_ARR, :])
            m3 = rs.masked[:, TIRE_ARR, :]
            if raw is not log:  # resampled: bring the engine's a3 and mask onto the uniform grid
                a3 = np.stack([np.interp(log.time, raw.time, a3[:, j]) for j in range(4)], axis=1)
                near = np.clip(np.searchsorted(raw.time, log.time), 0, raw.n - 1)
                m3 = m3[near] | m3[np.maximum(near - 1, 0)]
        if keep.any():
            peak = lift_peak if lift_peak is not None else observer_peak(d, keep, a3, m3,
                                                                         window_samples(log, persistence_s))
            w_obs = np.maximum(w_obs, margin * np.clip(np.nan_to_num(peak, neginf=0.0), 0.0, None).T)
        if li == 0:
            stp = max(1, log.n // 4000)
            kept = np.flatnonzero(keep)[::stp]
            trace = (log.time[kept], d[kept])
    return w_obs, w_res, trace


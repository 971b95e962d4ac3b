"""The residual engine: r1, r2, r3 and their adaptive thresholds a1, a2, a3 for every wheel.

Nominal residuals (DESIGN §3), every term filtered by the same differentiator F (F0 = smoothing,
F1, F2 = first and second derivative; see ``_differentiators``):

    r1 = E0·u − Ln·E1·i − Rn·E0·i − ken·E1·θe                      (ARR1, electrical)
    r2 = ken·F0·i − Jen·F2·θe − fen·F1·θe − Kn·F0·Δθ               (ARR2, motor mechanics)
    r3 = N·Kn·G0·Δθ − Jsn·G2·θs − fsn·G1·θs − F0·[ρn·Fx(ρn, F1·θs, F0·vw)]   (ARR3, wheel side)

with Δθ = θe − N·θs. ``Fx`` is nonlinear, so it is computed sample by sample from the smoothed
wheel speed F1·θs and the smoothed ground speed at the wheel vw = F0·speed ∓ (track/2)·F0·yaw_rate,
and then filtered by F0; the linear terms of r3 are filtered by G = F∘F (F applied twice), so that
to first order in the slip every term of r3 has seen the same filter (F0·(k·F1·θs) = k·G1·θs).

E is the same differentiator at 4× the time scale (``R1_SCALE``): ARR1 has no second derivative and
its noise is the current noise through Ln·E1 (standard deviation ∝ σ^−1.5), which at σ = 5 ms,
1 kHz and 0.05 A is ~0.13 V — larger than the r1 of a 0.1 Ω resistance increase at cruise current.
At 4σ it is 8× smaller. Each residual keeps one filter (and one lag) for all its terms; the time
scale may differ between residuals.

Adaptive thresholds, on the same filtered quantities (DESIGN §3, with the lead's correction for ρ):

    a1 = |δ̄L·Ln·E1·i| + |δ̄R·Rn·E0·i| + |δ̄ke·ken·E1·θe| + w̄1
    a2 = |δ̄ke·ken·F0·i| + |δ̄Je·Jen·F2·θe| + |δ̄fe·fen·F1·θe| + |δ̄K·Kn·F0·Δθ| + w̄2
    a3 = |N·δ̄K·Kn·G0·Δθ| + |δ̄Js·Jsn·G2·θs| + |δ̄fs·fsn·G1·θs|
         + F0·D + δ̄Fx·F0·|ρn·Fx| + w̄3

    D  = max over the corners (ρ, v) ∈ {ρn(1 ± δ̄ρ)} × {vw ± δv} of |ρ·Fx(ρ, v) − ρn·Fx(ρn, vw)|

The radius enters the slip λ = (ρ·θ̇s − vw)/max(...) as well as the lever arm, and the slip
stiffness (Fz·c1·c2 ≈ 26 kN per unit slip) makes the slip part dominant: a 1 % radius error is a
0.01 slip, ≈ 260 N, ≈ 70 N·m. The interval term D replaces both the ``|δ̄ρ·ρn·Fx|`` term of DESIGN
§3 and the speed-measurement term (δv = ``params.speed_uncertainty``): interval evaluation is
exact where ρ·Fx is monotonic over the box (slips below the friction peak λ* ≈ 0.17) and, unlike
linearization, stays honest where μ saturates. Since F0 of the Gaussian is a positive kernel,
F0·D ≥ |F0·(true − nominal)|. ρn and δ̄ρ are per wheel (``params.rho()``, ``params.rho_bound()``):
without a road calibration δ̄ρ = (ρn − ρmin)/ρn ≈ 3.6 % and r3 is honestly coarse.

Masks (samples excluded from the alarm logic, reported as intervals):
``edge`` (the filter support at both ends of the log), ``invalid data`` (``log.valid`` false or a
non-finite sample, widened by the filter support), ``saturation`` (r1 only — r2 and r3 do not
contain u: |u| ≥ (1 − saturation_margin)·supply, widened), ``standstill`` (r3: |speed| below
``processing.min_speed`` or non-finite, where the slip is ill-defined, widened), ``invalid speed``
(r3: samples of ``speed`` or ``yaw_rate`` the loader filled in, ``log.vehicle_valid`` false,
widened). Without ``speed`` r3 is unavailable on every wheel (NaN, reason given), never zero.

Zero-phase filters (the default) see a step σ·√2·5 before it happens: the onset of an excursion
may be reported up to ~5σ before the fault (25 ms at 1 kHz). Each wheel's columns are computed
independently (on threads; the compiled filters release the GIL), so memory stays bounded by one
wheel's temporaries and results do not depend on the scheduling.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from bgfdi_cli import WHEELS
from bgfdi_cli.config import VehicleConfig, load_config
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import Log
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.residuals._differentiators import Differentiator, default_filter_s
from bgfdi_cli.residuals._masks import dilate, edge_mask, intervals
from bgfdi_cli.residuals._structure import RESIDUALS
from bgfdi_cli.residuals._tire import torque_terms, wheel_ground_speed

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis._result import DiagnoseSettings

#: time scale of ARR1's filter relative to the base σ (see the module docstring).
R1_SCALE = 4.0


@dataclass(frozen=True)
class ResidualSet:
    """Residuals and adaptive thresholds of one log.

    Attributes
    ----------
    time : ndarray, shape (n,) — sample time [s]
    r : ndarray, shape (n, 3, 4) — r1, r2, r3 per wheel fl fr rl rr [V, N·m, N·m]; NaN if unavailable
    a_structured : ndarray, shape (n, 3, 4) — every term of a except w̄ (≥ 0), same units; None
        when ``evaluate`` was asked not to keep it (``structured=False``)
    a : ndarray, shape (n, 3, 4) — a_structured + w̄, the envelope half-width
    masked : ndarray, shape (n, 3, 4), bool — excluded from alarm logic (True where unavailable)
    available : ndarray, shape (3, 4), bool
    reasons : Mapping[str, str] — residual name (``"r3_fl"``) → why it is unavailable
    mask_intervals : tuple of (residual name, start_s, end_s, reason)
    differentiator : str — differentiator used
    filter_s : float — its base time scale σ [s] (r2, r3; r1 uses ``R1_SCALE``·σ)
    support : int — support [samples] of the base filter (edge and gap masks; r3: twice this)
    time_scales : tuple of 3 float — σ of the filter of r1, r2, r3 [s] (r3's is applied twice)
    """

    time: np.ndarray
    r: np.ndarray
    a_structured: np.ndarray | None
    a: np.ndarray
    masked: np.ndarray
    available: np.ndarray
    reasons: Mapping[str, str]
    mask_intervals: tuple[tuple[str, float, float, str], ...]
    differentiator: str
    filter_s: float
    support: int
    time_scales: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def name(self, k: int, w: int) -> str:
        """Residual name of ARR index ``k`` (0..2) on wheel index ``w`` (0..3), e.g. ``"r3_fl"``."""
        return f"{RESIDUALS[k]}_{WHEELS[w]}"


def _fill_nonfinite(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Replace non-finite samples by linear interpolation per column; return (x, bad rows (n,)).

    ``x`` itself is returned (no copy) when every sample is finite.
    """
    x = np.asarray(x, dtype=float)
    x2 = x.reshape(x.shape[0], -1)
    bad = ~np.isfinite(x2)
    if not bad.any():
        return x, np.zeros(x.shape[0], dtype=bool)
    x = np.array(x, copy=True)
    x2 = x.reshape(x.shape[0], -1)
    idx = np.arange(x2.shape[0])
    for j in np.flatnonzero(bad.any(axis=0)):
        good = ~bad[:, j]
        x2[:, j] = np.interp(idx, idx[good], x2[good, j]) if good.any() else 0.0
    return x, bad.any(axis=1)


_NONE = np.empty(0)


@njit(cache=True, nogil=True)
def _combine(r: np.ndarray, a: np.ndarray, a_full: np.ndarray, wbar: float, x0: np.ndarray, x1: np.ndarray,
             x2: np.ndarray, x3: np.ndarray, dev: np.ndarray, absf: np.ndarray, c0: float, c1: float, c2: float,
             c3: float, d0: float, d1: float, d2: float, d3: float, dfx: float, with_x0: bool,
             with_x3: bool) -> None:
    """One residual and its structured threshold, fused (no temporaries), in place, shape (n,):

        r = c0·x0 − c1·x1 − c2·x2 − c3·x3
        a = [|d0·x0| +] |d1·x1| + |d2·x2| [+ |d3·x3|] [+ |dev| + dfx·|absf|]
        a_full = a + wbar

    the bracketed terms when ``with_x0`` / ``with_x3`` / ``dev`` is not empty. Left to right, as
    the numpy expressions it replaces, so the result is the same to the bit. Releases the GIL.
    """
    n = r.shape[0]
    extra = dev.shape[0] > 0
    for t in range(n):
        r[t] = c0 * x0[t] - c1 * x1[t] - c2 * x2[t] - c3 * x3[t]
        if with_x0:
            s = abs(d0 * x0[t]) + abs(d1 * x1[t])
        else:
            s = abs(d1 * x1[t])
        s = s + abs(d2 * x2[t])
        if with_x3:
            s = s + abs(d3 * x3[t])
        if extra:
            s = s + abs(dev[t]) + dfx * abs(absf[t])
        a[t] = s
        a_full[t] = s + wbar


def _settings_values(settings: Any) -> tuple[str, float | None]:
    if settings is None:
        from bgfdi_cli.diagnosis._result import DiagnoseSettings

        settings = DiagnoseSettings()
    return str(settings.differentiator), settings.filter_s


def evaluate(
    log: Log,
    params: ParameterSet,
    settings: DiagnoseSettings | None = None,
    cfg: VehicleConfig | None = None,
    *,
    structured: bool = True,
) -> ResidualSet:
    """Residuals r1..r3 and thresholds a1..a3 of every wheel over the whole log (vectorized).

    Parameters
    ----------
    log : Log — uniformly sampled (the loader aligns topics onto one time base)
    params : ParameterSet — nominal parameters, structured bounds δ̄, unstructured bounds w̄
    settings : DiagnoseSettings, optional — differentiator and its time scale (``filter_s`` None:
        :func:`default_filter_s` from the sample period and the motor encoder resolution)
    cfg : VehicleConfig, optional — processing limits (min_speed, saturation margin) and sensors
    structured : bool — keep ``a_structured`` (a without w̄; identification needs it). False saves
        one (n, 3, 4) array: the passes then write a_structured + w̄ straight into ``a`` (as they
        do when every w̄ is 0, where ``a_structured`` is ``a`` itself)

    Returns
    -------
    ResidualSet
    """
    cfg = cfg if cfg is not None else load_config()
    name, filter_s = _settings_values(settings)
    path = log.provenance.path
    n = log.n
    if n < 8:
        raise LogError(f"too few samples to diagnose ({n})", path)
    dt = log.dt
    sigma = float(filter_s) if filter_s is not None else default_filter_s(dt, cfg.sensors.motor_counts_per_rev)
    try:
        F = Differentiator(name, dt, sigma)
        E = Differentiator(name, dt, R1_SCALE * sigma)
    except ValueError as exc:
        hint = (f"; is the log's time in seconds? (its sample period reads as {dt:g} s)"
                if filter_s is None and dt >= 0.1 else "")
        raise LogError(f"{exc}{hint}", path) from None
    k1 = E.support
    k2 = F.support
    k3 = 2 * k2
    if n <= 2 * k3 + 1:
        raise LogError(f"log of {n} samples is shorter than the filter support ({2 * k3 + 1} samples)", path)

    # parameters, shape (4,) each (wheel order fl fr rl rr)
    Ln, Rn, ken, Jen, fen, Kn, Jsn, fsn = (params.nominal(k) for k in ("L", "R", "ke", "Je", "fe", "K", "Js", "fs"))
    dL, dR, dke, dJe, dfe, dK, dJs, dfs = (params.bound(k) for k in ("L", "R", "ke", "Je", "fe", "K", "Js", "fs"))
    N = float(params.vehicle.N)
    rho_n = params.rho()
    d_rho = params.rho_bound()
    wbar = params.unstructured()  # (4, 3)

    # shape (n, 3, 4), stored residual-major (each r[:, k, w] is contiguous: the engine writes, and
    # the alarm logic, the writers and the report read, one column at a time)
    r = np.empty((3, 4, n)).transpose(2, 0, 1)
    a = np.empty((3, 4, n)).transpose(2, 0, 1)  # a_s + w̄, written by the same passes
    # one array for both when a_structured is not kept or w̄ = 0 (then a is a_structured to the
    # bit): the passes write a_s into it first, then a_s + w̄ over it (the same sample)
    a_s = np.empty((3, 4, n)).transpose(2, 0, 1) if structured and np.any(wbar) else a
    masked = np.zeros((3, 4, n), dtype=bool).transpose(2, 0, 1)
    available = np.ones((3, 4), dtype=bool)
    reasons: dict[str, str] = {}

    # --- vehicle-level signals (shared by the r3 of every wheel) ----------------------------
    speed = log.speed
    slow = None
    v0 = yaw0 = None
    vinv = None
    if speed is None or not np.isfinite(np.asarray(speed, dtype=float)).any():
        why = "no speed signal in the log" if speed is None else "speed signal has no finite sample"
        available[2, :] = False
        r[:, 2, :] = np.nan
        a_s[:, 2, :] = np.nan
        a[:, 2, :] = np.nan
        for w in WHEELS:
            reasons[f"r3_{w}"] = why + " (r3 needs the vehicle speed for the tire force)"
    else:
        v_raw = np.asarray(speed, dtype=float)
        v, bad_v = _fill_nonfinite(v_raw)
        (v0,) = F.apply(v, (0,))
        if log.yaw_rate is not None:
            yaw, _bad_y = _fill_nonfinite(log.yaw_rate)
            (yaw0,) = F.apply(yaw, (0,))
        slow = dilate((np.abs(v_raw) < cfg.processing.min_speed) | bad_v, k3)
        # samples the loader filled in (a lost /vehicle/state message, a NaN run) are not data
        vv = getattr(log, "vehicle_valid", None) or {}
        vbad = np.zeros(n, dtype=bool)
        for sig in ("speed", "yaw_rate"):
            if sig in vv and (sig == "speed" or log.yaw_rate is not None):
                vbad |= ~np.asarray(vv[sig], dtype=bool)
        vinv = dilate(vbad, k3) if vbad.any() else None
        del v, v_raw

    # --- per wheel (bounded memory: every array below is one wheel's column, vectorized over
    #     all samples; c selects the wheel in the (n, 4) signals and the (4,) parameters) -------
    supply = float(params.vehicle.supply_voltage)
    veh = params.vehicle
    vw_all = None if v0 is None else wheel_ground_speed(v0, yaw0, veh.track)  # (n, 4) [m/s]

    def wheel(w: int) -> tuple[np.ndarray, np.ndarray]:
        """Fill r, a_s of wheel w (its own columns); return its non-finite rows and saturation."""
        c = slice(w, w + 1)
        # this wheel's signals as contiguous 1-D arrays, made once (every filter reads them as is)
        u, bad_u = _fill_nonfinite(np.ascontiguousarray(log.voltage[:, w]))
        i, bad_i = _fill_nonfinite(np.ascontiguousarray(log.current[:, w]))
        te, bad_te = _fill_nonfinite(np.ascontiguousarray(log.motor_angle[:, w]))
        ts, bad_ts = _fill_nonfinite(np.ascontiguousarray(log.wheel_angle[:, w]))
        bad = bad_u | bad_i | bad_te | bad_ts
        sat_w = np.abs(u) >= (1.0 - cfg.processing.saturation_margin) * supply

        # ARR1 (filter E)
        (u0,) = E.apply(u, (0,))
        i0, i1 = E.apply(i, (0, 1))
        (te1,) = E.apply(te, (1,))
        # ARR1: r1 = u − L·di/dt − R·i − ke·θ̇e,  a1 = |δ̄L·L·di/dt| + |δ̄R·R·i| + |δ̄ke·ke·θ̇e|
        _combine(r[:, 0, w], a_s[:, 0, w], a[:, 0, w], float(wbar[w, 0]), u0, i1, i0, te1, _NONE, _NONE,
                 1.0, float(Ln[w]), float(Rn[w]), float(ken[w]),
                 0.0, float(dL[w] * Ln[w]), float(dR[w] * Rn[w]), float(dke[w] * ken[w]), 0.0, False, True)
        del u, u0, i0, i1, te1

        # ARR2 (filter F)
        (i0,) = F.apply(i, (0,))
        te1, te2 = F.apply(te, (1, 2))
        (tw0,) = F.apply(te - N * ts, (0,))  # F0·Δθ, Δθ = θe − N·θs [rad]
        # ARR2: r2 = ke·i − Je·θ̈e − fe·θ̇e − K·Δθ,  a2 = |δ̄ke·ke·i| + |δ̄Je·Je·θ̈e| + |δ̄fe·fe·θ̇e| + |δ̄K·K·Δθ|
        _combine(r[:, 1, w], a_s[:, 1, w], a[:, 1, w], float(wbar[w, 1]), i0, te2, te1, tw0, _NONE, _NONE,
                 float(ken[w]), float(Jen[w]), float(fen[w]), float(Kn[w]),
                 float(dke[w] * ken[w]), float(dJe[w] * Jen[w]), float(dfe[w] * fen[w]), float(dK[w] * Kn[w]),
                 0.0, True, True)
        del i, i0, te, te1, te2

        # ARR3 (G = F∘F on the linear terms; ρ·Fx sample by sample from F1·θs, F0·vw, then F0)
        if vw_all is not None:
            vw = vw_all[:, c]  # ground speed at the wheel [m/s]
            (omega,) = F.apply(ts, (1,))  # F1·θs [rad/s]
            # ρn·Fx(ρn, vw) and the interval term D over {ρn(1 ± δ̄ρ)} × {vw ± δv} [N·m] (docstring)
            rhoF, dev = torque_terms(omega[:, None], vw, rho_n[c], d_rho[c], float(params.speed_uncertainty), veh.Fz,
                                     params.tire)
            rhoF = rhoF[:, 0]  # (n, 1) C-contiguous → (n,) contiguous view
            dev = dev[:, 0]
            del omega, vw
            (tw00,) = F.apply(tw0, (0,))  # G0·Δθ
            (ts0,) = F.apply(ts, (0,))
            ts1, ts2 = F.apply(ts0, (1, 2))  # G1·θs, G2·θs
            del ts0
            (rhoF0,) = F.apply(rhoF, (0,))
            (absF0,) = F.apply(np.abs(rhoF), (0,))
            (dev0,) = F.apply(dev, (0,))
            del rhoF, dev
            # ARR3: r3 = N·K·Δθ − Js·θ̈s − fs·θ̇s − ρ·Fx,
            #       a3 = |N·δ̄K·K·Δθ| + |δ̄Js·Js·θ̈s| + |δ̄fs·fs·θ̇s| + |F0·D| + δ̄Fx·|F0·|ρ·Fx||
            _combine(r[:, 2, w], a_s[:, 2, w], a[:, 2, w], float(wbar[w, 2]), tw00, ts2, ts1, rhoF0, dev0,
                     absF0, float(N * Kn[w]), float(Jsn[w]), float(fsn[w]), 1.0,
                     float(N * dK[w] * Kn[w]), float(dJs[w] * Jsn[w]), float(dfs[w] * fsn[w]), 0.0,
                     float(params.delta_Fx), True, False)
            del tw00, ts1, ts2, rhoF0, absF0, dev0
        del ts, tw0
        return bad, sat_w

    # the four wheels are independent: run them on threads (the compiled filters release the GIL);
    # each writes only its own columns, so the result does not depend on the scheduling
    workers = max(1, min(4, os.cpu_count() or 1))
    if workers > 1 and n > 20000:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            per_wheel = list(pool.map(wheel, range(4)))
    else:
        per_wheel = [wheel(w) for w in range(4)]
    invalid = ~np.asarray(log.valid, dtype=bool)
    for bad, _ in per_wheel:
        invalid |= bad
    sat = np.stack([sw for _, sw in per_wheel], axis=1)  # (n, 4)

    edges1 = edge_mask(n, k1)
    edges2 = edge_mask(n, k2)
    edges3 = edge_mask(n, k3)
    inv1 = dilate(invalid, k1)
    inv2 = dilate(invalid, k2)
    inv3 = dilate(invalid, k3)
    sat = dilate(sat, k1)  # (n, 4)
    masked[:, 0, :] = (edges1 | inv1)[:, None] | sat
    masked[:, 1, :] = (edges2 | inv2)[:, None]
    if slow is None:
        masked[:, 2, :] = True
    else:
        m3 = edges3 | inv3 | slow
        if vinv is not None:
            m3 = m3 | vinv
        masked[:, 2, :] = m3[:, None]


    # an overflowing signal (|x| ~ 1e308 in a log) makes r or a infinite or NaN: such samples
    # cannot be judged, so they are masked and reported, never passed as inside the envelope
    # (a sum is finite exactly when every term is, short of an overflow of the sum itself: the
    # cheap test first, the samples only then)
    overflow: dict[tuple[int, int], np.ndarray] = {}
    for k in range(3):
        for w in range(4):
            if available[k, w] and not (np.isfinite(r[:, k, w].sum()) and np.isfinite(a[:, k, w].sum())):
                bad = ~(np.isfinite(r[:, k, w]) & np.isfinite(a[:, k, w]))
                if bad.any():
                    overflow[(k, w)] = bad
                    masked[:, k, w] |= bad

    # --- mask intervals -------------------------------------------------------------------
    time = np.asarray(log.time, dtype=float)
    out: list[tuple[str, float, float, str]] = []
    shared = {0: [("edge", edges1), ("invalid data", inv1)], 1: [("edge", edges2), ("invalid data", inv2)],
              2: [("edge", edges3), ("invalid data", inv3)] + ([("standstill", slow)] if slow is not None else [])
              + ([("invalid speed", vinv)] if vinv is not None else [])}
    shared_iv = {k: [(reason, intervals(time, m)) for reason, m in v] if available[k].any() else []
                 for k, v in shared.items()}
    for k in range(3):
        for w in range(4):
            if not available[k, w]:
                continue
            nm = f"{RESIDUALS[k]}_{WHEELS[w]}"
            reason_ivs = list(shared_iv[k])  # the same masks on every wheel: their runs once
            if k == 0:
                reason_ivs.append(("saturation", intervals(time, sat[:, w])))
            if (k, w) in overflow:
                reason_ivs.append(("non-finite residual (signal overflow)", intervals(time, overflow[(k, w)])))
            for reason, ivs in reason_ivs:
                out.extend((nm, s, e, reason) for s, e in ivs)
    out.sort(key=lambda t: (t[0], t[1], t[3]))
    return ResidualSet(
        time=time, r=r, a_structured=a_s if structured else None, a=a, masked=masked, available=available, reasons=reasons,
        mask_intervals=tuple(out), differentiator=F.name, filter_s=sigma, support=k2,
        time_scales=(E.filter_s, F.filter_s, F.filter_s),
    )

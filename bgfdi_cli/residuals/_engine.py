"""The residual engine: r1, r2, r3 and their adaptive thresholds a1, a2, a3 for every wheel.

The ARRs are the model's (:data:`bgfdi_cli.model.ARRS`, docs/design.md §3); each term of a residual
is filtered by its ARR's filter (:mod:`._inputs`; F0 = smoothing, F1, F2 = first and second
derivative, see :mod:`._differentiators`):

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

Adaptive thresholds, on the same filtered quantities (docs/design.md §3): Σ|δ̄θ·θ·x| over the
terms with a parameter, plus for r3 the tire's interval term, plus w̄:

    a1 = |δ̄L·Ln·E1·i| + |δ̄R·Rn·E0·i| + |δ̄ke·ken·E1·θe| + w̄1
    a2 = |δ̄ke·ken·F0·i| + |δ̄Je·Jen·F2·θe| + |δ̄fe·fen·F1·θe| + |δ̄K·Kn·F0·Δθ| + w̄2
    a3 = |N·δ̄K·Kn·G0·Δθ| + |δ̄Js·Jsn·G2·θs| + |δ̄fs·fsn·G1·θs| + F0·D + δ̄Fx·F0·|ρn·Fx| + w̄3

The radius enters the slip λ = (ρ·θ̇s − vw)/max(…) as well as the lever arm (docs/design.md §3),
so the uncertain radius is bounded by the interval term D over ρ ∈ ρn(1 ± δ̄ρ) and v ∈ vw ± δv
(:mod:`._tire`) rather than by a linear ``|δ̄ρ·ρn·Fx|`` term: D covers both the radius and the
speed measurement (δv = ``params.speed_uncertainty``). Since F0 of the Gaussian is a positive
kernel, F0·D ≥ |F0·(true − nominal)|. ρn and δ̄ρ are per wheel (``params.rho()``,
``params.rho_bound()``): without a road calibration δ̄ρ = (ρn − ρmin)/ρn ≈ 3.6 % and r3 is honestly
coarse. D also spans the road surfaces the configuration declares (``uncertainty.road``, default
dry to snow, :mod:`._tire`). A late speed source (``params.speed_latency``, from a road
calibration) is compensated first: speed and yaw rate are read that much later (:mod:`._latency`).

Masks (samples excluded from the alarm logic, reported as intervals, :mod:`._masks`): ``edge``
(the filter support at both ends of the log), ``invalid data`` (``log.valid`` false or a non-finite
sample, widened by the filter support), ``saturation`` (the ARRs that contain the voltage u, i.e.
r1: |u| ≥ (1 − saturation_margin)·supply, widened), ``standstill`` (the ARR with the tire term:
|speed| below ``processing.min_speed`` or non-finite, where the slip is ill-defined, widened),
``invalid speed`` (the same: samples of ``speed`` or ``yaw_rate`` the loader filled in,
``log.vehicle_valid`` false, widened). Without ``speed`` r3 is unavailable on every wheel (NaN,
reason given), never zero.

Zero-phase filters (the default) see a step σ·√2·5 before it happens: the onset of an excursion
may be reported up to ~5σ before the fault (25 ms at 1 kHz). Each wheel's columns are computed
independently (on threads; the compiled filters release the GIL), so memory stays bounded by one
wheel's temporaries and results do not depend on the scheduling.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from bgfdi_cli import WHEELS, model
from bgfdi_cli.config import VehicleConfig, load_config
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import Log
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.residuals._combine import combine
from bgfdi_cli.residuals._differentiators import Differentiator, default_filter_s
from bgfdi_cli.residuals._inputs import R1_SCALE, Origins, WheelInputs, supports, time_scales
from bgfdi_cli.residuals._latency import compensate_latency
from bgfdi_cli.residuals._masks import VehicleMasks, assemble_masks, vehicle_masks
from bgfdi_cli.residuals._result import ResidualSet
from bgfdi_cli.residuals._tire import road_sets, torque_terms

__all__ = ["R1_SCALE", "Origins", "ResidualSet", "evaluate"]

#: The ARRs containing the voltage u (masked where the supply saturates) and the tire term.
_WITH_VOLTAGE = tuple(k for k, a in enumerate(model.ARRS) if "voltage" in model.signals(a))
_WITH_TIRE = tuple(k for k, a in enumerate(model.ARRS) if a.tire is not None)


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


def _tire_torque(w: int, omega: np.ndarray, vw: np.ndarray, params: ParameterSet,
                 roads: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """ρn·Fx(ρn, F1·θs, F0·vw) and the interval term D of wheel ``w`` [N·m], each shape (n,).

    omega : F1·θs [rad/s], shape (n,); vw : F0·vw of every wheel [m/s], shape (n, 4). The one place
    the tire–road force enters the engine (an external force on the wheel adds to it).
    """
    c = slice(w, w + 1)
    rhoF, dev = torque_terms(omega[:, None], vw[:, c], params.rho()[c], params.rho_bound()[c],
                             float(params.speed_uncertainty), params.vehicle.Fz, params.tire, roads)
    return rhoF[:, 0], dev[:, 0]  # (n, 1) C-contiguous → (n,) contiguous views


def evaluate(
    log: Log,
    params: ParameterSet,
    cfg: VehicleConfig | None = None,
    *,
    differentiator: str = "gaussian",
    filter_s: float | None = None,
    structured: bool = True,
    origins: Origins | None = None,
    wheels: tuple[int, ...] | None = None,
) -> ResidualSet:
    """Residuals r1..r3 and thresholds a1..a3 of every wheel over the whole log (vectorized).

    Parameters
    ----------
    log : Log — uniformly sampled (the loader aligns topics onto one time base)
    params : ParameterSet — nominal parameters, structured bounds δ̄, unstructured bounds w̄
    cfg : VehicleConfig, optional — processing limits (min_speed, saturation margin) and sensors
    differentiator : str — one of :data:`DIFFERENTIATORS`
    filter_s : float, optional — its base time scale σ [s]; None: :func:`default_filter_s` from the
        sample period and the motor encoder resolution
    structured : bool — keep ``a_structured`` (a without w̄; identification needs it). False saves
        one (n, 3, 4) array: the passes then write a_structured + w̄ straight into ``a`` (as they
        do when every w̄ is 0, where ``a_structured`` is ``a`` itself)
    origins : Origins, optional — for a log evaluated in overlapping blocks (gaussian only): the
        value each filter subtracts first, recorded on the first block and reused on the others,
        so that each block's rows beyond the overlap are those of the whole log, bit for bit
    wheels : tuple of int, optional — evaluate only these wheels (indices into WHEELS); the
        others are unavailable (r, a NaN, reason "not evaluated"). Each wheel's residuals depend
        on its own signals and parameters and the vehicle's speed only, so an evaluated wheel's r
        and a are those of the full evaluation, bit for bit (its mask leaves out the other
        wheels' invalid samples); the ranking re-evaluates one wheel under a fault hypothesis
        of that wheel

    Returns
    -------
    ResidualSet
    """
    cfg = cfg if cfg is not None else load_config()
    log = compensate_latency(log, params.speed_latency)  # a late speed source, read that much later
    name = differentiator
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
    sup = supports(E, F)  # per ARR [samples]
    k_g = 2 * F.support  # the support of G = F∘F (r3); r1's wider E only widens r1's edge mask
    if n <= 2 * k_g + 1:
        raise LogError(f"log of {n} samples is shorter than the filter support ({2 * k_g + 1} samples)", path)

    N = float(params.vehicle.N)
    theta = [{k: params.nominal(k)[w] for k in model.CHAIN_KEYS} for w in range(4)]
    delta = [{k: params.bound(k)[w] for k in model.CHAIN_KEYS} for w in range(4)]
    wbar = params.unstructured()  # (4, 3)

    # shape (n, K, 4) with K = 3 ARRs, stored residual-major (each r[:, k, w] is contiguous: the
    # engine writes, and the alarm logic, the writers and the report read, one column at a time)
    K = len(model.ARRS)
    r = np.empty((K, 4, n)).transpose(2, 0, 1)
    a = np.empty((K, 4, n)).transpose(2, 0, 1)  # a_s + w̄, written by the same passes
    # one array for both when a_structured is not kept or w̄ = 0 (then a is a_structured to the
    # bit): the passes write a_s into it first, then a_s + w̄ over it (the same sample)
    a_s = np.empty((K, 4, n)).transpose(2, 0, 1) if structured and np.any(wbar) else a
    available = np.ones((K, 4), dtype=bool)
    reasons: dict[str, str] = {}

    # --- vehicle-level signals (shared by the tire term of every wheel) ----------------------
    speed = log.speed
    veh: VehicleMasks | None = None
    vw_all = None
    if speed is None or not np.isfinite(np.asarray(speed, dtype=float)).any():
        why = "no speed signal in the log" if speed is None else "speed signal has no finite sample"
        for k in _WITH_TIRE:
            available[k, :] = False
            r[:, k, :] = np.nan
            a_s[:, k, :] = np.nan
            a[:, k, :] = np.nan
            for w in WHEELS:
                reasons[f"{model.RESIDUALS[k]}_{w}"] = why + f" ({model.RESIDUALS[k]} needs the vehicle speed for the tire force)"
    else:
        v_raw = np.asarray(speed, dtype=float)
        v, bad_v = _fill_nonfinite(v_raw)
        (v0,) = F.apply(v, (0,), origin=None if origins is None else origins(("speed",), v))
        yaw0 = None
        if log.yaw_rate is not None:
            yaw, _bad_y = _fill_nonfinite(log.yaw_rate)
            (yaw0,) = F.apply(yaw, (0,), origin=None if origins is None else origins(("yaw_rate",), yaw))
        veh = vehicle_masks(log, v_raw, bad_v, cfg.processing.min_speed, max(sup[k] for k in _WITH_TIRE))
        vw_all = model.wheel_ground_speed(v0, yaw0, params.vehicle.track)  # (n, 4) F0·vw [m/s]
        del v, v_raw

    if wheels is not None:
        for w in sorted(set(range(4)) - {int(x) for x in wheels}):
            available[:, w] = False
            r[:, :, w] = np.nan
            a_s[:, :, w] = np.nan
            a[:, :, w] = np.nan
            for k in range(K):
                reasons.setdefault(f"{model.RESIDUALS[k]}_{WHEELS[w]}", "not evaluated")
    todo = [w for w in range(4) if available[:, w].any()]

    supply = float(params.vehicle.supply_voltage)
    roads = road_sets(cfg.uncertainty.road)  # the road surfaces r3's threshold holds on

    def wheel(w: int) -> tuple[np.ndarray, np.ndarray]:
        """Fill r, a_s, a of wheel w (its own columns); return its non-finite rows and saturation.

        Every array below is one wheel's column, vectorized over all samples."""
        raw: dict[str, np.ndarray] = {}
        bad = np.zeros(n, dtype=bool)
        for sig in model.WHEEL_SENSORS:
            raw[sig], bad_s = _fill_nonfinite(np.ascontiguousarray(getattr(log, sig)[:, w]))
            bad |= bad_s
        sat_w = np.abs(raw["voltage"]) >= (1.0 - cfg.processing.saturation_margin) * supply
        def origin(key: tuple, row: np.ndarray, w: int = w) -> float:
            assert origins is not None
            return origins((w, *key), row)

        x = WheelInputs(raw, E, F, N, origin if origins is not None else None)
        for k, arr in enumerate(model.ARRS):
            if available[k, w]:
                tire = None
                if arr.tire is not None:
                    assert vw_all is not None
                    (omega,) = x.filtered("F", "wheel_angle", (1,)).values()  # F1·θs [rad/s]
                    rhoF, dev = _tire_torque(w, omega, vw_all, params, roads)
                    del omega
                    absF = np.abs(rhoF)
                    (T,) = F.apply(rhoF, (0,), origin=x.origin("rhoF", rhoF))  # F0·(ρn·Fx)
                    (A,) = F.apply(absF, (0,), origin=x.origin("|rhoF|", absF))  # F0·|ρn·Fx|
                    (D,) = F.apply(dev, (0,), origin=x.origin("D", dev))  # F0·D
                    del absF
                    del rhoF, dev
                    tire = (float(arr.tire.sign), T, D, A, float(params.delta_Fx))
                # rk = Σ c·x [+ s·T],  ak = Σ |δ̄θ·θ·x| [+ F0·D + δ̄Fx·F0·|ρn·Fx|] + w̄k
                combine(r[:, k, w], a_s[:, k, w], a[:, k, w], model.kernel_terms(arr, theta[w], delta[w], N),
                        x.inputs(arr), float(wbar[w, k]), tire)
                del tire
            x.release(model.ARRS[k + 1:])
        return bad, sat_w

    # the four wheels are independent: run them on threads (the compiled filters release the GIL);
    # each writes only its own columns, so the result does not depend on the scheduling
    workers = max(1, min(4, os.cpu_count() or 1))
    if workers > 1 and n > 20000 and len(todo) > 1:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            per_wheel = list(pool.map(wheel, todo))
    else:
        per_wheel = [wheel(w) for w in todo]
    invalid = ~np.asarray(log.valid, dtype=bool)
    for bad, _ in per_wheel:
        invalid |= bad
    sat = np.zeros((n, 4), dtype=bool)  # (n, 4); a wheel not evaluated is unavailable anyway
    for w, (_, sw) in zip(todo, per_wheel, strict=True):
        sat[:, w] = sw

    time = np.asarray(log.time, dtype=float)
    masked, intervals = assemble_masks(time, r, a, available, invalid, sat, veh, sup, voltage=_WITH_VOLTAGE,
                                       tire=_WITH_TIRE, names=model.RESIDUALS, wheels=WHEELS)
    return ResidualSet(
        time=time, r=r, a_structured=a_s if structured else None, a=a, masked=masked, available=available,
        reasons=reasons, mask_intervals=intervals, differentiator=F.name, filter_s=sigma, support=F.support,
        time_scales=time_scales(E, F),  # type: ignore[arg-type]
    )

"""Identification: lift runs (and road drives) → nominal parameters and uncertainty bounds
(docs/design.md §5).

Pipeline, all four wheels:

1. **Input** (:mod:`._checks`): non-finite samples filled and marked invalid; logs whose time
   stamps jitter resampled onto a uniform grid (:func:`bgfdi_cli.logs.uniform_time_base`, shared
   with ``diagnose``; the residual engine sees the logs as ``diagnose`` will); lift runs that are
   not (speed, a loaded wheel) refused.
2. **Regressions** (:mod:`._regressors`): the model's lift regressions, eq1 → L, R, ke; eq2 with ke
   → Je, fe, K; eq3 with K → Js, fs; every term of an equation filtered by the same Gaussian
   (σ = 5 ms by default).
3. **Estimator** (``method``): ``ls`` batch least squares over all lift runs (default, the most
   accurate); ``rls`` recursive least squares with forgetting, ``gradient`` the paper's normalized
   gradient (:mod:`._recursive`).
4. **Structured bounds** (:mod:`._structured`): δ̄ = (max − mean)/θn of window estimates (and of
   the recursive trajectory), never below the configured floors. Runs that do not identify a
   wheel (one motor excited per run) are left out for it, with a note.
5. **Road drives** (``--road``, :mod:`._road`): rolling radius ρw per wheel, its bound and δv;
   without them δ̄ρ = (ρ − ρmin)/ρ of the configuration.
6. **Unstructured bounds** (:mod:`._unstructured`): w̄ from super-twisting observers, the residual
   engine's excess and the encoders' resolution, sized for the alarm persistence.

Rejection (:class:`~bgfdi_cli.errors.IdentificationError`, naming file, wheel, parameter and why):
see :mod:`._checks`; and a wheel that no run identifies: in each run, some parameter's relative
standard error (corrected for the filter's noise correlation) exceeds its limit (5 % for L, R,
ke, Je, K, Js; 50 % for fe, fs) or its estimate is not positive: not enough excitation.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.config import CHAIN_KEYS, ChainParams, VehicleConfig
from bgfdi_cli.errors import IdentificationError
from bgfdi_cli.identification._chain import initial_ratios
from bgfdi_cli.identification._checks import (
    check_filter_width,
    check_lift,
    check_period,
    same_period,
    sanitize,
)
from bgfdi_cli.identification._recursive import recursive_wheel
from bgfdi_cli.identification._regressors import default_sigma, filter_signals
from bgfdi_cli.identification._results import (
    METHODS,
    IdentificationResult,
    IdentifySettings,
    WheelResult,
    parameter_set,
)
from bgfdi_cli.identification._road import check_radius, road_radius
from bgfdi_cli.identification._streamed import (
    BLOCK_ROWS,
    STREAM_ROWS,
    BlockedRun,
    can_stream,
    lift_run_blocks,
    slice_blocks,
    unstructured_blocks,
)
from bgfdi_cli.identification._structured import (
    RESOLVE,
    WheelFit,
    fit_wheel,
    n_windows,
    structured_bounds,
    windows_in_bounds,
)
from bgfdi_cli.identification._unstructured import quantization_bounds, unstructured_bounds
from bgfdi_cli.identification._windows import lift_run_stats
from bgfdi_cli.logs import Log, uniform_time_base

__all__ = ["IdentificationResult", "identify"]


def identify(lift_logs: Sequence[Log | BlockedRun], cfg: VehicleConfig, settings: IdentifySettings | None = None,
             road_logs: Sequence[Log] = ()) -> IdentificationResult:
    """Identify every wheel's chain and its uncertainty bounds from lift runs (and road drives).

    Parameters
    ----------
    lift_logs : sequence of Log — calibration runs on the lift (Fx = 0), signals (n, 4); or of
        :func:`open_lift_run`'s results (a long run read in blocks, in bounded memory)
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
    # (a run read in blocks, BlockedRun, is already what identification sees: uniform, filled)
    lift_raw = [log if isinstance(log, BlockedRun) else sanitize(log) for log in lift_logs]
    road_raw = [sanitize(log) for log in road_logs]
    lifts = [log if isinstance(log, BlockedRun) else uniform_time_base(log) for log in lift_raw]
    roads = [uniform_time_base(log) for log in road_raw]
    dt = lifts[0].dt
    sigma = st.sigma_s if st.sigma_s is not None else default_sigma(dt)
    N = cfg.vehicle.N
    check_filter_width(lifts, dt, sigma)
    # long lift runs in blocks (bounded memory, ._streamed); the others whole
    blocked = {id(log): log.blocks if isinstance(log, BlockedRun) else slice_blocks(log)
               for orig, log in zip(lift_logs, lifts, strict=True) if _in_blocks(orig, log, st)}
    filt = {id(log): filter_signals(log, sigma, N) for log in (*lifts, *roads)
            if same_period(log, dt) and id(log) not in blocked}
    origins: dict[int, Any] = {}
    regs = []
    for log in lifts:
        path = log.provenance.path
        check_period(log, dt)
        nw = functools.partial(_windows_of, dt=dt, windows=st.windows, path=path)
        if id(log) in blocked:
            r, origins[id(log)] = lift_run_blocks(log, blocked[id(log)], N, sigma, nw, _rows(st))
        else:
            r = lift_run_stats(log, N, sigma, filt[id(log)], nw)
        check_lift(log, r, st)
        regs.append(r)
    for log in roads:
        check_period(log, dt, "the first lift run's")

    # structured: least squares per wheel over the runs that identify it, then the estimator
    notes: list[str] = []
    fits: list[WheelFit] = []
    for j, w in enumerate(WHEELS):
        fit, why = fit_wheel(j, w, regs, lifts, regs[0].corr_samples)
        fits.append(fit)
        notes += why
    wheels, traces = _structured(fits, cfg, st, dt)

    # road: rolling radius and speed uncertainty
    ps0 = parameter_set(cfg, wheels)
    dv = None
    latency = None
    if roads:  # the speed source's latency first: the rest of the calibration reads it compensated
        from bgfdi_cli.identification._latency import estimate_latency
        from bgfdi_cli.residuals import compensate_latency

        latency = estimate_latency(roads, ps0, filt)
        if latency is None:
            notes.append("speed latency not estimated: the road drives hold no acceleration above 1 m/s")
        shifted = [compensate_latency(log, latency) for log in roads]
        filt.update({id(b): filt[id(a)] for a, b in zip(roads, shifted, strict=True) if id(a) in filt})
        roads, road_raw = shifted, [compensate_latency(log, latency) for log in road_raw]
        rho, drho, dv = road_radius(roads, ps0, sigma, cfg, st.margin, filt)
        check_radius(rho, cfg, roads)
        wheels = {w: dataclasses.replace(wheels[w], rho=float(rho[j]), delta_rho=float(drho[j]))
                  for j, w in enumerate(WHEELS)}
        ps0 = parameter_set(cfg, wheels, dv)

    # unstructured bounds: observer and residual-engine candidates over all calibration data
    persistence = st.persistence
    ps_zero = parameter_set(cfg, wheels, dv, w=np.zeros((4, 3)))
    whole = [(log, raw) for log, raw in zip([*lifts, *roads], [*lift_raw, *road_raw], strict=True)
             if id(log) not in blocked]
    w_obs, w_res, (t_obs, d_obs) = unstructured_bounds(
        [a for a, _ in whole], [b for _, b in whole], ps0, ps_zero, cfg, st.margin, st.sto_tau_s, sigma, filt,
        persistence)
    for k, log in enumerate(lifts):
        if id(log) in blocked:
            wo, wr, tr = unstructured_blocks(log, blocked[id(log)], ps0, ps_zero, cfg, st.margin, st.sto_tau_s,
                                             sigma, origins[id(log)], persistence, _rows(st))
            w_obs, w_res = np.maximum(w_obs, wo), np.maximum(w_res, wr)
            if k == 0:  # the first log's observer trace
                t_obs, d_obs = tr
    for j, w in enumerate(WHEELS):
        traces[w]["observer"] = (t_obs, d_obs[:, :, j])
    w_q = quantization_bounds(ps0, cfg)
    wbar = np.maximum(np.maximum(w_obs, w_res), w_q)
    wheels = {w: dataclasses.replace(wheels[w], unstructured=tuple(float(x) for x in wbar[j]),
                                     w_observer=tuple(float(x) for x in w_obs[j]),
                                     w_residual=tuple(float(x) for x in w_res[j]),
                                     w_quantization=tuple(float(x) for x in w_q[j]))
              for j, w in enumerate(WHEELS)}
    sources = tuple(("lift", log.provenance.path, log.provenance.sha256) for log in lifts) + \
        tuple(("road", log.provenance.path, log.provenance.sha256) for log in roads)
    return IdentificationResult(wheels=wheels, method=st.method, sigma_s=sigma, sources=sources,
                                speed_uncertainty=dv, settings=st, traces=traces,
                                notes=tuple(notes), persistence_s=persistence,
                                rate_hz=round(1.0 / dt, 9), speed_latency=latency)


def _windows_of(m: int, dt: float, windows: int | None, path: str) -> int:
    return n_windows(m, dt, windows, path)


def _rows(st: IdentifySettings) -> int:
    return int(st.block_rows) if st.block_rows else BLOCK_ROWS


def _in_blocks(orig: Log, log: Log, st: IdentifySettings) -> bool:
    """Whether a lift run is identified in blocks: longer than STREAM_ROWS (or block_rows given),
    and one the block path takes (ls, no speed; ``log``, what identification sees, is ``orig``: no
    repaired samples, a uniform time base)."""
    if isinstance(log, BlockedRun):  # read in blocks: identified so (open_lift_run checked the rest)
        if st.method != "ls":
            raise IdentificationError(f"method {st.method} needs the run in memory: open it with "
                                      "open_lift_run(path, cfg, method)", log.provenance.path)
        return True
    if st.block_rows == 0 or not (st.block_rows or log.n > STREAM_ROWS):
        return False
    return log is orig and can_stream(log, st.method)


def _structured(fits: Sequence[WheelFit], cfg: VehicleConfig, st: IdentifySettings,
                dt: float) -> tuple[dict[str, WheelResult], dict[str, dict[str, Any]]]:
    """Each wheel's estimate (LS, or the recursive estimator's final value) and structured bounds,
    with the report's traces (the recursive trajectory, each regression's fit on the first run)."""
    floors = np.array([cfg.uncertainty.floor[k] for k in CHAIN_KEYS])
    init = initial_ratios(cfg.chain)
    rec: dict[int, tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]] = {}
    if st.method != "ls":
        # the recursive estimators (4 wheels × 3 regressions, compiled, GIL released) on two threads
        with ThreadPoolExecutor(2) as pool:
            rec = dict(enumerate(pool.map(lambda j: recursive_wheel(j, fits[j], init, st, dt, floors),
                                          range(4))))
    wheels: dict[str, WheelResult] = {}
    traces: dict[str, dict[str, Any]] = {}
    for j, w in enumerate(WHEELS):
        fit = fits[j]
        trace: dict[str, Any] = {}
        if st.method == "ls":
            theta = fit.theta
            delta = structured_bounds(theta, fit.rel, fit.windows, fit.windows_rel, None, floors)
        else:
            theta, delta, trace["trajectory"] = rec[j]
        # fits of the first run used (for the report)
        r0 = fit.runs[0]
        rows = r0.trace_rows()
        trace["fit"] = [(r0.time[rows], r0.lhs(eq, j)[rows], r0.psi(eq, j, rows) @ f.theta)
                        for eq, f in enumerate(fit.fits)]
        traces[w] = trace
        wheels[w] = WheelResult(
            params=ChainParams.from_array(theta), delta=ChainParams.from_array(delta),
            rel_se=ChainParams.from_array(fit.rel), window_estimates=fit.windows,
            window_rel_se=fit.windows_rel, unstructured=(0.0, 0.0, 0.0), w_observer=(0.0, 0.0, 0.0),
            w_residual=(0.0, 0.0, 0.0), window_in_delta=windows_in_bounds(fit.windows_rel, floors),
            window_rel_se_limit=ChainParams.from_array(RESOLVE * floors))
    return wheels, traces

"""``diagnose(log, params, settings, cfg) -> Diagnosis``: residuals, alarms and isolation of one log."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.config import VehicleConfig, load_config
from bgfdi_cli.diagnosis._alarms import episodes
from bgfdi_cli.diagnosis._result import AlarmEpisode, DiagnoseSettings, Diagnosis, Unavailable
from bgfdi_cli.logs import Log
from bgfdi_cli.logs._uniform import uniform_time_base
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.residuals import RESIDUALS, evaluate


def _check_settings(settings: DiagnoseSettings, path: str) -> None:
    from bgfdi_cli.errors import BgfdiError

    for name in ("persistence_s", "hold_s"):
        v = getattr(settings, name)
        if not (isinstance(v, int | float) and np.isfinite(v) and v >= 0):
            raise BgfdiError(f"{name.removesuffix('_s')} must be a finite time ≥ 0 s, got {v!r}")


def _check_calibration(settings: DiagnoseSettings, params: ParameterSet, path: str,
                       rate_hz: float | None = None) -> None:
    """Warn when the diagnosis is run with settings, or on a log, that the unstructured bounds
    were not sized for (``rate_hz``: the log's sample rate)."""
    import logging

    log = logging.getLogger("bgfdi")
    identified = params.meta.get("rate_hz")
    if (rate_hz and isinstance(identified, int | float) and not isinstance(identified, bool) and identified > 0
            and abs(rate_hz / float(identified) - 1.0) > 0.1):
        # the noise after differentiation, hence w̄, depends on the sample rate (w̄1 at 250 Hz
        # was 2-3x its 1 kHz value in an independent check)
        log.warning(f"{path}: the parameter file's w̄ were identified on {float(identified):.6g} Hz "
                    f"logs; this log is sampled at {rate_hz:.6g} Hz, where the noise after "
                    "differentiation differs: healthy data may alarm or faults be missed "
                    "(identify on logs at this rate)")
    calibrated = params.meta.get("persistence_s")
    if isinstance(calibrated, int | float) and settings.persistence_s < float(calibrated):
        log.warning(f"{path}: persistence {settings.persistence_s:g} s is below the "
                    f"{float(calibrated):g} s the parameter file's w̄ were identified for: healthy "
                    "data may alarm")
    if "method" in params.meta and settings.differentiator != "gaussian":
        log.warning(f"{path}: the parameter file's w̄ were identified with the gaussian "
                    f"differentiator (the one bgfdi identify uses); with {settings.differentiator} "
                    "healthy data may alarm (widen w1..w3 in the parameter file, or diagnose with "
                    "the gaussian differentiator)")


def assign_candidates(alarms: list[AlarmEpisode], fsm: Any) -> list[AlarmEpisode]:
    """Name the candidate faults of each episode (DESIGN §4).

    The pattern of an episode is every residual (``"r1_rl"``) with an episode overlapping it in
    time, [onset_s, end_s] (end_s None: to the end of the log); ``fsm.candidates(pattern)``.
    """
    if fsm is None or not alarms:
        return alarms
    lo = np.array([a.onset_s for a in alarms])
    hi = np.array([np.inf if a.end_s is None else a.end_s for a in alarms])
    names = [f"{a.residual}_{a.wheel}" for a in alarms]
    out = []
    for j, a in enumerate(alarms):
        overlap = (lo <= hi[j]) & (hi >= lo[j])
        pattern = {names[q] for q in np.flatnonzero(overlap)}
        out.append(AlarmEpisode(a.wheel, a.residual, a.start_s, a.end_s, a.onset_s, a.peak_ratio,
                                tuple(fsm.candidates(pattern))))
    return out


def diagnose(
    log: Log,
    params: ParameterSet,
    settings: DiagnoseSettings | None = None,
    cfg: VehicleConfig | None = None,
    *,
    ground_truth: Mapping[str, Any] | None = None,
) -> Diagnosis:
    """Diagnose one log: residuals and envelopes, alarm episodes, candidate faults.

    Parameters
    ----------
    log : Log
    params : ParameterSet — from ``bgfdi identify`` or the reference vehicle
    settings : DiagnoseSettings, optional — persistence, hold [s], differentiator, filter time scale
    cfg : VehicleConfig, optional — processing limits (default: the reference configuration)
    ground_truth : mapping, optional — the ground-truth document beside the log (for the report)

    Returns
    -------
    Diagnosis — residuals and thresholds shape (n, 3, 4), alarms sorted by raise time.
    """
    from bgfdi_cli.isolation import build_fsm

    cfg = cfg if cfg is not None else load_config()
    settings = settings if settings is not None else DiagnoseSettings()
    _check_settings(settings, log.provenance.path)
    _check_calibration(settings, params, log.provenance.path, 1.0 / log.dt if log.n > 1 else None)
    log = uniform_time_base(log)  # the differentiators assume uniform sampling
    rs = evaluate(log, params, settings, cfg, structured=False)  # the alarm logic needs a only
    time = rs.time
    raw: list[AlarmEpisode] = []
    for k in range(3):
        for w in range(4):
            if not rs.available[k, w]:
                continue
            for e in episodes(time, rs.r[:, k, w], rs.a[:, k, w], rs.masked[:, k, w],
                              settings.persistence_s, settings.hold_s):
                raw.append(AlarmEpisode(WHEELS[w], RESIDUALS[k], e.start_s, e.end_s, e.onset_s,
                                        e.peak_ratio, ()))
    raw.sort(key=lambda a: (a.start_s, WHEELS.index(a.wheel), a.residual))
    available = [f"{RESIDUALS[k]}_{WHEELS[w]}" for w in range(4) for k in range(3) if rs.available[k, w]]
    fsm = build_fsm(available, vehicle_signals=[s for s in ("speed", "yaw_rate") if s in log.vehicle])
    alarms = assign_candidates(raw, fsm)
    unavailable = tuple(Unavailable(name, reason) for name, reason in sorted(rs.reasons.items()))
    return Diagnosis(
        log=log,
        residuals=rs.r,
        thresholds=rs.a,
        masked=rs.masked,
        mask_intervals=rs.mask_intervals,
        alarms=tuple(alarms),
        unavailable=unavailable,
        params=params,
        settings=settings,
        fsm=fsm,
        ground_truth=ground_truth,
        extras={"filter_s": rs.filter_s, "differentiator": rs.differentiator, "support": rs.support,
                "time_scales": rs.time_scales},
    )

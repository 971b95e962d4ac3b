"""``diagnose(log, params, settings, cfg) -> Diagnosis``: residuals, alarms and isolation of one log.

Computes only: the output files are written by :mod:`bgfdi_cli.outputs`, the report by
:mod:`bgfdi_cli.report`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.config import VehicleConfig, load_config
from bgfdi_cli.diagnosis._alarms import episodes
from bgfdi_cli.diagnosis._ranking import rank_alarms
from bgfdi_cli.diagnosis._result import AlarmEpisode, DiagnoseSettings, Diagnosis, Unavailable
from bgfdi_cli.logs import Log, uniform_time_base
from bgfdi_cli.model import RESIDUALS
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.residuals import evaluate
from bgfdi_cli.truth import GroundTruth, truth_path

if TYPE_CHECKING:
    from bgfdi_cli.isolation import FaultSignatureMatrix
    from bgfdi_cli.logs import BlockedLog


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


def assign_candidates(alarms: list[AlarmEpisode], fsm: FaultSignatureMatrix | None) -> list[AlarmEpisode]:
    """Name the candidate faults of each episode (docs/design.md §4).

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
    log: Log | BlockedLog,
    params: ParameterSet,
    settings: DiagnoseSettings | None = None,
    cfg: VehicleConfig | None = None,
    *,
    ground_truth: GroundTruth | Mapping[str, Any] | None = None,
) -> Diagnosis:
    """Diagnose one log: residuals and envelopes, alarm episodes, candidate faults ranked most
    likely first with the first one's estimated magnitude (:func:`rank_alarms`).

    Parameters
    ----------
    log : Log, or a BlockedLog (:func:`bgfdi_cli.logs.open_log`): then diagnosed block by block
        in bounded memory (:func:`diagnose_blocks`, the same result), or read whole when the
        settings need the whole log
    params : ParameterSet — from ``bgfdi identify`` or the reference vehicle
    settings : DiagnoseSettings, optional — persistence, hold [s], differentiator, filter time scale
    cfg : VehicleConfig, optional — processing limits (default: the reference configuration)
    ground_truth : GroundTruth, optional — the ground truth of the log (carried to the outputs and
        the report); a mapping is the document as the writers build it, read by
        :meth:`GroundTruth.from_dict`

    Returns
    -------
    Diagnosis — residuals and thresholds shape (n, 3, 4), alarms sorted by raise time.
    """
    from bgfdi_cli.isolation import build_fsm
    from bgfdi_cli.logs import BlockedLog, StreamUnsupported

    if isinstance(log, BlockedLog):
        from bgfdi_cli.diagnosis._stream import diagnose_blocks

        try:
            return diagnose_blocks(log, params, settings, cfg, ground_truth=ground_truth)
        except StreamUnsupported:
            log = log.read_whole()
    cfg = cfg if cfg is not None else load_config()
    settings = settings if settings is not None else DiagnoseSettings()
    if ground_truth is not None and not isinstance(ground_truth, GroundTruth):
        ground_truth = GroundTruth.from_dict(ground_truth, truth_path(log.provenance.path))
    _check_settings(settings, log.provenance.path)
    _check_calibration(settings, params, log.provenance.path, 1.0 / log.dt if log.n > 1 else None)
    log = uniform_time_base(log)  # the differentiators assume uniform sampling
    rs = evaluate(log, params, cfg, differentiator=settings.differentiator, filter_s=settings.filter_s,
                  structured=False)  # the alarm logic needs a only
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
    alarms, diagnoses = rank_alarms(assign_candidates(raw, fsm), fsm, log, params, cfg,
                                    differentiator=rs.differentiator, filter_s=rs.filter_s, support=rs.support)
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
        differentiator=rs.differentiator,
        filter_s=rs.filter_s,
        support=rs.support,
        time_scales=rs.time_scales,
        ground_truth=ground_truth,
        diagnoses=tuple(diagnoses),
    )

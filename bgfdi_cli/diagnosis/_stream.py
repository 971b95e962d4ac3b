"""``diagnose_blocks(blocked, params, …) -> Diagnosis``: :func:`._diagnose.diagnose` of a long log
in bounded memory, with the same result.

The log comes in overlapping blocks (:func:`bgfdi_cli.logs.open_blocks`); each block's residuals
are computed by the engine with the whole log's filter origins (:class:`~bgfdi_cli.residuals.Origins`),
so the rows of each block beyond the overlap are the whole log's bit for bit; the overlap covers
the widest filter (r1's, R1_SCALE·σ) and the masks' widening, plus the speed latency. Carried from
block to block: the alarm state of the 12 columns (:class:`._alarm_stream.EpisodeTracker`), the
mask intervals (merged where they meet at a block edge). The residuals, thresholds, masks and the
log's signals go to files (:mod:`._spill`) and come back as memory maps: the ranking re-runs the
engine on the alarm windows from them, the writers and the report read them a window at a time.
Memory: the time column and the loader's per-row masks (~20 bytes a row) plus one block.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import tempfile
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from bgfdi_cli import WHEELS, cancel
from bgfdi_cli._spill import Spill, trim_heap
from bgfdi_cli.config import VehicleConfig, load_config
from bgfdi_cli.diagnosis._alarm_stream import EpisodeTracker, tolerance
from bgfdi_cli.diagnosis._diagnose import _check_calibration, _check_settings, assign_candidates
from bgfdi_cli.diagnosis._ranking import rank_alarms
from bgfdi_cli.diagnosis._result import AlarmEpisode, DiagnoseSettings, Diagnosis, Unavailable
from bgfdi_cli.logs import Log
from bgfdi_cli.model import RESIDUALS
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.truth import GroundTruth, truth_path

if TYPE_CHECKING:
    from bgfdi_cli.logs import BlockedLog

#: rows per block (the engine's temporaries: ~1.2 kB a row)
BLOCK_ROWS = 1 << 18


def overlap_rows(dt: float, filter_s: float, latency_s: float | None) -> int:
    """Rows of context on each side of a block: twice r1's filter support (R1_SCALE·σ, which is
    wider than r3's 2·5σ), plus the speed latency [samples]."""
    from bgfdi_cli.filters import edge
    from bgfdi_cli.residuals import R1_SCALE

    base = max(edge(dt, R1_SCALE * filter_s), 2 * edge(dt, filter_s))
    return 2 * base + int(math.ceil(abs(latency_s or 0.0) / dt)) + 8


class _Intervals:
    """Mask intervals of each block's own rows, merged where a run crosses a block edge."""

    def __init__(self) -> None:
        self.done: list[tuple[str, float, float, str]] = []
        self._open: dict[tuple[str, str], tuple[float, float]] = {}  # ending at the last block's end

    def add(self, time: np.ndarray, start: int, lo: int, hi: int,
            intervals: tuple[tuple[str, float, float, str], ...]) -> None:
        """``intervals`` of a block whose arrays start at row ``start``, own rows [lo, hi)."""
        t_lo, t_hi = float(time[lo - start]), float(time[hi - 1 - start])
        still: dict[tuple[str, str], tuple[float, float]] = {}
        for name, s, e, reason in intervals:
            if e < t_lo or s > t_hi:
                continue
            s, e = max(s, t_lo), min(e, t_hi)
            key = (name, reason)
            if s == t_lo and key in self._open:  # the run goes on from the last block
                s = self._open.pop(key)[0]
            if e == t_hi:
                still[key] = (s, e)
            else:
                self.done.append((name, s, e, reason))
        self.done.extend((n, s, e, r) for (n, r), (s, e) in self._open.items())
        self._open = still

    def finish(self) -> tuple[tuple[str, float, float, str], ...]:
        self.done.extend((n, s, e, r) for (n, r), (s, e) in self._open.items())
        self._open = {}
        return tuple(sorted(self.done, key=lambda t: (t[0], t[1], t[3])))


def diagnose_blocks(
    blocked: BlockedLog,
    params: ParameterSet,
    settings: DiagnoseSettings | None = None,
    cfg: VehicleConfig | None = None,
    *,
    ground_truth: GroundTruth | Mapping[str, Any] | None = None,
    rows: int | None = None,
    spill_dir: str | None = None,
) -> Diagnosis:
    """:func:`~bgfdi_cli.diagnosis.diagnose` of a log read in blocks of ``rows`` rows: the same
    :class:`Diagnosis` (``rows`` default :data:`BLOCK_ROWS`; its arrays memory maps of files in a folder under ``spill_dir``, default the
    system's temporary folder, removed before returning: the maps stay readable).

    Raises StreamUnsupported (:mod:`bgfdi_cli.logs`) for a differentiator other than gaussian (the
    super-twisting observer is causal with a state; Savitzky–Golay has no origin parameter).
    """
    from bgfdi_cli.isolation import build_fsm
    from bgfdi_cli.logs import StreamUnsupported
    from bgfdi_cli.residuals import Origins, default_filter_s, evaluate

    cfg = cfg if cfg is not None else load_config()
    settings = settings if settings is not None else DiagnoseSettings()
    path = blocked.provenance.path
    if ground_truth is not None and not isinstance(ground_truth, GroundTruth):
        ground_truth = GroundTruth.from_dict(ground_truth, truth_path(path))
    _check_settings(settings, path)
    if settings.differentiator != "gaussian":
        raise StreamUnsupported(f"the {settings.differentiator} differentiator runs on the whole log")
    n, dt = blocked.n, blocked.dt
    rows = rows if rows is not None else BLOCK_ROWS
    _check_calibration(settings, params, path, 1.0 / dt if n > 1 else None)
    sigma = float(settings.filter_s) if settings.filter_s is not None else \
        default_filter_s(dt, cfg.sensors.motor_counts_per_rev)
    ov = min(overlap_rows(dt, sigma, params.speed_latency), rows)
    time = blocked.time
    eps = tolerance(time[0], time[-1])
    trackers = [[EpisodeTracker(settings.persistence_s, settings.hold_s, eps) for _ in WHEELS] for _ in RESIDUALS]
    folder = tempfile.mkdtemp(prefix="bgfdi-stream-", dir=spill_dir)
    try:
        spill = Spill(folder, n)
        for name, cols, typ in (("r", 12, float), ("a", 12, float), ("m", 12, bool),
                                ("voltage", 4, float), ("current", 4, float), ("motor_angle", 4, float),
                                ("wheel_angle", 4, float), *((f"v_{s}", 1, float) for s in blocked.vehicle)):
            spill.create(name, cols, typ)
        origins = Origins()
        intervals = _Intervals()
        first = None
        for b in blocked.blocks(rows, ov):
            cancel.checkpoint()  # a safe point between blocks (Ctrl-C: the spill folder is removed)
            rs = evaluate(b.log, params, cfg, differentiator=settings.differentiator, filter_s=sigma,
                          structured=False, origins=origins)
            if first is None:  # what every block has alike (not its arrays)
                first = dataclasses.replace(rs, time=rs.time[:0].copy(), r=rs.r[:0].copy(), a_structured=None,
                                            a=rs.a[:0].copy(), masked=rs.masked[:0].copy(), mask_intervals=())
            own = b.inner
            t = b.log.time[own]
            r, a, m = rs.r[own], rs.a[own], rs.masked[own]
            for k in range(len(RESIDUALS)):
                for w in range(len(WHEELS)):
                    if rs.available[k, w]:
                        trackers[k][w].feed(b.lo, t, r[:, k, w], a[:, k, w], m[:, k, w])
            intervals.add(b.log.time, b.start, b.lo, b.hi, rs.mask_intervals)
            spill.write("r", b.lo, r.reshape(-1, 12))
            spill.write("a", b.lo, a.reshape(-1, 12))
            spill.write("m", b.lo, m.reshape(-1, 12))
            for sig in ("voltage", "current", "motor_angle", "wheel_angle"):
                spill.write(sig, b.lo, getattr(b.log, sig)[own])
            for s in blocked.vehicle:
                spill.write(f"v_{s}", b.lo, b.log.vehicle[s][own])
            del rs, r, a, m, b
            trim_heap()  # the block's arrays are freed: give their pages back
        spill.close()
        assert first is not None
        shape = (n, len(RESIDUALS), len(WHEELS))
        r_all, a_all, m_all = (spill.open(x, shape) for x in ("r", "a", "m"))
        log = Log(time=time, **{s: spill.open(s) for s in ("voltage", "current", "motor_angle", "wheel_angle")},
                  vehicle={s: spill.open(f"v_{s}") for s in blocked.vehicle}, valid=blocked.valid,
                  masked=blocked.masked, provenance=blocked.provenance, vehicle_valid=blocked.vehicle_valid)
    finally:
        shutil.rmtree(folder, ignore_errors=True)  # the maps keep their (unlinked) files
    log.__dict__["dt"] = dt  # Log.dt is a cached_property: the whole log's median period
    available = first.available
    raw: list[AlarmEpisode] = []
    for k in range(len(RESIDUALS)):
        for w in range(len(WHEELS)):
            if not available[k, w]:
                continue
            for e in trackers[k][w].finish():
                raw.append(AlarmEpisode(WHEELS[w], RESIDUALS[k], e.start_s, e.end_s, e.onset_s, e.peak_ratio, ()))
    raw.sort(key=lambda x: (x.start_s, WHEELS.index(x.wheel), x.residual))
    names = [f"{RESIDUALS[k]}_{WHEELS[w]}" for w in range(4) for k in range(3) if available[k, w]]
    fsm = build_fsm(names, vehicle_signals=[s for s in ("speed", "yaw_rate") if s in log.vehicle])
    alarms, diagnoses = rank_alarms(assign_candidates(raw, fsm), fsm, log, params, cfg,
                                    differentiator=first.differentiator, filter_s=first.filter_s,
                                    support=first.support)
    trim_heap()
    return Diagnosis(
        log=log, residuals=r_all, thresholds=a_all, masked=m_all, mask_intervals=intervals.finish(),
        alarms=tuple(alarms), unavailable=tuple(Unavailable(nm, why) for nm, why in sorted(first.reasons.items())),
        params=params, settings=settings, fsm=fsm, differentiator=first.differentiator, filter_s=first.filter_s,
        support=first.support, time_scales=first.time_scales, ground_truth=ground_truth,
        diagnoses=tuple(diagnoses),
    )

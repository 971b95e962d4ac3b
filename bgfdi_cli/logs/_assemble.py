"""From raw source streams (CSV table, MCAP topics) to one :class:`Log` on one time base.

What happens here, in order (docs/design.md §1):

1. required signals present? (all missing ones are named in one error);
2. the time base is that of the source feeding ``voltage_fl`` (the CSV table, or ``/traction/fl``);
   other sources with different timestamps (other traction topics with their own jitter, the
   50 Hz ``/vehicle/state``) are interpolated linearly onto it; samples outside a source's span
   are NaN;
3. NaN/inf runs become masked intervals (``"nan current_rl"``), filled by linear interpolation so
   that the residual engine's convolutions do not spread NaNs, with ``valid`` (required signals)
   or ``vehicle_valid`` (vehicle signals) False there; a required signal missing in more than
   ``processing.mostly_missing`` of the samples is an error;
4. time steps longer than ``processing.gap_periods`` median periods become ``"gap"`` intervals.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.config import VEHICLE_SIGNALS, ProcessingConfig
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._formats import REQUIRED_SIGNALS
from bgfdi_cli.logs._types import Log, MaskedInterval, Provenance, SourceInfo


@dataclass
class RawSource:
    """One source stream: strictly increasing time [s] (m,) and canonical signals, each (m,)."""

    name: str
    time: np.ndarray
    signals: dict[str, np.ndarray]


@dataclass
class RawLog:
    """What a format reader found, before alignment."""

    path: str
    sha256: str
    format: str
    sources: list[RawSource]
    #: canonical signal → where the signal map says it comes from, in words (for errors)
    expected: Mapping[str, str]
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    metadata: dict[str, str] = field(default_factory=dict)
    start_ns: int | None = None


def _fmt_t(t: float) -> str:
    return f"{t:.6g} s"


def _runs(bad: np.ndarray) -> list[tuple[int, int]]:
    """Index runs [i0, i1] (inclusive) where ``bad`` is True."""
    if not bad.any():
        return []
    b = np.concatenate(([False], bad, [False])).astype(np.int8)
    d = np.diff(b)
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _fill(x: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """Linear interpolation over the bad samples (held constant beyond the last good ones)."""
    idx = np.arange(x.shape[0])
    good = ~bad
    out = x.copy()
    out[bad] = np.interp(idx[bad], idx[good], x[good])
    return out


def _missing(t: np.ndarray, v: np.ndarray, period: float,
             gap_periods: float) -> tuple[np.ndarray, np.ndarray, float | None]:
    """Missing values of one signal on the time base: (filled values, bad mask, sparse rate).

    A *sparse* signal — finite only every k-th sample, as a 50 Hz speed column in a 1 kHz CSV —
    is interpolated linearly between its own samples; only its gaps (longer than ``gap_periods``
    of its own spacing) and the stretches beyond its first/last sample are bad. Otherwise every
    NaN/inf sample is bad and filled by linear interpolation.
    """
    finite = np.isfinite(v)
    nfin = int(np.count_nonzero(finite))
    if nfin == v.shape[0]:
        return v, np.zeros(v.shape[0], dtype=bool), None
    if nfin < 2:
        return v, ~finite, None
    idx = np.flatnonzero(finite)
    tf = t[idx]
    spacing = float(np.median(np.diff(tf)))
    if spacing <= 1.5 * period:
        bad = ~finite
        return _fill(v, bad), bad, None
    filled = np.interp(t, tf, v[idx])
    seg = np.clip(np.searchsorted(tf, t, side="right") - 1, 0, tf.shape[0] - 2)
    in_gap = ((tf[seg + 1] - tf[seg]) > gap_periods * spacing) & (t > tf[seg]) & (t < tf[seg + 1])
    beyond = (t < tf[0] - spacing) | (t > tf[-1] + spacing)
    return filled, ~finite & (in_gap | beyond), 1.0 / spacing


def _rate(t: np.ndarray) -> float:
    return float(1.0 / np.median(np.diff(t))) if t.shape[0] > 1 else 0.0


def _source_info(src: RawSource, signals: tuple[str, ...]) -> SourceInfo:
    t = src.time
    d = np.diff(t)
    med = float(np.median(d)) if d.size else 0.0
    return SourceInfo(
        name=src.name, n_samples=int(t.shape[0]), rate_hz=1.0 / med if d.size else 0.0, signals=signals,
        start_s=float(t[0]), end_s=float(t[-1]), max_step_s=float(d.max()) if d.size else 0.0,
        jitter_s=float(np.median(np.abs(d - med))) if d.size else 0.0,
    )


def _same_time(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= tol))


@dataclass
class Alignment:
    """Steps 1 and 2 decided from the sources' time stamps alone (no values read): the time base
    and, per source feeding signals, whether its values are taken as they are or interpolated."""

    t: np.ndarray  # (n,) the time base [s]
    base: RawSource  # the source of voltage_fl
    keep: np.ndarray | None  # (base samples,) bool: base samples in the time base; None = all
    period: float  # median step of t [s]
    owner: dict[str, RawSource]  # canonical signal → the source feeding it
    #: (source, the signals it feeds, None when its samples are the time base's, else the (n,)
    #: bool mask of time-base samples outside its span or in its gaps: NaN there)
    feeds: list[tuple[RawSource, list[str], np.ndarray | None]]
    notes: list[str]  # the reader's notes, then the trimming and the interpolations, in words


def align(raw: RawLog, proc: ProcessingConfig) -> Alignment:
    """Steps 1 and 2 of :func:`assemble` on the sources' ``time`` and signal names only.

    Raises
    ------
    LogError
        Missing required signals (all named), no common span, too few samples.
    """
    path = raw.path
    owner: dict[str, RawSource] = {}
    for src in raw.sources:
        for sig in src.signals:
            owner.setdefault(sig, src)
    missing = [s for s in REQUIRED_SIGNALS if s not in owner]
    if missing:
        listed = ", ".join(f"{s} ({raw.expected[s]})" if raw.expected.get(s, s) != s else s
                           for s in missing)
        raise LogError(f"missing required signal{'s' if len(missing) > 1 else ''}: {listed}", path)

    base = owner["voltage_fl"]
    t = base.time
    notes = list(raw.notes)
    # the time base covers only the span where every required source has data (a truncated
    # MCAP can end with a sample on /traction/fl whose fr/rl/rr messages were lost); within half
    # a period of that span the nearest value is held
    keep = None
    required_sources = {id(owner[s]): owner[s] for s in REQUIRED_SIGNALS}.values()
    if len(required_sources) > 1 and t.shape[0] > 1:
        half = 0.5 * float(np.median(np.diff(t)))
        lo = max(float(src.time[0]) for src in required_sources)
        hi = min(float(src.time[-1]) for src in required_sources)
        keep = (t >= lo - half) & (t <= hi + half)
        if lo > hi + 2 * half:
            spans = ", ".join(f"{src.name} [{_fmt_t(src.time[0])}, {_fmt_t(src.time[-1])}]"
                              for src in required_sources)
            raise LogError(f"the sources of the required signals have no time span in common: {spans}", path)
        if keep.all():
            keep = None
        else:
            k0 = int(np.argmax(keep)) if keep.any() else t.shape[0]
            k1 = t.shape[0] - k0 - int(np.count_nonzero(keep))
            notes.append(f"time base trimmed to the span common to all traction sources "
                         f"[{_fmt_t(lo)}, {_fmt_t(hi)}]: {k0} samples dropped at the start, "
                         f"{k1} at the end")
            t = t[keep]
    n = t.shape[0]
    if n < max(proc.min_samples, 2):
        raise LogError(f"too few samples: {n} (at least {max(proc.min_samples, 2)} needed)", path)
    period = float(np.median(np.diff(t)))
    tol = 0.01 * period

    # ---- 2. alignment onto the base time base
    feeds: list[tuple[RawSource, list[str], np.ndarray | None]] = []
    for src in raw.sources:
        sigs = [s for s in src.signals if owner[s] is src]
        if not sigs:
            continue
        if src is base or _same_time(src.time, t, tol):
            feeds.append((src, sigs, None))
            continue
        # within one of the source's own periods beyond its span the end value is held (np.interp);
        # farther out there is no data: NaN, masked below
        hold = (float(np.median(np.diff(src.time))) if src.time.shape[0] > 1 else tol) \
            if any(s in VEHICLE_SIGNALS for s in sigs) else 0.5 * period
        out = (t < src.time[0] - hold - tol) | (t > src.time[-1] + hold + tol)
        # and no interpolation across the source's own gaps (e.g. lost /traction/rr messages)
        in_gap = np.zeros(n, dtype=bool)
        if src.time.shape[0] > 2:
            ds = np.diff(src.time)
            sgap = ds > proc.gap_periods * float(np.median(ds))
            if sgap.any():
                seg = np.clip(np.searchsorted(src.time, t, side="right") - 1, 0, ds.shape[0] - 1)
                in_gap = sgap[seg] & (t > src.time[seg] + tol) & (t < src.time[seg + 1] - tol)
                out |= in_gap
        feeds.append((src, sigs, out))
        outside = int(np.count_nonzero(out & ~in_gap))
        what = (f"{', '.join(sigs)} from {src.name} ({src.time.shape[0]} samples at "
                f"{_rate(src.time):.4g} Hz) interpolated linearly onto {base.name}'s time base "
                f"({_rate(t):.4g} Hz)")
        if src.time.shape == t.shape:
            off = float(np.median(src.time - t))
            what += f"; its timestamps differ from {base.name}'s (median offset {off * 1e3:.3g} ms)"
        if outside:
            what += f"; {outside} samples outside its span [{_fmt_t(src.time[0])}, {_fmt_t(src.time[-1])}]"
        if in_gap.any():
            what += f"; {int(np.count_nonzero(in_gap))} samples fall in gaps of {src.name}, not interpolated"
        notes.append(what)
    return Alignment(t, base, keep, period, owner, feeds, notes)


def source_infos(sources: list[RawSource], owner: Mapping[str, RawSource],
                 kept: set[str] | frozenset[str]) -> tuple[SourceInfo, ...]:
    """The provenance's description of each source, with the signals it feeds among ``kept``."""
    return tuple(_source_info(src, tuple(s for s in src.signals if owner[s] is src and s in kept))
                 for src in sources)


@dataclass
class Masks:
    """Steps 3 and 4 of :func:`assemble`: where the signals are invalid, in words too."""

    valid: np.ndarray  # (n,) bool: every required signal valid, not next to a gap
    vehicle: list[str]  # the vehicle signals with a value somewhere, in VEHICLE_SIGNALS order
    vehicle_bad: dict[str, np.ndarray]  # vehicle signal → (n,) bool where invalid (those with any)
    masked: list[MaskedInterval]  # sorted
    notes: list[str]
    warnings: list[str]


#: what a signal's missing samples are: (bad (n,) bool or None for none, the sparse rate [Hz] or
#: None), or None for a vehicle signal with no value at all (see :func:`_missing`)
Judge = Callable[[str], "tuple[np.ndarray | None, float | None] | None"]


def mask_missing(t: np.ndarray, period: float, proc: ProcessingConfig, path: str, judge: Judge,
                 vehicle_signals: list[str]) -> Masks:
    """Steps 3 and 4 of :func:`assemble` from each signal's missing samples (``judge``): the
    required signals' NaN/inf runs and gaps in ``t`` make ``valid`` False, the vehicle signals'
    their own ``vehicle_bad``; the masked intervals and the notes and warnings that say so.

    Raises
    ------
    LogError
        A required signal mostly missing (``proc.mostly_missing``).
    """
    n = t.shape[0]
    notes: list[str] = []
    warnings: list[str] = []
    valid = np.ones(n, dtype=bool)
    runs_by_span: dict[tuple[int, int], list[str]] = {}
    sparse: dict[str, float] = {}
    for s in REQUIRED_SIGNALS:
        bad, rate = judge(s)  # type: ignore[misc]
        nbad = 0 if bad is None else int(np.count_nonzero(bad))
        if rate is not None:
            sparse[s] = rate
        if nbad == 0:
            continue
        if nbad > proc.mostly_missing * n or nbad == n:
            raise LogError(
                f"required signal {s} is missing (empty, NaN or inf) in {nbad} of {n} samples "
                f"({100.0 * nbad / n:.0f} %, limit {100.0 * proc.mostly_missing:.0f} %)", path)
        valid &= ~bad  # type: ignore[operator]
        for span in _runs(bad):  # type: ignore[arg-type]
            runs_by_span.setdefault(span, []).append(s)
    vehicle: list[str] = []
    vehicle_bad: dict[str, np.ndarray] = {}
    for s in vehicle_signals:
        got = judge(s)
        if got is None:
            warnings.append(f"{s} has no value in the log; treated as not logged")
            continue
        vehicle.append(s)
        bad, rate = got
        if rate is not None:
            sparse[s] = rate
        nbad = 0 if bad is None else int(np.count_nonzero(bad))
        if nbad:
            if nbad > proc.mostly_missing * n:
                warnings.append(f"{s} is missing in {nbad} of {n} samples ({100.0 * nbad / n:.0f} %)")
            vehicle_bad[s] = bad  # type: ignore[assignment]
            for span in _runs(bad):  # type: ignore[arg-type]
                runs_by_span.setdefault(span, []).append(s)
    by_rate: dict[str, list[str]] = {}
    for s, rate in sparse.items():
        by_rate.setdefault(f"{rate:.4g}", []).append(s)
    for rate, sigs in by_rate.items():
        notes.append(f"{', '.join(sigs)}: logged in only some rows (~{rate} Hz); interpolated "
                     f"linearly between the logged values")
    masked = [MaskedInterval(float(t[i0]), float(t[i1]), "nan " + ", ".join(sigs))
              for (i0, i1), sigs in runs_by_span.items()]
    if runs_by_span:
        nreq = int(np.count_nonzero(~valid))
        nrun = len(runs_by_span)
        notes.append(f"{nrun} run{'s' if nrun > 1 else ''} of missing values (empty, NaN, inf, or "
                     f"outside a topic's span) masked and filled by linear interpolation "
                     f"({nreq} samples of required signals invalid)")

    # ---- 4. gaps in time
    dt = np.diff(t)
    gaps = np.flatnonzero(dt > proc.gap_periods * period)
    for i in gaps.tolist():
        masked.append(MaskedInterval(float(t[i]), float(t[i + 1]), "gap"))
    if gaps.size:
        valid[gaps] = False
        valid[gaps + 1] = False
        longest = float(dt[gaps].max())
        notes.append(f"{gaps.size} gap{'s' if gaps.size > 1 else ''} in time longer than "
                     f"{proc.gap_periods:g} sample periods ({proc.gap_periods * period * 1e3:.3g} ms) "
                     f"masked; longest {longest:.6g} s")
    masked.sort(key=lambda m: (m.start_s, m.end_s, m.reason))
    return Masks(valid, vehicle, vehicle_bad, masked, notes, warnings)


def assemble(raw: RawLog, proc: ProcessingConfig) -> Log:
    """Align the raw sources onto one time base, mask gaps and NaN runs, build the :class:`Log`.

    Raises
    ------
    LogError
        Missing required signals (all named), too few samples, a required signal mostly missing.
    """
    path = raw.path
    al = align(raw, proc)
    t, keep, owner, period, notes = al.t, al.keep, al.owner, al.period, al.notes
    n = t.shape[0]
    warnings = list(raw.warnings)
    values: dict[str, np.ndarray] = {}
    for src, sigs, out in al.feeds:
        for s in sigs:
            if out is None:
                v = np.asarray(src.signals[s], dtype=float)
                values[s] = v[keep] if src is al.base and keep is not None else v
            else:
                v = np.interp(t, src.time, src.signals[s])
                v[out] = np.nan
                values[s] = v

    # ---- 3. NaN/inf runs, 4. gaps in time
    def judge(s: str) -> tuple[np.ndarray, float | None] | None:
        if s in VEHICLE_SIGNALS and not np.isfinite(values[s]).any():
            return None
        values[s], bad, rate = _missing(t, values[s], period, proc.gap_periods)
        return bad, rate

    mk = mask_missing(t, period, proc, path, judge, [s for s in VEHICLE_SIGNALS if s in values])
    valid, masked = mk.valid, mk.masked
    notes += mk.notes
    warnings += mk.warnings
    vehicle = {s: values[s] for s in mk.vehicle}
    vehicle_valid = {s: ~b for s, b in mk.vehicle_bad.items()}

    def stack(stem: str) -> np.ndarray:
        """The four wheels' columns as one column-major (n, 4) array: every wheel's column is
        contiguous, as the residual engine and identification read them (C order made the engine
        copy each column first and stride through it elsewhere: 1.02 → 0.89 s of CPU on 10⁶ rows)."""
        cols = [values[f"{stem}_{w}"] for w in WHEELS]
        rows = cols[0].base  # a column view of a (4, n) row-major array, i.e. of its (n, 4) .T
        # a reader that delivered the four wheels as the columns of one such array, untouched
        # here (no trimming, nothing filled in): that array is the result, without a copy
        if isinstance(rows, np.ndarray) and rows.dtype == np.float64 and rows.shape == (len(WHEELS), n) \
                and rows.flags.c_contiguous:
            block = rows.T
            if all(c.base is rows and c.shape == (n,) and c.strides == block[:, j].strides
                   and c.__array_interface__["data"][0] == block[:, j].__array_interface__["data"][0]
                   for j, c in enumerate(cols)):
                return block
        out = np.empty((len(WHEELS), n)).T
        for j, c in enumerate(cols):
            out[:, j] = c
        return out

    sources = source_infos(raw.sources, owner, {*REQUIRED_SIGNALS, *vehicle})
    return Log(
        time=np.ascontiguousarray(t, dtype=float),
        voltage=stack("voltage"),
        current=stack("current"),
        motor_angle=stack("motor_angle"),
        wheel_angle=stack("wheel_angle"),
        vehicle=vehicle,
        valid=valid,
        masked=tuple(masked),
        provenance=Provenance(
            path=raw.path, sha256=raw.sha256, format=raw.format, sources=sources,
            notes=tuple(notes), warnings=tuple(warnings), metadata=dict(raw.metadata),
            start_ns=raw.start_ns,
        ),
        vehicle_valid=vehicle_valid,
    )

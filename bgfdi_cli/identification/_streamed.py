"""A lift run identified in blocks of rows, in memory bounded by the block size (docs/design.md §5, §8).

The whole-run computations of :mod:`._windows` and :mod:`._unstructured`, block after block:

1. **window statistics**: each block filtered with the whole run's origins
   (:func:`~._regressors.filter_origins`) and an overlap of one filter edge on each side, so its
   own rows are filtered bit for bit as the whole run is; ΨᵀΨ, Ψᵀy, yᵀy of each window continue
   from block to block (:class:`~._windows.GramSums`): the same sums in the same order, the same
   bits. The report's fit traces keep every ⌊m/4000⌋-th kept sample;
2. **residual peaks and the residual engine** (after the least squares, which they need): the
   peaks |rk| of the consistent-filter residuals (a maximum, exact in any order) and the residual
   engine (:func:`bgfdi_cli.residuals.evaluate`) on each block with an overlap of its support;
   the sustained peak of its excess |r| − a_structured carried across blocks
   (:class:`~._peaks.RunningPeak`, exact);
3. **observers**: the super-twisting observers' state carried from block to block
   (:func:`~._observer._three_observers`), their sustained peaks carried as in 2.

What scales with the run is a few bytes a row (the validity and kept-sample masks) and its time
stamps. Every
number is the whole-run path's bit for bit (the residual engine too: its filter origins are the
run's, :class:`bgfdi_cli.residuals.Origins`). Not in blocks (the whole-run path): the recursive
estimators (their trajectories are the run's length), runs with a speed signal, runs with
non-finite samples or a jittering time base.

The blocks come from a log in memory (:func:`slice_blocks`) or from the block reader
(:func:`open_lift_run`, :func:`bgfdi_cli.logs.open_blocks`), which never holds the raw log whole.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bgfdi_cli._memory import release_free_heap
from bgfdi_cli.config import VehicleConfig
from bgfdi_cli.filters import edge
from bgfdi_cli.identification._peaks import RunningPeak, window_samples
from bgfdi_cli.identification._regressors import FilteredSignals, filter_origins, filter_signals, kept_samples
from bgfdi_cli.identification._unstructured import WheelObserver, settle_samples
from bgfdi_cli.identification._windows import GramSums, LiftRun
from bgfdi_cli.logs import Log, LogBlock, Provenance
from bgfdi_cli.model import ARRS
from bgfdi_cli.params import ParameterSet

#: time stamps off the median period by more than this fraction of it: the log is resampled
#: (:func:`bgfdi_cli.logs.uniform_time_base`), and so read whole
JITTER_TOLERANCE = 0.01
#: rows per block of a run identified in blocks
BLOCK_ROWS = 1 << 16
#: runs longer than this are identified in blocks (shorter ones whole: one read and one filtering
#: pass instead of three, the same result; whole, a run peaks at about 1.1 GiB a million rows)
STREAM_ROWS = 1_000_000


#: rows ``[start, start + log.n)`` of a run; its own rows are ``[lo, hi)``, the rest context
Block = LogBlock


#: blocks(rows, overlap) → the run in blocks of ``rows`` own rows, ``overlap`` rows of context a side
Blocks = Callable[[int, int], Iterator[Block]]


def slice_blocks(log: Log) -> Blocks:
    """The blocks of a log in memory (column-major copies of its rows, its sample period)."""

    def blocks(rows: int, overlap: int) -> Iterator[Block]:
        n = log.n
        for lo in range(0, n, rows):
            hi = min(lo + rows, n)
            s0, s1 = max(0, lo - overlap), min(n, hi + overlap)
            sl = slice(s0, s1)
            part = dataclasses.replace(
                log, time=log.time[sl], voltage=np.asfortranarray(log.voltage[sl]),
                current=np.asfortranarray(log.current[sl]), motor_angle=np.asfortranarray(log.motor_angle[sl]),
                wheel_angle=np.asfortranarray(log.wheel_angle[sl]),
                vehicle={k: np.ascontiguousarray(v[sl]) for k, v in log.vehicle.items()},
                valid=np.asarray(log.valid, dtype=bool)[sl],
                vehicle_valid={k: v[sl] for k, v in log.vehicle_valid.items()})
            part.__dict__["dt"] = log.dt  # the run's median period (Log.dt is a cached property)
            yield Block(start=s0, lo=lo, hi=hi, log=part)

    return blocks


@dataclass(frozen=True)
class BlockedRun:
    """A lift run read in blocks (:func:`open_lift_run`): what identification needs of the whole
    run — its time base, validity and provenance — and its rows on demand (``blocks``). It has no
    speed signal (a run with one is read whole)."""

    time: np.ndarray
    valid: np.ndarray
    dt: float
    provenance: Provenance
    blocks: Blocks
    speed: None = None

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.time.shape[0])


def open_lift_run(path: str | os.PathLike[str], cfg: VehicleConfig, method: str = "ls",
                  min_rows: int = STREAM_ROWS) -> Log | BlockedRun:
    """A lift run for :func:`~bgfdi_cli.identification.identify`: read in blocks
    (:func:`bgfdi_cli.logs.open_blocks`, the raw log never whole in memory) when it has over
    ``min_rows`` rows, ``method`` is ``ls``, the block reader takes the file, its time base is
    uniform and it has no speed signal; else :func:`bgfdi_cli.logs.read_log` (the same result)."""
    from bgfdi_cli.logs import StreamUnsupported, open_blocks, read_log

    if method == "ls" and _may_exceed(path, min_rows):
        try:
            b = open_blocks(path, cfg)
        except StreamUnsupported:
            pass
        else:
            t = np.asarray(b.time, dtype=float)
            uniform = b.n >= 3 and float(np.max(np.abs(np.diff(t) - b.dt))) <= JITTER_TOLERANCE * b.dt
            if b.n > min_rows and uniform and "speed" not in b.vehicle:
                return BlockedRun(time=b.time, valid=np.asarray(b.valid, dtype=bool), dt=b.dt,
                                  provenance=b.provenance, blocks=_or_whole(b.blocks, lambda: read_log(path, cfg)))
    return read_log(path, cfg)


def _or_whole(blocks: Blocks, read: Callable[[], Log]) -> Blocks:
    """``blocks``, but when the block reader gives up on the file part way (StreamUnsupported), the
    rest from the log read whole (the same rows, bit for bit), and every later pass from it too."""
    from bgfdi_cli.logs import StreamUnsupported

    whole: list[Log] = []

    def out(rows: int, overlap: int) -> Iterator[Block]:
        done = 0
        if not whole:
            try:
                for blk in blocks(rows, overlap):
                    yield blk
                    done += 1
                return
            except StreamUnsupported:
                whole.append(read())
        for k, blk in enumerate(slice_blocks(whole[0])(rows, overlap)):
            if k >= done:
                yield blk

    return out


#: fewest bytes a compressed CSV row of the chain signals takes (sixteen noisy numbers; the shipped
#: lift run takes 71): a smaller file has fewer rows than its size / this
MIN_COMPRESSED_ROW_BYTES = 16


def _may_exceed(path: str | os.PathLike[str], rows: int) -> bool:
    """Whether the file may hold more than ``rows`` rows, from its size (a plain CSV: its size over
    the mean length of its first lines; compressed: :data:`MIN_COMPRESSED_ROW_BYTES` a row), so that
    a short log is not read twice (the block reader's first pass, then the whole-log reader)."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if p.name.lower().endswith(".csv"):
            with p.open("rb") as fh:
                head = fh.read(1 << 16).split(b"\n")[1:-1]  # the header and a partial last line out
            per_row = sum(len(x) + 1 for x in head) / len(head) if head else 1.0
            return size / per_row > rows
    except OSError:
        return True  # the reader says what is wrong
    return size > rows * MIN_COMPRESSED_ROW_BYTES


def can_stream(log: Log, method: str) -> bool:
    """Whether identification can take this (sanitized, uniform) lift run in blocks."""
    return method == "ls" and log.speed is None


def lift_run_blocks(log: Log, blocks: Blocks, N: float, sigma_s: float, n_windows: Callable[[int], int],
                    rows: int = BLOCK_ROWS) -> tuple[LiftRun, Mapping[str, np.ndarray]]:
    """:func:`~._windows.lift_run_stats` of a run in blocks, and the run's filter origins.
    ``log`` gives the run's time base and validity (its signals are not read)."""
    release_free_heap()  # what the reader freed, before the blocks are allocated
    dt = log.dt
    E = edge(dt, sigma_s)
    keep = kept_samples(np.asarray(log.valid, dtype=bool), E)
    m = int(np.count_nonzero(keep))
    bounds = np.linspace(0, m, n_windows(m) + 1).astype(np.int64)
    step = max(1, m // 4000)
    sums = GramSums(len(bounds) - 1, N)
    sq = np.zeros(4)
    origins: dict[str, np.ndarray] | None = None
    picked: dict[tuple[str, int], list[np.ndarray]] = {}
    times: list[np.ndarray] = []
    c0 = 0
    for blk in blocks(rows, E):
        if origins is None:
            origins = filter_origins(blk.log, N)
        f = filter_signals(blk.log, sigma_s, N, origins)
        idx = (blk.lo - blk.start) + np.flatnonzero(keep[blk.lo:blk.hi])
        sums.add(f, idx, np.clip(bounds - c0, 0, idx.size))
        e1 = f("motor_angle", 1)[:, idx]
        sq += np.einsum("ij,ij->i", e1, e1)
        pick = idx[(c0 + np.arange(idx.size)) % step == 0]
        for key, x in f.x.items():
            picked.setdefault(key, []).append(x[:, pick])
        times.append(blk.log.time[pick])
        c0 += idx.size
    assert origins is not None
    fd = FilteredSignals({k: np.concatenate(v, axis=1) for k, v in picked.items()}, sigma_s)
    rms = np.sqrt(sq / max(m, 1))
    return sums.run(np.concatenate(times), fd, slice(None), N, dt, sigma_s, bounds, rms, step), origins


def _segments(keep: np.ndarray) -> np.ndarray:
    """Contiguous stretches [b0, b1) of kept samples, shape (s, 2)."""
    e = np.flatnonzero(np.diff(np.concatenate([[0], keep.astype(np.int8), [0]])))
    return np.stack([e[::2], e[1::2]], axis=1).astype(np.int64).reshape(-1, 2)


def engine_overlap(dt: float, cfg: VehicleConfig) -> int:
    """Rows of context the residual engine needs on each side of a block: twice the support of its
    widest filter (r1's and G = F∘F), so that the block's own rows are away from its edge masks."""
    from bgfdi_cli.residuals import R1_SCALE, Differentiator, default_filter_s

    s = default_filter_s(dt, cfg.sensors.motor_counts_per_rev)
    F = Differentiator("gaussian", dt, s)
    E = Differentiator("gaussian", dt, R1_SCALE * s)
    return 2 * max(E.support, 2 * F.support) + 1


def unstructured_blocks(log: Log, blocks: Blocks, ps: ParameterSet, ps_zero: ParameterSet, cfg: VehicleConfig,
                        margin: float, tau_s: float, sigma_s: float, origins: Mapping[str, np.ndarray],
                        persistence_s: float, rows: int = BLOCK_ROWS
                        ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """The observer and residual-engine candidates of w̄ (4, 3) of one lift run in blocks and its
    observer trace, as :func:`~._unstructured.unstructured_bounds` gives them for the run."""
    from bgfdi_cli.residuals import Origins, evaluate

    release_free_heap()
    dt = log.dt
    N = float(ps.vehicle.N)
    K = len(ARRS)
    E = edge(dt, sigma_s)
    keep = kept_samples(np.asarray(log.valid, dtype=bool), E)
    zero_fx = np.zeros(0)
    w_win = window_samples(log, persistence_s)

    # pass 1: the residuals' peaks (the observers' gains) and the engine's excess peaks
    peaks = np.zeros((4, K))
    excess = RunningPeak(K * 4, w_win)
    engine_origins = Origins()  # the engine's filter origins, the run's (recorded on its first block)
    for blk in blocks(rows, max(E, engine_overlap(dt, cfg))):
        with ThreadPoolExecutor(1) as engine:
            fut = engine.submit(evaluate, blk.log, ps_zero, cfg, origins=engine_origins)
            try:
                f = filter_signals(blk.log, sigma_s, N, origins)
                k_loc = np.zeros(blk.log.n, dtype=bool)
                k_loc[blk.inner] = keep[blk.lo:blk.hi]
                rfx = np.zeros(blk.log.n)
                for j in range(4):
                    ob = WheelObserver(ps, j, f.wheel(j), blk.log, rfx)
                    peaks[j] = np.maximum(peaks[j], ob.residual_peaks(k_loc))  # a NaN sticks, as in the kernel
            except BaseException:
                fut.result()
                raise
            rs = fut.result()
        sl = blk.inner
        v = np.abs(rs.r[sl]) - rs.a_structured[sl]
        v[rs.masked[sl] | ~np.isfinite(v)] = -np.inf
        excess.add(v.reshape(v.shape[0], K * 4))
    any_keep = bool(keep.any())
    gains = [WheelObserver(ps, j, lambda s, o: zero_fx, log, zero_fx).gains(peaks[j] if any_keep else None)
             for j in range(4)]

    # pass 2: the observers, their state carried
    seg = _segments(keep)
    kept = keep.copy()
    settle = settle_samples(dt, tau_s)
    for b0, b1 in seg:
        kept[b0:min(b0 + settle, b1)] = False
    stp = max(1, log.n // 4000)
    observed = RunningPeak(K * 4, w_win)
    state = np.zeros((4, 11))
    t_tr: list[np.ndarray] = []
    d_tr: list[np.ndarray] = []
    c0 = 0
    release_free_heap()
    for blk in blocks(rows, max(E, 1)):
        f = filter_signals(blk.log, sigma_s, N, origins)
        inside = seg[(seg[:, 1] > blk.lo) & (seg[:, 0] < blk.hi)]
        local = np.stack([np.maximum(inside[:, 0], blk.lo), np.minimum(inside[:, 1], blk.hi)],
                         axis=1).astype(np.int64).reshape(-1, 2) - blk.start
        fresh = inside[:, 0] >= blk.lo
        d = np.zeros((K, 4, blk.log.n)).transpose(2, 0, 1)
        rfx = np.zeros(blk.log.n)

        def wheel(j: int, f: FilteredSignals = f, blk: Block = blk, local: np.ndarray = local,
                  fresh: np.ndarray = fresh, d: np.ndarray = d, rfx: np.ndarray = rfx) -> None:
            WheelObserver(ps, j, f.wheel(j), blk.log, rfx).run(local, fresh, state[j], gains[j], dt, tau_s, d)

        with ThreadPoolExecutor(2) as pool:
            list(pool.map(wheel, range(4)))
        own = d[blk.inner]
        kk = kept[blk.lo:blk.hi]
        v = np.abs(own)
        v[~kk] = -np.inf
        observed.add(v.reshape(v.shape[0], K * 4))
        idx = np.flatnonzero(kk)
        pick = idx[(c0 + np.arange(idx.size)) % stp == 0]
        t_tr.append(blk.log.time[blk.inner][pick])
        d_tr.append(own[pick])
        c0 += idx.size
    w_obs = np.zeros((4, K))
    w_res = margin * np.clip(np.nan_to_num(excess.peak().reshape(K, 4), neginf=0.0), 0.0, None).T
    if kept.any():
        w_obs = margin * np.clip(np.nan_to_num(observed.peak().reshape(K, 4), neginf=0.0), 0.0, None).T
    return w_obs, w_res, (np.concatenate(t_tr), np.concatenate(d_tr))


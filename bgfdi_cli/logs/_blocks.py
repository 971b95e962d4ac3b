"""A log in blocks of rows, in bounded memory: :func:`open_blocks` → :class:`BlockedLog`.

The blocks hold what ``uniform_time_base(read_log(path))`` would return for their rows, bit for bit:
the same time base, the same fill of missing values, the same ``valid`` / ``vehicle_valid``, the
same masked intervals and provenance. Two passes over the file:

1. the time column (8 bytes a row, kept), and per signal where it is not finite and the finite
   values next to a missing one (the anchors of the fill): the period is the median step of the
   whole log, a sparse signal's spacing the median over the whole log, exactly as the loader does;
2. the rows again, block by block, filled from the anchors (np.interp over the bracketing finite
   samples gives the whole-log value, docs/design.md §1).

Read this way: CSV, ``.csv.gz``, ``.csv.zst`` (pyarrow's streaming CSV reader on a decompressing
input stream), with float time stamps that are not an epoch (seconds or another unit); Parquet one
row group at a time (:mod:`._blocks_parquet`; any time column type, the whole time column read in
the first pass); MCAP chunk by chunk (:mod:`.mcap.blocks`: the topics' time stamps first, the
first pass's rows kept in a temporary file for the second); MDF a range of records of each channel
group at a time (:mod:`._blocks_mdf`); CAN logs (BLF, ASC, TRC, CAN bus logging in MF4) frame by
frame, the payloads spilled to a temporary file (:mod:`._blocks_can`). Stamps that jitter or step
over missing periods are resampled onto the uniform grid of
:func:`~bgfdi_cli.logs.uniform_time_base`, decided in the first pass. Everything else — a CSV
whose time is ISO-8601 text or an epoch, an MCAP variant :mod:`.mcap.blocks` names, a file with a
defect the loader reports or salvages, a signal with a single finite sample — raises
:class:`StreamUnsupported` with the reason; the caller then reads the whole log.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.config import ProcessingConfig, SignalMap, VehicleConfig
from bgfdi_cli.logs._block_plan import StreamUnsupported, _Fill, _Grid, _pass1, assemble_plan
from bgfdi_cli.logs._formats import REQUIRED_SIGNALS
from bgfdi_cli.logs._types import Log, MaskedInterval, Provenance

#: bytes of CSV text per batch of pyarrow's streaming reader (the blocks are re-cut from them)
READ_BYTES = 1 << 22
#: :func:`open_log` reads a CSV log in blocks from this size on [bytes of CSV text; a compressed
#: file counts 4× its size]: about 1.2M rows of 22 columns, where the whole-log path (faster by
#: ~15 % of processor time at 1M rows) would peak at about 1.5 GiB
STREAM_MIN_BYTES = 256 << 20
#: :func:`open_log` reads an MCAP log in blocks from this many messages on the topic of
#: ``voltage_fl`` (its summary's statistics). Decoding dominates either way: at 1M samples of
#: bgfdi's layout a diagnose with its report took the whole path's processor time within ±10 %
#: in blocks (13.9, 15.1, 14.0 s against 14.3, 14.9, 12.7 s whole in three runs at load 6–11) and
#: under half its memory (0.43–0.44 against 1.0 GiB), benchmarks/bench_stream_mcap.py
STREAM_MIN_SAMPLES = 500_000
#: the formats :func:`open_blocks` can read in blocks
_STREAMED = ("csv", "csv.gz", "csv.zst", "parquet", "mcap", "mf4", "mdf", "dat", "blf", "asc", "trc")
#: :func:`open_log` reads a CAN log in blocks from this size on [bytes of a BLF; an MF4 counts twice
#: its size, an ASC or TRC a fifth, ``_blocks_can.can_bytes``]: about 3M frames, where the whole-log
#: path (~190 bytes a frame of Python objects, 1.4× faster) would peak near 0.8 GiB, the blocks
#: near 0.3 GiB (~19 bytes a frame), benchmarks/bench_stream_can.py
STREAM_MIN_CAN_BYTES = 32 << 20
#: :func:`open_log`'s choice forced: ``1`` (blocks whenever the log can be read so), ``0`` (whole)
STREAM_ENV = "BGFDI_STREAM"


def _interp(x: np.ndarray, xp: np.ndarray, fp: np.ndarray, slopes: bool) -> np.ndarray:
    """``np.interp(x, xp, fp)`` by the same path as the whole-log call it stands for.

    np.interp tabulates the slopes first when ``len(xp) <= len(x)`` and computes each on the
    fly otherwise, and the two paths can differ in the last bit: ``slopes`` says which one the
    whole-log call took. x is padded with its first value, or xp beyond its end with its last
    point (slope 0 there: the same held value), until the block's call takes that path.
    """
    if slopes and xp.shape[0] > x.shape[0]:
        return np.interp(np.concatenate((x, np.full(xp.shape[0] - x.shape[0], x[0]))), xp, fp)[:x.shape[0]]
    if not slopes and xp.shape[0] <= x.shape[0]:
        k = x.shape[0] - xp.shape[0] + 1
        xp = np.concatenate((xp, xp[-1] + 1.0 + np.arange(k)))
        fp = np.concatenate((fp, np.full(k, fp[-1])))
    return np.interp(x, xp, fp)


def _segment(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points of (xp, fp) that bracket the sorted x (what np.interp reads for them)."""
    j0 = max(0, int(np.searchsorted(xp, x[0], side="right")) - 1)
    j1 = min(xp.shape[0], int(np.searchsorted(xp, x[-1], side="left")) + 1)
    return xp[j0:j1], fp[j0:j1]


@dataclass(frozen=True)
class LogBlock:
    """Rows ``[start, start + log.n)`` of the whole log; its own rows are ``[lo, hi)``, the rest
    (up to ``overlap`` on each side, fewer at the log's ends) is context for the filters."""

    start: int
    lo: int
    hi: int
    log: Log

    @property
    def inner(self) -> slice:
        """The block's own rows as a slice of ``log``'s arrays."""
        return slice(self.lo - self.start, self.hi - self.start)


class BlockedLog:
    """A log read in blocks (:meth:`blocks`); ``n``, ``dt``, ``time``, ``valid``, ``vehicle_valid``,
    ``masked`` and ``provenance`` are the whole log's, as ``uniform_time_base(read_log(path))``
    gives them (``vehicle``: the names of its vehicle signals)."""

    def __init__(self, path: str, fmt: str, header: list[str], columns: dict[str, str],
                 time: np.ndarray, fills: dict[str, _Fill], valid: np.ndarray,
                 vehicle_bad: dict[str, np.ndarray], vehicle: tuple[str, ...],
                 masked: tuple[MaskedInterval, ...], provenance: Provenance, scaling: Mapping,
                 read_bytes: int, grid: _Grid | None) -> None:
        self.path = path
        self._fmt = fmt
        self._header = header
        self._columns = columns  # canonical → CSV column
        self._src_time = time
        self._fills = fills
        self._grid = grid
        if grid is None:
            self.time = time
            self._valid = valid
            self._vehicle_valid = {s: ~b for s, b in vehicle_bad.items()}
            self.provenance = provenance
        else:
            self.time = grid.time
            self._valid = grid.valid
            self._vehicle_valid = grid.vehicle_valid
            self.provenance = grid.provenance
        self.n = int(self.time.shape[0])
        self.dt = float(np.median(np.diff(self.time)))
        self.vehicle = vehicle
        self.masked = masked
        self._scaling = scaling
        self._read_bytes = read_bytes
        self._cfg: VehicleConfig | None = None
        self._signal_map: SignalMap | None = None
        #: the batches of the second pass when they do not come from re-reading a CSV or
        #: Parquet file (an MCAP log's rows as its first pass put them aside, :mod:`.mcap.blocks`)
        self._source_batches: Callable[[], Iterator[dict[str, np.ndarray]]] | None = None

    def read_whole(self) -> Log:
        """The whole log, as :func:`~bgfdi_cli.logs.read_log` reads it (for a computation that
        cannot run in blocks)."""
        from bgfdi_cli.logs import read_log

        return read_log(self.path, self._cfg, signal_map=self._signal_map)

    @property
    def valid(self) -> np.ndarray:
        """The whole log's ``valid``, shape (n,) bool (as :attr:`Log.valid`)."""
        return self._valid

    @property
    def vehicle_valid(self) -> dict[str, np.ndarray]:
        """The whole log's ``vehicle_valid`` (as :attr:`Log.vehicle_valid`), each shape (n,) bool."""
        return dict(self._vehicle_valid)

    def _rows(self) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
        """(first row, canonical signal → values) per batch, on the log's time base."""
        if self._grid is None:
            yield from self._source_rows()
            return
        g = self._grid
        t = self._src_time
        buf: dict[str, np.ndarray] = {}
        b0 = 0  # source index of buf's first row
        u0 = 0  # the next output sample
        for i0, cols in self._source_rows():
            buf = cols if not buf else {s: np.concatenate((buf[s], cols[s])) for s in cols}
            end = i0 + next(iter(cols.values())).shape[0]
            # output samples whose bracketing source samples are both read (all at the last batch)
            u1 = g.time.shape[0] if end == t.shape[0] else int(np.searchsorted(g.hi, end, side="left"))
            if u1 > u0:
                # np.interp on the bracketing samples only: the same value as over the whole log
                tu = g.time[u0:u1]
                ts = t[b0:end]
                slopes = t.shape[0] <= g.time.shape[0]  # as uniform_time_base's np.interp over the log
                yield u0, {s: _interp(tu, ts, v, slopes) for s, v in buf.items()}
                u0 = u1
            keep = int(g.hi[u0]) - 1 if u0 < g.time.shape[0] else end
            buf = {s: v[keep - b0:] for s, v in buf.items()}
            b0 = keep

    def _source_rows(self) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
        """(first row, canonical signal → values) per batch, filled as the loader fills."""
        i0 = 0
        batches = self._source_batches() if self._source_batches is not None else _batches(
            self.path, self._fmt, self._header, self._columns, self._scaling, self._read_bytes)
        for cols in batches:
            m = next(iter(cols.values())).shape[0]
            out = {}
            for s, v in cols.items():
                f = self._fills.get(s)
                if f is not None:
                    nf = f.nonfinite[i0:i0 + m]
                    if nf.any():
                        v = v.copy()
                        where = np.flatnonzero(nf)
                        x = self._src_time[i0 + where] if f.sparse else (i0 + where).astype(float)
                        v[where] = _interp(x, *_segment(x, f.at, f.values), f.slopes)
                out[s] = v
            yield i0, out
            i0 += m

    def blocks(self, rows: int, overlap: int = 0) -> Iterator[LogBlock]:
        """The log in blocks of ``rows`` rows (the last one shorter), each with up to ``overlap``
        rows of the neighbouring blocks on each side (``overlap`` ≤ ``rows``)."""
        if rows < 1 or not 0 <= overlap <= rows:
            raise ValueError(f"need rows ≥ 1 and 0 ≤ overlap ≤ rows, got {rows}, {overlap}")
        buf: dict[str, np.ndarray] = {}
        b0 = 0  # global index of buf's first row
        lo = 0  # the next block's first own row
        for i0, cols in self._rows():
            buf = cols if not buf else {s: np.concatenate((buf[s], cols[s])) for s in cols}
            end = i0 + next(iter(cols.values())).shape[0]
            while lo + rows + overlap <= end or (end == self.n and lo < self.n):
                hi = min(lo + rows, self.n)
                yield self._block(buf, b0, max(0, lo - overlap), lo, hi, min(self.n, hi + overlap))
                lo = hi
                if lo >= self.n:
                    return
            keep = max(0, lo - overlap)  # drop the rows no later block reads
            buf = {s: v[keep - b0:] for s, v in buf.items()}
            b0 = keep

    def _block(self, buf: dict[str, np.ndarray], b0: int, s0: int, lo: int, hi: int, s1: int) -> LogBlock:
        sl = slice(s0 - b0, s1 - b0)
        m = s1 - s0

        def stack(stem: str) -> np.ndarray:
            out = np.empty((len(WHEELS), m)).T  # column-major, as read_log's arrays
            for j, w in enumerate(WHEELS):
                out[:, j] = buf[f"{stem}_{w}"][sl]
            return out

        vv = {s: v[s0:s1] for s, v in self._vehicle_valid.items()}
        log = Log(time=self.time[s0:s1], voltage=stack("voltage"), current=stack("current"),
                  motor_angle=stack("motor_angle"), wheel_angle=stack("wheel_angle"),
                  vehicle={s: np.ascontiguousarray(buf[s][sl]) for s in self.vehicle},
                  valid=self._valid[s0:s1], masked=self.masked, provenance=self.provenance,
                  vehicle_valid=vv)
        log.__dict__["dt"] = self.dt  # the whole log's median period (Log.dt is a cached_property)
        return LogBlock(start=s0, lo=lo, hi=hi, log=log)


def _batches(path: str, fmt: str, header: list[str], columns: dict[str, str],
             scaling: Mapping, read_bytes: int, tparts: list | None = None) -> Iterator[dict[str, np.ndarray]]:
    """Canonical signal → float64 values (nulls NaN, scaled to SI) per batch of the CSV stream,
    or per row group of a Parquet file (its time column's chunks appended to ``tparts``)."""
    if fmt == "parquet":
        from bgfdi_cli.logs._blocks_parquet import parquet_batches

        yield from parquet_batches(path, columns, scaling, tparts)
        return
    import pyarrow as pa
    import pyarrow.csv as pacsv

    from bgfdi_cli.logs._csv import _NULLS, _column_values, _open
    from bgfdi_cli.logs._scaling import to_si

    names = sorted(set(columns.values()))
    conv = pacsv.ConvertOptions(include_columns=names, column_types={c: pa.float64() for c in names},
                                null_values=_NULLS + ["NaN", "NA", "N/A", "NULL", "None", "-NaN"],
                                strings_can_be_null=False)
    try:
        with _open(path, fmt) as fh:
            reader = pacsv.open_csv(fh, read_options=pacsv.ReadOptions(
                block_size=read_bytes, column_names=header, skip_rows=1, use_threads=True), convert_options=conv)
            for batch in reader:
                if batch.num_rows == 0:
                    continue
                m = batch.num_rows
                raw = {c: _column_values(pa.chunked_array([batch.column(c)]), m) for c in names}
                out = {}
                for s, c in columns.items():
                    v = raw[c]
                    sc = scaling.get(s)
                    if sc is not None and s != "time":
                        v = to_si(v, s, sc.unit, sc.scale, sc.offset)
                    out[s] = v
                yield out
    except (OSError, pa.ArrowException, ValueError) as exc:
        raise StreamUnsupported(f"the file needs the whole-log reader ({exc})") from None


def open_blocks(path: str | os.PathLike[str], cfg: VehicleConfig | None = None, *,
                signal_map: SignalMap | None = None, read_bytes: int = READ_BYTES) -> BlockedLog:
    """The first pass over a log (see the module docstring): a :class:`BlockedLog` whose
    :meth:`~BlockedLog.blocks` yield its rows. Raises :class:`StreamUnsupported` for a log that
    must be read whole, :class:`~bgfdi_cli.errors.LogError` for a file that is not there, or a
    required signal mostly missing (as the loader). ``read_bytes``: CSV text per reader batch."""
    from bgfdi_cli.config import load_config
    from bgfdi_cli.logs import default_csv_map
    from bgfdi_cli.logs._formats import detect_format

    p = str(path)
    fmt = detect_format(p)
    if fmt not in _STREAMED:
        raise StreamUnsupported(f"{fmt} logs are read whole")
    cfg = cfg if cfg is not None else load_config()
    smap = signal_map if signal_map is not None else cfg.signals
    from bgfdi_cli.logs._blocks_can import is_can

    plan_sources: Callable[[str, str, VehicleConfig, SignalMap], BlockedLog] | None = None
    if is_can(fmt, smap):
        from bgfdi_cli.logs._blocks_can import plan_can as plan_sources
    elif fmt in ("mf4", "mdf", "dat"):
        from bgfdi_cli.logs._blocks_mdf import plan_mdf as plan_sources
    elif fmt == "mcap":
        from bgfdi_cli.logs.mcap.blocks import plan_mcap

        def plan_sources(p: str, fmt: str, cfg: VehicleConfig, smap: SignalMap) -> BlockedLog:
            return plan_mcap(p, cfg, smap)
    if plan_sources is not None:
        blocked = plan_sources(p, fmt, cfg, smap)
        blocked._cfg, blocked._signal_map = cfg, signal_map
        return blocked
    tspec = smap.time.get("csv")
    time_unit = tspec.unit if tspec else "s"
    epoch = tspec.epoch if tspec else None
    plan = _plan
    if fmt == "parquet":
        from bgfdi_cli.logs._blocks_parquet import plan_parquet as plan
    blocked = plan(p, fmt, {**default_csv_map(), **smap.csv}, smap.scaling.get("csv", {}), time_unit, epoch,
                   cfg.processing, read_bytes)
    blocked._cfg, blocked._signal_map = cfg, signal_map
    return blocked


def finish_plan(path: str, fmt: str, header: list[str], wanted: dict[str, str], tb: object,
                nonfinite: dict[str, list], count: dict[str, int], anchors: dict[str, list],
                proc: ProcessingConfig, scaling: Mapping, read_bytes: int, sha256: str) -> BlockedLog:
    """After pass 1 (``tb``: the whole time column's TimeBase): the whole log's decisions
    (:func:`~._block_plan.assemble_plan`) and the :class:`BlockedLog`."""
    from bgfdi_cli.logs._assemble import RawLog, RawSource
    from bgfdi_cli.logs._scaling import apply_scaling

    t = tb.time  # type: ignore[attr-defined]
    if not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0):
        raise StreamUnsupported("time not strictly increasing: reported by the whole-log reader")
    if t.shape[0] < max(proc.min_samples, 2):
        raise StreamUnsupported("too few samples")
    raw = RawLog(path=path, sha256="", format=fmt,
                 sources=[RawSource("parquet" if fmt == "parquet" else "csv", t,
                                    {s: np.empty(0) for s in nonfinite})],
                 expected={}, notes=[tb.note] if tb.note else [],  # type: ignore[attr-defined]
                 start_ns=tb.start_ns)  # type: ignore[attr-defined]
    apply_scaling(raw, scaling)  # the loader's note on the conversions
    plan = assemble_plan(path, fmt, wanted, t, nonfinite, count, anchors, raw, proc, sha256)
    return BlockedLog(path, fmt, header, plan.columns, t, plan.fills, plan.valid, plan.vehicle_bad, plan.vehicle,
                      plan.masked, plan.provenance, scaling, read_bytes, plan.grid)


def open_log(path: str | os.PathLike[str], cfg: VehicleConfig | None = None, *,
             signal_map: SignalMap | None = None) -> Log | BlockedLog:
    """The log whole (:func:`~bgfdi_cli.logs.read_log`), or in blocks (:func:`open_blocks`) when
    it is a CSV of at least :data:`STREAM_MIN_BYTES` (compressed: a quarter of it; Parquet: half),
    an MCAP or MDF log of at least :data:`STREAM_MIN_SAMPLES` samples of ``voltage_fl``, or a CAN
    log (BLF, ASC, TRC; an MF4 with ``[signals.can]`` and no ``[signals.mdf]``) of at least
    :data:`STREAM_MIN_CAN_BYTES` (an MF4 counts twice its size, an ASC or TRC a fifth), that can be
    read so (when it cannot, the reason is logged at level INFO: ``bgfdi -v``). The environment
    variable ``BGFDI_STREAM`` forces the choice: ``1`` blocks whenever possible, ``0`` whole."""
    from bgfdi_cli.config import load_config
    from bgfdi_cli.logs import read_log
    from bgfdi_cli.logs._formats import detect_format

    force = os.environ.get(STREAM_ENV, "").strip()
    p = str(path)
    fmt = detect_format(p)
    if force != "0" and fmt in _STREAMED:
        from bgfdi_cli.logs._blocks_can import can_bytes, is_can

        cfg = cfg if cfg is not None else load_config()
        smap = signal_map or cfg.signals
        if is_can(fmt, smap):
            big = can_bytes(p, fmt) >= STREAM_MIN_CAN_BYTES
        elif fmt == "mcap":
            from bgfdi_cli.logs.mcap.blocks import base_samples

            big = (base_samples(p, smap) or 0) >= STREAM_MIN_SAMPLES
        elif fmt in ("mf4", "mdf", "dat"):
            from bgfdi_cli.logs._blocks_mdf import mdf_samples

            big = (mdf_samples(p, smap) or 0) >= STREAM_MIN_SAMPLES
        else:
            try:
                size = Path(p).stat().st_size * {"csv": 1, "parquet": 2}.get(fmt, 4)
                big = size >= STREAM_MIN_BYTES
            except OSError:
                big = False  # read_log names the problem
        if big or force == "1":
            try:
                return open_blocks(p, cfg, signal_map=signal_map)
            except StreamUnsupported as exc:
                logging.getLogger("bgfdi").info("%s: read whole, not in blocks: %s", p, exc)
    return read_log(p, cfg, signal_map=signal_map)


def _plan(path: str, fmt: str, csv_map: Mapping[str, str], scaling: Mapping, time_unit: str,
          epoch: bool | None, proc: ProcessingConfig, read_bytes: int) -> BlockedLog:
    from bgfdi_cli._atomic import sha256_file
    from bgfdi_cli.errors import LogError
    from bgfdi_cli.logs import _timebase
    from bgfdi_cli.logs._csv import _header, _is_number

    if not Path(path).is_file():
        raise LogError("no such file" if not Path(path).exists() else "not a file", path)
    head = _header(path, fmt, lines=2)
    cut = head.index(None) if None in head else len(head)
    header, first = head[:cut], head[cut + 1:]
    present = {c for c in header if c}
    tcol = csv_map.get("time", "time")
    if tcol not in present or any(header.count(c) > 1 for c in set(csv_map.values()) if c in present):
        raise StreamUnsupported("the header needs the whole-log reader's checks")
    wanted = {k: v for k, v in csv_map.items() if v in present}
    if any(s not in wanted for s in REQUIRED_SIGNALS):
        raise StreamUnsupported("required signals missing")
    cell = first[header.index(tcol)] if len(first) > header.index(tcol) else None
    from bgfdi_cli.logs._timebase import EPOCH_MIN_S, TIME_UNITS

    # the loader parses an epoch (or ISO-8601 text) exactly from the text, on the whole column
    if not cell or not _is_number(cell) or epoch is True or (
            epoch is None and abs(float(cell)) * TIME_UNITS[time_unit] * 1e-9 >= EPOCH_MIN_S):
        raise StreamUnsupported("time stamps as text or an epoch are parsed on the whole log")

    # ---- pass 1 (the file's sha256 on a thread meanwhile, as read_log does)
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=1) as pool:
        digest = pool.submit(sha256_file, path)
        times, nonfinite, count, anchors, n = _pass1(path, fmt, header, wanted, scaling, read_bytes)
        try:
            sha256 = digest.result()
        except OSError as exc:
            raise LogError(f"cannot read: {exc.strerror}", path) from None
    if n == 0:
        raise StreamUnsupported("no data rows")
    tb = _timebase.from_float(np.concatenate(times), time_unit, epoch)
    del times
    return finish_plan(path, fmt, header, wanted, tb, nonfinite, count, anchors, proc, scaling, read_bytes, sha256)




"""Parquet logs (``.parquet``), read through the same column map as CSV (docs/design.md §1.6).

Only the mapped columns are read, one row group at a time, into preallocated float64 arrays (the
per-wheel signals into column-major blocks, as the CSV reader delivers them). Numeric columns of any
width, nullable, are signals; the time column may be float or integer (in the map's time unit), a
timestamp (an epoch by nature) or ISO-8601 / decimal text, converted as
:mod:`~bgfdi_cli.logs._timebase` says.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.config import WHEEL_SIGNALS
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import _timebase
from bgfdi_cli.logs._assemble import RawLog, RawSource
from bgfdi_cli.logs._text import one_line


def _numeric(col: object, name: str, path: str) -> np.ndarray:
    """A numeric Arrow column (chunked or not) as float64, nulls as NaN."""
    import pyarrow as pa
    import pyarrow.compute as pc

    t = col.type
    if not (pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_decimal(t)
            or pa.types.is_boolean(t)):
        raise LogError(f"column {name!r} holds {t}, not numbers", path)
    f = pc.cast(col, pa.float64(), safe=False)
    if f.null_count:
        f = pc.fill_null(f, np.nan)
    return np.asarray(f, dtype=np.float64)


def check_increasing(t: np.ndarray, tcol: str, path: str) -> None:
    """Time finite and strictly increasing, else a LogError naming the row."""
    bad_t = np.flatnonzero(~np.isfinite(t))
    if bad_t.size:
        raise LogError(f"row {int(bad_t[0]) + 1}, column {tcol}: time is empty or not finite", path)
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        r = int(bad[0]) + 1
        kind = "duplicates the previous row's" if dt[r - 1] == 0 else "is earlier than the previous row's"
        raise LogError(f"row {r + 1}, column {tcol}: time {float(t[r])!r} {kind} {float(t[r - 1])!r} "
                       "(time must be strictly increasing)", path)


def _time(parts: list, tcol: str, unit: str, epoch: bool | None, path: str) -> _timebase.TimeBase:
    import pyarrow as pa
    import pyarrow.compute as pc

    col = pa.chunked_array(parts) if parts else pa.chunked_array([], pa.float64())
    if col.null_count:
        r = int(np.flatnonzero(np.asarray(pc.is_null(col)))[0])
        raise LogError(f"row {r + 1}, column {tcol}: time is empty or not finite", path)
    t = col.type
    if pa.types.is_timestamp(t):
        ns = np.asarray(pc.cast(col, pa.timestamp("ns", t.tz)).cast(pa.int64()), dtype=np.int64)
        return _timebase.from_ns(ns, epoch, absolute=f"a timestamp column ({t})")
    if pa.types.is_integer(t):
        ns = np.asarray(pc.cast(col, pa.int64()), dtype=np.int64)
        per = _timebase.TIME_UNITS[unit]
        if np.abs(ns).max(initial=0) > np.iinfo(np.int64).max // per:
            raise LogError(f"column {tcol}: time stamps beyond ±292 years in nanoseconds", path)
        return _timebase.from_ns(ns * per, epoch)
    if pa.types.is_floating(t):
        return _timebase.from_float(np.asarray(pc.cast(col, pa.float64())), unit, epoch)
    if pa.types.is_string(t) or pa.types.is_large_string(t) or pa.types.is_decimal(t):
        return _timebase.from_text(pc.cast(col, pa.string()), unit, epoch, f"column {tcol}", path)
    raise LogError(f"column {tcol!r} holds {t}, not time stamps", path)


def read_parquet_raw(path: str, csv_map: Mapping[str, str], sha256: str, *, time_unit: str = "s",
                     epoch: bool | None = None) -> RawLog:
    """Read the mapped columns of a Parquet log (``csv_map``: canonical → column)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        pf = pq.ParquetFile(path)
        names = pf.schema_arrow.names
        n = pf.metadata.num_rows
    except (OSError, pa.ArrowException, ValueError, IndexError) as exc:
        raise LogError(f"cannot read Parquet file: {one_line(exc)}", path) from None
    tcol = csv_map.get("time", "time")
    expected = {k: (k if v == k else f"column {v!r}") for k, v in csv_map.items()}
    if tcol not in names:
        listed = ", ".join(repr(c) for c in names[:12]) + (", …" if len(names) > 12 else "")
        raise LogError(f"no time column {tcol!r} (columns: {listed}); map it with [signals.csv] "
                       "time = \"<column>\" in the vehicle configuration", path)
    dup = sorted({c for c in names if names.count(c) > 1} & set(csv_map.values()))
    if dup:
        raise LogError(f"column {dup[0]!r} appears {names.count(dup[0])} times; keep one", path)
    wanted = {k: v for k, v in csv_map.items() if v in names and k != "time"}
    columns = sorted({*wanted.values(), tcol})
    if n == 0:
        raise LogError("no data rows", path)
    blocks: dict[str, np.ndarray] = {}
    signals: dict[str, np.ndarray] = {}
    for k in wanted:
        stem, _, w = k.rpartition("_")
        if stem in WHEEL_SIGNALS and w in WHEELS:
            if stem not in blocks:
                blocks[stem] = np.empty((len(WHEELS), n)).T
            signals[k] = blocks[stem][:, WHEELS.index(w)]
        else:
            signals[k] = np.empty(n)
    tparts: list = []
    i = 0
    try:
        for g in range(pf.metadata.num_row_groups):
            tab = pf.read_row_group(g, columns=columns)
            m = tab.num_rows
            if i + m > n:
                raise LogError(f"row group {g} holds more rows than the file's metadata says", path)
            tparts.extend(tab.column(tcol).chunks)
            for k, c in wanted.items():
                signals[k][i:i + m] = _numeric(tab.column(c), c, path)
            i += m
    except (OSError, pa.ArrowException, ValueError, IndexError, TypeError) as exc:
        raise LogError(f"cannot read Parquet file: {one_line(exc)}", path) from None
    if i != n:
        raise LogError(f"the row groups hold {i} rows, the file's metadata {n}", path)
    tb = _time(tparts, tcol, time_unit, epoch, path)
    check_increasing(tb.time, tcol, path)
    return RawLog(path=path, sha256=sha256, format="parquet",
                  sources=[RawSource(name="parquet", time=tb.time, signals=signals)], expected=expected,
                  notes=[tb.note] if tb.note else [], start_ns=tb.start_ns)


def write_parquet(log: object, tmp_path: str) -> None:
    """The canonical columns of ``log`` (time, the 16 per-wheel signals, the vehicle signals
    present) as float64 Parquet, NaN where the loader had filled, zstd."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from bgfdi_cli.logs._formats import canonical_columns, signal_columns

    cols = signal_columns(log)  # type: ignore[arg-type]
    names = canonical_columns(list(log.vehicle))  # type: ignore[attr-defined]
    arrays = [pa.array(np.asarray(log.time, dtype=float))] + [pa.array(cols[c]) for c in names[1:]]  # type: ignore[attr-defined]
    pq.write_table(pa.Table.from_arrays(arrays, names=names), tmp_path, compression="zstd",
                   row_group_size=1 << 20)

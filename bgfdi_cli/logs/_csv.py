"""CSV logs (``.csv``, ``.csv.gz``, ``.csv.zst``), read with pyarrow; canonical CSV writer.

Reading: one header row, one row per sample (docs/design.md §1.1); the signal map says which column feeds
each canonical signal, extra columns are ignored. Mapped columns are parsed as float64, so a
non-numeric cell is an error that names its row and column. Empty cells and ``nan`` are missing
values (masked by the loader).

Writing: canonical header, fixed decimals per signal (:data:`~bgfdi_cli.logs._formats.DECIMALS`),
NaN as empty cells, ``\\n`` line ends; gzip without a time stamp, zstd at a fixed level, so the
bytes depend only on the log.
"""

from __future__ import annotations

import csv
import gzip
import io
import os
from collections.abc import Mapping

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from bgfdi_cli import WHEELS
from bgfdi_cli.config import WHEEL_SIGNALS
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._assemble import RawLog, RawSource
from bgfdi_cli.logs._formats import canonical_columns, decimals, signal_columns
from bgfdi_cli.logs._text import one_line
from bgfdi_cli.logs._types import Log

_CODEC = {"csv": None, "csv.gz": "gzip", "csv.zst": "zstd"}


def _open(path: str | bytes, fmt: str) -> pa.NativeFile:
    """A stream of the CSV text: ``path`` a file (decompressed per ``fmt``) or salvaged bytes."""
    if isinstance(path, bytes):
        return pa.BufferReader(path)
    raw = pa.OSFile(os.fsencode(path), "rb")  # bytes: a file name that is not UTF-8 opens too
    codec = _CODEC[fmt]
    return raw if codec is None else pa.CompressedInputStream(raw, codec)


def _header(path: str | bytes, fmt: str, lines: int = 1) -> list[str]:
    """The header row's column names (``lines=2``: and the first data row's cells, appended after
    a None separator, when there is one)."""
    buf = b""
    try:
        with _open(path, fmt) as fh:
            while buf.count(b"\n") < lines and len(buf) < (1 << 20):
                block = fh.read(1 << 16)
                if not block:
                    break
                buf += block
    except (OSError, pa.ArrowException) as exc:
        if not (isinstance(path, str) and fmt != "csv" and "runcated" in str(exc)):
            raise LogError(f"cannot read {fmt} file: {one_line(exc)}", path) from None
        buf = _salvage(path, fmt)  # cut short within the first block: the header may be there
        if not buf:
            raise LogError(f"cannot read {fmt} file: {one_line(exc)}, before its first complete line",
                           path) from None
    parts = buf.split(b"\n", 2)
    line = parts[0].rstrip(b"\r")
    if not line.strip():
        raise LogError("empty file: no header row", path)
    try:
        text = line.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise LogError("header row is not UTF-8 text", path) from None
    try:
        names = [c.strip() for c in next(csv.reader([text]))]
    except csv.Error as exc:  # e.g. a header cell over the csv module's field limit
        raise LogError(f"header row cannot be parsed: {one_line(exc)}", path) from None
    if lines > 1 and len(parts) > 2:
        try:
            row = next(csv.reader([parts[1].rstrip(b"\r").decode("latin-1")]), [])
        except csv.Error:
            row = []
        return [*names, None, *(c.strip() for c in row)]  # type: ignore[list-item]
    return names


def _salvage(path: str, fmt: str) -> bytes:
    """The readable part of a cut-short .csv.gz / .csv.zst, up to its last complete line."""
    with open(path, "rb") as fh:  # noqa: PTH123
        data = fh.read()
    if fmt == "csv.gz":
        import zlib

        out = zlib.decompressobj(wbits=31).decompress(data)
    else:
        import zstandard

        out = zstandard.ZstdDecompressor().decompressobj().decompress(data)
    return out[: out.rfind(b"\n") + 1]


def _locate_bad_cell(path: str | bytes, fmt: str, columns: list[str]) -> str:
    """Find the first non-numeric cell among ``columns`` (error path only)."""
    import pandas as pd

    header = _header(path, fmt)
    with _open(path, fmt) as fh:
        table = pacsv.read_csv(fh, read_options=pacsv.ReadOptions(column_names=header, skip_rows=1,
                                                                  encoding="latin-1"),
                               parse_options=pacsv.ParseOptions(invalid_row_handler=lambda r: "skip"),
                               convert_options=pacsv.ConvertOptions(
            include_columns=columns, column_types={c: pa.string() for c in columns},
            strings_can_be_null=True))
    best: tuple[int, str, str] | None = None
    for c in columns:
        s = table.column(c).to_pandas()
        num = pd.to_numeric(s.str.strip(), errors="coerce")
        bad = np.flatnonzero(num.isna().to_numpy() & s.notna().to_numpy()
                             & ~s.str.strip().str.lower().isin(_NULLS).to_numpy())
        if bad.size and (best is None or bad[0] < best[0]):
            best = (int(bad[0]), c, str(s.iloc[bad[0]]))
    if best is None:
        return "a cell is not a number"
    row, col, cell = best
    return f"row {row + 1} (line {row + 2}), column {col}: {cell!r} is not a number"


_NULLS = ["", "nan", "-nan", "na", "n/a", "null", "none", "#n/a", "-1.#ind", "1.#qnan"]


def _read_table(path: str | bytes, fmt: str, header: list[str], columns: list[str], bad_rows: list | None,
                *, threads: bool, text: tuple[str, ...] = ()) -> pa.Table:
    """The mapped columns as float64; rows with a wrong cell count are skipped into ``bad_rows``.

    ``bad_rows`` None is the fast path for well-formed files: UTF-8 (no transcoding pass; pyarrow
    checks UTF-8 only in string columns and every mapped column is float64) and no row handler, so
    any problem is an exception and the caller reads again the careful way. Otherwise latin-1: any
    byte decodes, so garbage in a numeric cell is a conversion error that names its cell, and a
    row with a wrong cell count reaches the handler, never a decoding failure (the names come
    from _header, in UTF-8).
    """

    def skip(row: object) -> str:
        assert bad_rows is not None
        bad_rows.append(row)
        return "skip"

    with _open(path, fmt) as fh:
        return pacsv.read_csv(
            fh,
            # the header as parsed by _header (BOM and blanks around names removed)
            read_options=pacsv.ReadOptions(block_size=1 << 22, column_names=header, skip_rows=1,
                                           use_threads=threads,
                                           encoding="utf8" if bad_rows is None else "latin-1"),
            parse_options=pacsv.ParseOptions(invalid_row_handler=None if bad_rows is None else skip),
            convert_options=pacsv.ConvertOptions(
                include_columns=columns,
                column_types={c: pa.string() if c in text else pa.float64() for c in columns},
                null_values=_NULLS + ["NaN", "NA", "N/A", "NULL", "None", "-NaN"],
                strings_can_be_null=False,
            ),
        )


def _read_fast(path: str, fmt: str, header: list[str], columns: list[str],
               text: tuple[str, ...] = ()) -> pa.Table | None:
    """The table of a well-formed file (:func:`_read_table` fast path), or None on any problem."""
    try:
        return _read_table(path, fmt, header, columns, None, threads=True, text=text)
    except Exception:  # noqa: BLE001 - every problem is diagnosed by the careful read
        return None


def _column_values(col: pa.ChunkedArray, n: int, out: np.ndarray | None = None) -> np.ndarray:
    """A float64 column as a numpy array (n,), nulls as NaN, copied chunk by chunk into ``out``.

    Straight from the Arrow buffers: ``ChunkedArray.to_numpy`` would concatenate first (one more
    copy) and import pandas (~0.3 s).
    """
    if out is None:
        out = np.empty(n)
    i = 0
    for ch in col.chunks:
        m = len(ch)
        if m == 0:
            continue
        off = ch.offset
        validity, data = ch.buffers()[:2]
        vals = np.frombuffer(data, dtype=np.float64, count=off + m)[off:]
        out[i:i + m] = vals
        if ch.null_count:
            bits = np.unpackbits(np.frombuffer(validity, dtype=np.uint8), count=off + m, bitorder="little")
            out[i:i + m][bits[off:] == 0] = np.nan
        i += m
    return out


def _read_careful(path: str, fmt: str, header: list[str], columns: list[str],
                  warnings: list[str], text: tuple[str, ...] = ()) -> pa.Table:
    """The table of any file: salvages a cut-short compressed stream, drops a cut-short last line
    (each with a warning), and turns every other problem into a LogError that says where."""
    src: str | bytes = path
    sfmt = fmt
    try:
        bad_rows: list = []
        try:
            table = _read_table(src, sfmt, header, columns, bad_rows, threads=True, text=text)
        except (OSError, pa.ArrowException) as exc:
            if fmt == "csv" or "runcated" not in str(exc):
                raise
            src, sfmt = _salvage(path, fmt), "csv"  # a logger that died: keep what was written
            bad_rows = []
            table = _read_table(src, sfmt, header, columns, bad_rows, threads=True, text=text)
            warnings.append(f"compressed stream cut short ({exc}): read the {table.num_rows} complete "
                            f"rows before the cut")
        if bad_rows:  # rows with a wrong number of cells: read again, single-threaded, for line numbers
            bad_rows = []
            table = _read_table(src, sfmt, header, columns, bad_rows, threads=False, text=text)
            b = bad_rows[0]
            last = table.num_rows + len(bad_rows) + 1
            if len(bad_rows) == 1 and b.number == last and b.actual_columns < b.expected_columns:
                warnings.append(f"the last line (line {b.number}) has {b.actual_columns} of "
                                f"{b.expected_columns} cells: dropped (file cut short?)")
            else:
                raise LogError(f"line {b.number}: {b.actual_columns} cells, but the header has "
                               f"{b.expected_columns}", path)
    except pa.ArrowInvalid as exc:
        msg = str(exc)
        if "conversion error" in msg:
            try:
                where = _locate_bad_cell(src, sfmt, columns)
            except (OSError, pa.ArrowException, ValueError):
                where = f"a cell is not a number ({one_line(exc)})"
            raise LogError(where, path) from None
        raise LogError(f"cannot parse CSV: {one_line(exc)}", path) from None
    except (OSError, pa.ArrowException) as exc:
        raise LogError(f"cannot read {fmt} file: {one_line(exc)}", path) from None
    return table


def _is_number(cell: str | None) -> bool:
    try:
        float(cell)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False
    return True


def read_csv_raw(path: str, fmt: str, csv_map: Mapping[str, str], sha256: str, *,
                 time_unit: str = "s", epoch: bool | None = None) -> RawLog:
    """Read the mapped columns of a CSV log (``csv_map``: canonical → column).

    The time column is in ``time_unit`` (``s``, ``ms``, ``us``, ``ns``) or ISO-8601 text; an epoch
    (``epoch``, or the rule of :mod:`~bgfdi_cli.logs._timebase`) is parsed exactly from the text and
    rebased on its first stamp (``RawLog.start_ns``).
    """
    head = _header(path, fmt, lines=2)
    cut = head.index(None) if None in head else len(head)
    header, first = head[:cut], head[cut + 1:]
    present = {c for c in header if c}
    tcol = csv_map.get("time", "time")
    expected = {k: (k if v == k else f"column {v!r}") for k, v in csv_map.items()}
    if tcol not in present:
        from bgfdi_cli.logs._describe import no_time_column

        raise LogError(no_time_column(tcol, header), path)
    wanted = {k: v for k, v in csv_map.items() if v in present}
    columns = sorted(set(wanted.values()))
    for c in columns:  # a mapped column twice: which one is the signal is anyone's guess
        at = [j + 1 for j, h in enumerate(header) if h == c]
        if len(at) > 1:
            raise LogError(f"column {c!r} appears {len(at)} times in the header (columns "
                           f"{', '.join(map(str, at))}); keep one", path)
    # the first row's time cell decides how the column is read: text (parsed exactly, then
    # rebased) for an epoch or ISO-8601 stamps, float64 otherwise
    cell = first[header.index(tcol)] if len(first) > header.index(tcol) else None
    text_time = False
    if cell:
        if _is_number(cell):
            from bgfdi_cli.logs._timebase import EPOCH_MIN_S, TIME_UNITS

            big = abs(float(cell)) * TIME_UNITS[time_unit] * 1e-9 >= EPOCH_MIN_S
            text_time = epoch is True or (epoch is None and big)
        else:
            text_time = True
    text = (tcol,) if text_time else ()
    warnings: list[str] = []
    table = _read_fast(path, fmt, header, columns, text)
    if table is None:
        table = _read_careful(path, fmt, header, columns, warnings, text)
    n_rows = table.num_rows
    if n_rows == 0:
        raise LogError("no data rows", path)
    from bgfdi_cli.logs import _timebase

    if text_time:
        tc = table.column(tcol)
        if tc.null_count:
            import pyarrow.compute as pc

            r = int(np.flatnonzero(np.asarray(pc.is_null(tc)))[0])
            raise LogError(f"row {r + 1} (line {r + 2}), column {tcol}: time is empty or not finite", path)
        tb = _timebase.from_text(tc, time_unit, epoch, f"column {tcol}", path)
    else:
        tb = _timebase.from_float(_column_values(table.column(tcol), n_rows), time_unit, epoch)
    t = tb.time
    bad_t = np.flatnonzero(~np.isfinite(t))
    if bad_t.size:
        r = int(bad_t[0])
        raise LogError(f"row {r + 1} (line {r + 2}), column {tcol}: time is empty or not finite", path)
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        r = int(bad[0]) + 1
        kind = "duplicates the previous row's" if dt[r - 1] == 0 else "is earlier than the previous row's"
        raise LogError(
            f"row {r + 1} (line {r + 2}), column {tcol}: time {float(t[r])!r} {kind} {float(t[r - 1])!r} "
            f"(time must be strictly increasing)", path)
    # per-wheel signals straight into column-major (n, 4) arrays (in wheel order; each wheel's
    # column contiguous), handed on as column views: the loader keeps such a block as the Log's
    # array when nothing had to be filled in
    signals: dict[str, np.ndarray] = {}
    blocks: dict[str, np.ndarray] = {}
    for k, v in wanted.items():
        if k == "time":
            continue
        stem, _, w = k.rpartition("_")
        if stem in WHEEL_SIGNALS and w in WHEELS:
            if stem not in blocks:
                blocks[stem] = np.empty((len(WHEELS), n_rows)).T
            col = blocks[stem][:, WHEELS.index(w)]
            _column_values(table.column(v), n_rows, out=col)
            signals[k] = col
        else:
            signals[k] = _column_values(table.column(v), n_rows)
    del table
    return RawLog(path=path, sha256=sha256, format=fmt,
                  sources=[RawSource(name="csv", time=t, signals=signals)], expected=expected,
                  warnings=warnings, notes=[tb.note] if tb.note else [], start_ns=tb.start_ns)


# ----------------------------------------------------------------------------------------------
# writing


def format_csv(log: Log) -> bytes:
    """The canonical CSV text of a log (uncompressed), deterministic."""
    cols = signal_columns(log)
    names = canonical_columns(list(log.vehicle))
    data = np.column_stack([np.asarray(log.time, dtype=float)] + [cols[c] for c in names[1:]])
    if not np.all(np.isfinite(log.time)):
        raise ValueError("time must be finite to be written")
    line = ",".join(f"%.{decimals(c)}f" for c in names)
    body = "\n".join([line % tuple(row) for row in data.tolist()])
    if not np.isfinite(data).all():  # NaN → empty cell (time, first column, is always finite)
        body = body.replace(",nan", ",")
    return (",".join(names) + "\n" + body + "\n").encode("ascii")


def compress_csv(data: bytes, fmt: str) -> bytes:
    """CSV bytes compressed for ``fmt`` (csv, csv.gz, csv.zst), deterministically (gzip mtime 0)."""
    if fmt == "csv.gz":
        out = io.BytesIO()
        with gzip.GzipFile(filename="", mode="wb", fileobj=out, mtime=0, compresslevel=6) as gz:
            gz.write(data)
        return out.getvalue()
    if fmt == "csv.zst":
        import zstandard

        return zstandard.ZstdCompressor(level=9).compress(data)
    return data


def write_csv(log: Log, tmp_path: str, fmt: str) -> None:
    """Write the canonical CSV (``fmt``: csv, csv.gz, csv.zst) to ``tmp_path``."""
    data = compress_csv(format_csv(log), fmt)
    with open(tmp_path, "wb") as fh:
        fh.write(data)

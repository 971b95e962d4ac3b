"""Rewrite a CSV log with changed values: same header, same column order, same untouched cells.

Every cell is read as text; only the cells of mapped columns whose value changes are re-formatted
(fixed decimals: the most the column already uses, at least bgfdi's default for the signal, or the
shortest round-trip form when the column uses exponents or ≥ 15 decimals); a missing value (a
dropout) is an empty cell. Every other cell, the header line and extra columns keep their exact
text. Lines end with ``\\n``; ``.csv.gz``/``.csv.zst`` are compressed deterministically.
"""

from __future__ import annotations

import csv
import gzip
import io
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv

from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._csv import compress_csv
from bgfdi_cli.logs._formats import decimals

_NULLS = {"", "nan", "-nan", "na", "n/a", "null", "none", "#n/a"}


def _read_bytes(path: str, fmt: str) -> bytes:
    try:
        raw = Path(path).read_bytes()
        if fmt == "csv.gz":
            return gzip.decompress(raw)
        if fmt == "csv.zst":
            import zstandard

            return zstandard.ZstdDecompressor().decompressobj().decompress(raw)
        return raw
    except (OSError, EOFError, ValueError) as exc:
        raise LogError(f"cannot read {fmt} file: {exc}", path) from None
    except Exception as exc:  # zstandard.ZstdError
        raise LogError(f"cannot read {fmt} file: {exc}", path) from None


def _to_float(col: pa.ChunkedArray) -> np.ndarray:
    """Text cells → float64, missing-value spellings → NaN."""
    s = pc.utf8_trim_whitespace(col)
    low = pc.utf8_lower(s)
    null = pc.is_in(low, value_set=pa.array(sorted(_NULLS)))
    s = pc.if_else(null, pa.scalar(None, pa.string()), s)
    return np.asarray(pc.cast(s, pa.float64()).to_numpy(zero_copy_only=False), dtype=float)


def _decimals(col: pa.ChunkedArray, name: str) -> int | None:
    """Decimals to write changed cells of canonical signal ``name`` with; None = shortest
    round-trip (repr)."""
    s = pc.utf8_trim_whitespace(col)
    if pc.any(pc.match_substring_regex(s, "[eE]")).as_py():
        return None
    pos = pc.find_substring(s, ".")
    length = pc.utf8_length(s)
    dec = pc.if_else(pc.greater_equal(pos, 0), pc.subtract(pc.subtract(length, pos), 1), 0)
    d = pc.max(dec).as_py() or 0
    if d >= 15:
        return None
    return max(int(d), decimals(name))


def _format(values: np.ndarray, decimals: int | None) -> list[str]:
    out = [repr(v) for v in values.tolist()] if decimals is None else \
        np.char.mod(f"%.{decimals}f", values).tolist()
    return ["" if v != v else s for v, s in zip(values.tolist(), out, strict=True)]


def rewrite_csv(src: str, dst: str, src_fmt: str, dst_fmt: str, csv_map: Mapping[str, str],
                transform: Callable[[str, np.ndarray, np.ndarray], np.ndarray]) -> int:
    """Copy CSV log ``src`` to ``dst`` (a temporary path) with mapped columns transformed.

    Parameters
    ----------
    csv_map : canonical signal → column name (``cfg.signals.csv``)
    transform : ``(canonical_name, t (m,) [s from the first row], values (m,)) -> new values (m,)``

    Returns the number of changed cells.
    """
    data = _read_bytes(src, src_fmt)
    nl = data.find(b"\n")
    header_line = data[: nl if nl >= 0 else len(data)].rstrip(b"\r")
    if not header_line.strip():
        raise LogError("empty file: no header row", src)
    try:
        names = next(csv.reader([header_line.decode("utf-8-sig")]))
    except UnicodeDecodeError:
        raise LogError("header row is not UTF-8 text", src) from None
    try:
        table = pacsv.read_csv(
            pa.BufferReader(data),
            read_options=pacsv.ReadOptions(block_size=1 << 22),
            convert_options=pacsv.ConvertOptions(column_types={c: pa.string() for c in names},
                                                 strings_can_be_null=False),
        )
    except pa.ArrowException as exc:
        raise LogError(f"cannot parse CSV: {exc}", src) from None
    stripped = [c.strip() for c in names]
    tcol = csv_map.get("time", "time")
    if tcol not in stripped:
        from bgfdi_cli.logs._describe import no_time_column

        raise LogError(no_time_column(tcol, stripped), src)
    t_abs = _to_float(table.column(stripped.index(tcol)))
    t = t_abs - t_abs[0]
    cols = list(table.columns)
    changed = 0
    for name, col_name in sorted(csv_map.items()):
        if name == "time" or col_name not in stripped:
            continue
        idx = stripped.index(col_name)
        y = _to_float(cols[idx])
        new = np.asarray(transform(name, t, y), dtype=float)
        diff = ~((new == y) | (np.isnan(new) & np.isnan(y)))
        if not diff.any():
            continue
        text = cols[idx].to_numpy(zero_copy_only=False).astype(object)
        where = np.flatnonzero(diff)
        text[where] = _format(new[where], _decimals(cols[idx], name))
        cols[idx] = pa.chunked_array([pa.array(text.tolist(), type=pa.string())])
        changed += int(where.size)
    body = _write_body(pa.table(cols, names=[f"c{i}" for i in range(len(cols))]))
    out = compress_csv(header_line + b"\n" + body, dst_fmt)
    Path(dst).write_bytes(out)
    return changed


def _write_body(table: pa.Table) -> bytes:
    """Rows as CSV text without quotes (quotes only where a cell needs them)."""
    buf = io.BytesIO()
    try:
        pacsv.write_csv(table, buf, pacsv.WriteOptions(include_header=False, quoting_style="none"))
        return buf.getvalue()
    except pa.ArrowInvalid:  # a text cell with a comma or quote: the csv module quotes minimally
        sio = io.StringIO()
        w = csv.writer(sio, lineterminator="\n")
        w.writerows(zip(*(c.to_pylist() for c in table.columns), strict=True))
        return sio.getvalue().encode("utf-8")

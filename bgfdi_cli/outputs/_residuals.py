"""The residual table of a diagnosis: ``residuals.parquet`` (docs/design.md §7).

``time`` (float64, s), then for each wheel fl fr rl rr ``r1_<w>, a1_<w>, r2_<w>, a2_<w>, r3_<w>,
a3_<w>`` as float32 (7 significant digits: far finer than any envelope; it halves the file),
all-null columns for unavailable residuals, then ``masked_r1_<w>`` … booleans. Units and
provenance (log path and sha256, parameter meta, settings, tool version) are JSON in the schema
metadata under the key ``bgfdi``. Written with byte-stream-split floats and LZ4, no pandas
metadata.

The file is written one row group (:data:`ROW_GROUP` rows, pyarrow's default) at a time, from
slices of the diagnosis's arrays: a streamed diagnosis's arrays are memory maps
(:mod:`bgfdi_cli.diagnosis`), whose pages are released after each row group. The bytes are those
of one ``pq.write_table`` of the whole table.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.model import RESIDUALS
from bgfdi_cli.outputs._provenance import json_text, jsonable, provenance

if TYPE_CHECKING:
    import pyarrow as pa

    from bgfdi_cli.diagnosis import Diagnosis

UNITS = {"time": "s", "r1": "V", "a1": "V", "r2": "N·m", "a2": "N·m", "r3": "N·m", "a3": "N·m"}


#: rows per row group (pyarrow's default for write_table)
ROW_GROUP = 1 << 20


def _available(d: Diagnosis) -> np.ndarray:
    """(3, 4) bool: the residual columns with a finite sample (the others are all-null)."""
    from bgfdi_cli._spill import release

    out = np.zeros((len(RESIDUALS), len(WHEELS)), dtype=bool)
    for k in range(len(RESIDUALS)):
        for w in range(len(WHEELS)):
            col = d.residuals[:, k, w]
            for i in range(0, col.shape[0], ROW_GROUP):  # one row group at a time (memory maps)
                if np.isfinite(col[i:i + ROW_GROUP]).any():
                    out[k, w] = True
                    break
            release(col)
    return out


def _rows(d: Diagnosis, sl: slice, avail: np.ndarray) -> tuple[list[str], list[pa.Array]]:
    """The column names and the arrays of rows ``sl``."""
    import pyarrow as pa

    from bgfdi_cli._spill import release
    from bgfdi_cli.outputs._arrow import bools, numeric

    n = len(range(*sl.indices(d.log.n)))
    names: list[str] = ["time"]
    arrays: list[pa.Array] = [numeric(d.time[sl], pa.float64())]
    for w, wn in enumerate(WHEELS):
        for k, rk in enumerate(RESIDUALS):
            for sym, arr in ((rk, d.residuals), (f"a{rk[1:]}", d.thresholds)):
                names.append(f"{sym}_{wn}")
                if avail[k, w]:
                    arrays.append(numeric(arr[sl, k, w], pa.float32()))
                    release(arr)  # a memory map's pages: one column's float64 at a time
                else:
                    arrays.append(pa.nulls(n, pa.float32()))
    for w, wn in enumerate(WHEELS):
        for k, rk in enumerate(RESIDUALS):
            names.append(f"masked_{rk}_{wn}")
            arrays.append(bools(d.masked[sl, k, w]))
    release(d.masked)
    return names, arrays


def _schema_metadata(d: Diagnosis) -> dict[str, str]:
    meta = provenance(d)
    meta["units"] = UNITS
    meta["unavailable"] = {u.residual: u.reason for u in d.unavailable}
    meta["columns"] = ("r<k>_<w>: nominal residual k of wheel w; a<k>_<w>: adaptive threshold (envelope "
                       "−a ≤ r ≤ a); masked_r<k>_<w>: sample excluded from the alarm logic")
    return {"bgfdi": json_text(jsonable(meta))}


def residual_table(d: Diagnosis) -> pa.Table:
    """The ``residuals.parquet`` table (see the module docstring), whole."""
    import pyarrow as pa

    names, arrays = _rows(d, slice(0, d.log.n), _available(d))
    return pa.Table.from_arrays(arrays, names=names).replace_schema_metadata(_schema_metadata(d))


def write_residuals(d: Diagnosis, path: Path) -> None:
    """``residuals.parquet``, one row group at a time: the bytes of
    ``write_float_parquet(residual_table(d), path, ["time"])`` (outputs/_arrow.py), whose options
    (byte-stream-split floats, LZ4, no dictionary, statistics of ``time``) it repeats."""
    import os

    import pyarrow as pa
    import pyarrow.parquet as pq

    from bgfdi_cli._spill import release

    avail = _available(d)
    meta = _schema_metadata(d)
    n = d.log.n
    writer = None
    with pa.OSFile(os.fsencode(path), "wb") as sink:
        for i in range(0, max(n, 1), ROW_GROUP):
            names, arrays = _rows(d, slice(i, i + ROW_GROUP), avail)
            table = pa.Table.from_arrays(arrays, names=names).replace_schema_metadata(meta)
            if writer is None:
                floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
                writer = pq.ParquetWriter(sink, table.schema, compression="lz4", use_dictionary=False,
                                          use_byte_stream_split=floats, write_statistics=["time"])
            writer.write_table(table, row_group_size=ROW_GROUP)
            del names, arrays, table
            release(d.residuals, d.thresholds, d.masked)
        assert writer is not None
        writer.close()

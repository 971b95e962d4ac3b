"""Parquet logs in blocks (:mod:`._blocks`): one row group at a time, the whole time column first.

The same columns, types and time conversion as :func:`~bgfdi_cli.logs._parquet.read_parquet_raw`
(its ``_numeric`` and ``_time``): any problem there makes the log one to read whole
(:class:`StreamUnsupported`), so that the whole-log reader reports it.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING

import numpy as np

from bgfdi_cli.config import ProcessingConfig
from bgfdi_cli.logs._block_plan import StreamUnsupported
from bgfdi_cli.logs._formats import REQUIRED_SIGNALS

if TYPE_CHECKING:
    from bgfdi_cli.logs._blocks import BlockedLog


def parquet_batches(path: str, columns: dict[str, str], scaling: Mapping,
                    tparts: list | None) -> Iterator[dict[str, np.ndarray]]:
    """Canonical signal → float64 values (nulls NaN, scaled to SI) per row group; the chunks of
    the time column (``columns["time"]``, then not in the output) appended to ``tparts``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from bgfdi_cli.errors import LogError
    from bgfdi_cli.logs._parquet import _numeric
    from bgfdi_cli.logs._scaling import to_si

    signals = {s: c for s, c in columns.items() if s != "time"}
    names = sorted(set(columns.values()))
    try:
        pf = pq.ParquetFile(path)
        for g in range(pf.metadata.num_row_groups):
            tab = pf.read_row_group(g, columns=names)
            if tab.num_rows == 0:
                continue
            if tparts is not None:
                tparts.extend(tab.column(columns["time"]).chunks)
            out = {}
            for s, c in signals.items():
                v = _numeric(tab.column(c), c, path)
                sc = scaling.get(s)
                out[s] = v if sc is None else to_si(v, s, sc.unit, sc.scale, sc.offset)
            yield out
    except (OSError, pa.ArrowException, ValueError, IndexError, TypeError, LogError) as exc:
        raise StreamUnsupported(f"the file needs the whole-log reader ({exc})") from None


def plan_parquet(path: str, fmt: str, csv_map: Mapping[str, str], scaling: Mapping, time_unit: str,
                 epoch: bool | None, proc: ProcessingConfig, read_bytes: int) -> BlockedLog:
    """The first pass over a Parquet log (see :func:`._blocks.open_blocks`)."""
    from concurrent.futures import ThreadPoolExecutor
    from pathlib import Path

    import pyarrow as pa
    import pyarrow.parquet as pq

    from bgfdi_cli._atomic import sha256_file
    from bgfdi_cli.errors import LogError
    from bgfdi_cli.logs._blocks import _pass1, finish_plan
    from bgfdi_cli.logs._parquet import _time, check_increasing

    if not Path(path).is_file():
        raise LogError("no such file" if not Path(path).exists() else "not a file", path)
    try:
        names = pq.ParquetFile(path).schema_arrow.names
    except (OSError, pa.ArrowException, ValueError, IndexError) as exc:
        raise StreamUnsupported(f"the file needs the whole-log reader ({exc})") from None
    tcol = csv_map.get("time", "time")
    if tcol not in names or any(names.count(c) > 1 for c in set(csv_map.values())):
        raise StreamUnsupported("the columns need the whole-log reader's checks")
    wanted = {k: v for k, v in csv_map.items() if v in names}
    if any(s not in wanted for s in REQUIRED_SIGNALS):
        raise StreamUnsupported("required signals missing")
    tparts: list = []
    with ThreadPoolExecutor(max_workers=1) as pool:
        digest = pool.submit(sha256_file, path)
        _, nonfinite, count, anchors, n = _pass1(path, fmt, [], wanted, scaling, read_bytes, tparts)
        try:
            sha256 = digest.result()
        except OSError as exc:
            raise LogError(f"cannot read: {exc.strerror}", path) from None
    if n == 0:
        raise StreamUnsupported("no data rows")
    try:
        tb = _time(tparts, tcol, time_unit, epoch, path)
        del tparts
        check_increasing(tb.time, tcol, path)
    except LogError:
        raise StreamUnsupported("the time column needs the whole-log reader's checks") from None
    return finish_plan(path, fmt, [], {s: c for s, c in wanted.items()}, tb, nonfinite, count, anchors,
                       proc, scaling, read_bytes, sha256)

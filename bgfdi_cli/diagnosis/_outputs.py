"""Output files of a diagnosis (DESIGN §7): alarms.csv, alarms.parquet, residuals.parquet,
summary.json, report.pdf — atomic as a set and byte-deterministic.

All files are first written into a temporary folder inside ``out_dir`` and then renamed into place
one by one, so that a failure leaves no partial output (the temporary folder is removed). Nothing
time-dependent is written: no creation times, sorted JSON keys, fixed float formatting, parquet
with fixed compression (zstd; residuals: byte-stream-split + LZ4) and no pandas metadata, the PDF with fixed metadata (``bgfdi_cli.report``).

``residuals.parquet``: ``time`` (float64, s), then for each wheel fl fr rl rr ``r1_<w>, a1_<w>,
r2_<w>, a2_<w>, r3_<w>, a3_<w>`` as float32 (7 significant digits: far finer than any envelope; it
halves the file), all-null columns for unavailable residuals, then ``masked_r1_<w>`` … booleans.
Units and provenance (log path and sha256, parameter meta, settings, tool version) are JSON in the
schema metadata under the key ``bgfdi``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from bgfdi_cli import WHEELS, __version__
from bgfdi_cli.diagnosis._result import AlarmEpisode, Diagnosis
from bgfdi_cli.residuals import RESIDUALS

_log = logging.getLogger("bgfdi")

ALARM_COLUMNS: tuple[str, ...] = ("wheel", "residual", "onset_s", "start_s", "end_s", "peak_ratio", "candidates")
UNITS = {"time": "s", "r1": "V", "a1": "V", "r2": "N·m", "a2": "N·m", "r3": "N·m", "a3": "N·m"}
OUTPUT_FILES: tuple[str, ...] = ("alarms.csv", "alarms.parquet", "residuals.parquet", "summary.json", "report.pdf")


def _t(x: float | None) -> float | None:
    return None if x is None else round(float(x), 6)


def alarm_rows(alarms: tuple[AlarmEpisode, ...] | list[AlarmEpisode]) -> list[dict[str, Any]]:
    """The alarm table, one dict per episode (times rounded to 1 µs, peak ratio to 4 decimals)."""
    return [
        {"wheel": a.wheel, "residual": a.residual, "onset_s": _t(a.onset_s), "start_s": _t(a.start_s),
         "end_s": _t(a.end_s), "peak_ratio": round(float(a.peak_ratio), 4),
         "candidates": ";".join(a.candidates)}
        for a in alarms
    ]


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, float):
        return x if np.isfinite(x) else None
    if isinstance(x, int | str | bool) or x is None:
        return x
    if isinstance(x, np.generic):
        return _jsonable(x.item())
    return str(x)


def provenance(d: Diagnosis) -> dict[str, Any]:
    """Log, parameters, settings and tool of a diagnosis, as JSON-able data."""
    p = d.log.provenance
    return _jsonable({
        "log": {"path": p.path, "sha256": p.sha256, "format": p.format, "n_samples": d.log.n,
                "duration_s": round(d.log.duration, 6), "rate_hz": round(1.0 / d.log.dt, 6),
                "notes": list(p.notes), "warnings": list(p.warnings)},
        "params": dict(d.params.meta),
        "settings": {"persistence_s": d.settings.persistence_s, "hold_s": d.settings.hold_s,
                     "differentiator": d.extras.get("differentiator", d.settings.differentiator),
                     "filter_s": d.extras.get("filter_s", d.settings.filter_s)},
        "tool": {"name": "bgfdi", "version": __version__},
    })


def summary(d: Diagnosis) -> dict[str, Any]:
    """The ``summary.json`` document."""
    rows = alarm_rows(d.alarms)
    prov = provenance(d)
    return _jsonable({
        "verdict": d.verdict,
        "alarms": rows,
        "first_alarm_s": min((r["start_s"] for r in rows), default=None),
        "residuals_alarmed": sorted({f"{r['residual']}_{r['wheel']}" for r in rows}),
        "candidates": sorted({c for r in rows for c in r["candidates"].split(";") if c}),
        "unavailable": [{"residual": u.residual, "reason": u.reason} for u in d.unavailable],
        "masked": [{"residual": n, "start_s": _t(s), "end_s": _t(e), "reason": why}
                   for n, s, e, why in d.mask_intervals],
        "log_masked": [{"start_s": _t(m.start_s), "end_s": _t(m.end_s), "reason": m.reason} for m in d.log.masked],
        "log": prov["log"],
        "params": prov["params"],
        "settings": prov["settings"],
        "tool": prov["tool"],
        "ground_truth": d.ground_truth,
    })


def _csv_cell(v: Any) -> str:
    if v is None:
        return ""
    s = repr(v) if isinstance(v, float) else str(v)
    return f'"{s}"' if ("," in s or '"' in s) else s


def write_alarms_csv(d: Diagnosis, path: Path) -> None:
    """``alarms.csv``: header then one row per episode; ``end_s`` empty while still active."""
    lines = [",".join(ALARM_COLUMNS)]
    lines += [",".join(_csv_cell(r[c]) for c in ALARM_COLUMNS) for r in alarm_rows(d.alarms)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


# Arrow arrays straight from numpy buffers: ``pa.array`` (of a list or of an ndarray) imports
# pandas on its first call when pandas is installed (pyarrow's pandas shim), ~0.3 s of CPU under
# the GIL in every diagnose process; ``Array.from_buffers`` does not.
def _validity(valid: np.ndarray | None) -> pa.Buffer | None:
    if valid is None or bool(np.all(valid)):
        return None
    return pa.py_buffer(np.packbits(np.asarray(valid, dtype=bool), bitorder="little"))


def _numeric(values: np.ndarray, typ: pa.DataType, valid: np.ndarray | None = None) -> pa.Array:
    """A float32/float64 Arrow array of ``values`` (cast to ``typ``), nulls where not ``valid``."""
    with np.errstate(over="ignore"):  # beyond float32's range is ±inf in the file, as it should be
        arr = np.ascontiguousarray(values, dtype=np.float32 if typ == pa.float32() else np.float64)
    return pa.Array.from_buffers(typ, arr.size, [_validity(valid), pa.py_buffer(arr)])


def _bools(values: np.ndarray) -> pa.Array:
    v = np.asarray(values, dtype=bool)
    return pa.Array.from_buffers(pa.bool_(), v.size, [None, pa.py_buffer(np.packbits(v, bitorder="little"))])


def _strings(values: list[str]) -> pa.Array:
    data = [v.encode("utf-8") for v in values]
    offsets = np.zeros(len(data) + 1, dtype=np.int32)
    np.cumsum([len(b) for b in data], out=offsets[1:])
    return pa.Array.from_buffers(pa.string(), len(data), [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(data))])


def _optional(values: list[float | None]) -> pa.Array:
    valid = np.array([v is not None for v in values], dtype=bool)
    return _numeric(np.array([np.nan if v is None else v for v in values], dtype=float), pa.float64(), valid)


def _alarm_table(d: Diagnosis) -> pa.Table:
    rows = alarm_rows(d.alarms)
    cols = {
        "wheel": _strings([r["wheel"] for r in rows]),
        "residual": _strings([r["residual"] for r in rows]),
        "onset_s": _optional([a.onset_s for a in d.alarms]),
        "start_s": _optional([a.start_s for a in d.alarms]),
        "end_s": _optional([a.end_s for a in d.alarms]),
        "peak_ratio": _optional([a.peak_ratio for a in d.alarms]),
        "candidates": _strings([r["candidates"] for r in rows]),
    }
    meta = {"bgfdi": _json(provenance(d))}
    return pa.Table.from_arrays(list(cols.values()), names=list(cols)).replace_schema_metadata(meta)


def residual_table(d: Diagnosis) -> pa.Table:
    """The ``residuals.parquet`` table (see module docstring)."""
    n = d.log.n
    names: list[str] = ["time"]
    arrays: list[pa.Array] = [_numeric(d.time, pa.float64())]
    avail = np.isfinite(d.residuals).any(axis=0)  # (3, 4)
    for w, wn in enumerate(WHEELS):
        for k, rk in enumerate(RESIDUALS):
            for sym, arr in ((rk, d.residuals), (f"a{rk[1:]}", d.thresholds)):
                names.append(f"{sym}_{wn}")
                if avail[k, w]:
                    arrays.append(_numeric(arr[:, k, w], pa.float32()))
                else:
                    arrays.append(pa.nulls(n, pa.float32()))
    for w, wn in enumerate(WHEELS):
        for k, rk in enumerate(RESIDUALS):
            names.append(f"masked_{rk}_{wn}")
            arrays.append(_bools(d.masked[:, k, w]))
    meta = provenance(d)
    meta["units"] = UNITS
    meta["unavailable"] = {u.residual: u.reason for u in d.unavailable}
    meta["columns"] = ("r<k>_<w>: nominal residual k of wheel w; a<k>_<w>: adaptive threshold (envelope "
                       "−a ≤ r ≤ a); masked_r<k>_<w>: sample excluded from the alarm logic")
    schema_meta = {"bgfdi": _json(_jsonable(meta))}
    return pa.Table.from_arrays(arrays, names=names).replace_schema_metadata(schema_meta)


def _write_parquet(table: pa.Table, path: Path) -> None:
    # no dictionary encoding: residual floats are all distinct (it would be tried and dropped, at
    # 3× the write time and a larger file)
    with pa.OSFile(os.fsencode(path), "wb") as sink:  # bytes: a folder name that is not UTF-8 works too
        pq.write_table(table, sink, compression="zstd", use_dictionary=False, write_statistics=True)


def _write_residuals(table: pa.Table, path: Path) -> None:
    # Float columns byte-stream-split (their exponent bytes, then mantissa bytes: they compress) and
    # LZ4; statistics for ``time`` only (min/max of noise is of no use for selecting row groups).
    # Measured on 1,000,001 rows: 0.23 s and 65 MB, against 0.36 s and 79 MB with plain zstd;
    # it reads back faster too (0.08 s against 1.1 s).
    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    with pa.OSFile(os.fsencode(path), "wb") as sink:
        pq.write_table(table, sink, compression="lz4", use_dictionary=False, use_byte_stream_split=floats,
                       write_statistics=["time"])


def write_outputs(d: Diagnosis, out_dir: str | os.PathLike[str], *, report: bool = True) -> list[Path]:
    """Write every output file of ``d`` into ``out_dir`` (created); return their paths.

    Files are written into a temporary folder inside ``out_dir`` and renamed into place only when
    all of them were written; on any error nothing new is left behind. With ``report=False`` no
    ``report.pdf`` is written and a stale one from an earlier run is removed.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=".bgfdi-", dir=out))
    except OSError as exc:  # name the folder, not the temporary name it was refused
        raise OSError(exc.errno, exc.strerror, str(out)) from None
    try:
        return _write_all(d, out, tmp, report)
    except OSError as exc:  # the report's full disk included: atomic_path makes it ENOSPC
        name = Path(exc.filename).name if exc.filename else ""
        raise OSError(exc.errno, exc.strerror, str(out / name) if name in OUTPUT_FILES else str(out)) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _json(obj: Any, **kw: Any) -> str:
    """JSON text, non-ASCII kept as is; a lone surrogate (a file name that is not UTF-8, as
    Python decodes it) written as its ``\\udcXX`` escape, so the text is valid UTF-8 and JSON."""
    text = json.dumps(obj, sort_keys=True, ensure_ascii=False, **kw)
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def _write_all(d: Diagnosis, out: Path, tmp: Path, report: bool) -> list[Path]:
    """write_outputs' body: the files into ``tmp``, then each renamed into ``out``."""
    def tables() -> None:
        _write_parquet(_alarm_table(d), tmp / "alarms.parquet")
        _write_residuals(residual_table(d), tmp / "residuals.parquet")

    # the parquet files on a thread while the report is drawn: pyarrow's writer (LZ4, zstd)
    # releases the GIL, matplotlib holds it; every file is written on its own, so the bytes
    # do not depend on the scheduling
    with ThreadPoolExecutor(max_workers=1) as pool:
        parquet = pool.submit(tables)
        write_alarms_csv(d, tmp / "alarms.csv")
        (tmp / "summary.json").write_text(_json(summary(d), indent=2, allow_nan=False) + "\n", encoding="utf-8")
        if report:
            from bgfdi_cli.report import write_report

            write_report(d, tmp / "report.pdf")
        parquet.result()
    written = []
    for f in OUTPUT_FILES:
        if (tmp / f).exists():
            (tmp / f).chmod(0o644)
            (tmp / f).replace(out / f)
            written.append(out / f)
    if not report:
        with contextlib.suppress(FileNotFoundError):
            (out / "report.pdf").unlink()
    return written

"""Every log format's I/O: :func:`read_log` → :class:`Log`, :func:`write_log`, and the
format-preserving rewriters :func:`rewrite_csv`, :func:`rewrite_mcap` (``bgfdi inject``).

Formats follow the file name: ``.csv``, ``.csv.gz``, ``.csv.zst`` (docs/design.md §1.1),
``.mcap`` with JSON or ROS 2 channels (§1.2), ``.parquet`` (§1.6), ASAM MDF ``.mf4``, ``.mdf``,
``.dat`` (§1.7) and CAN logs ``.blf``, ``.asc``, ``.trc`` with a DBC (§1.8). The signal map of the
vehicle configuration (or ``signal_map``) says which column / topic field / channel / DBC signal
feeds each canonical signal, in which unit and scaling, and how the time base reads (§1.9).
:func:`expand_inputs` turns folders and glob patterns into lists of logs.
Every problem a user can cause raises a :class:`~bgfdi_cli.errors.LogError` naming the file.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from bgfdi_cli import WHEELS
from bgfdi_cli._atomic import atomic_path, sha256_file
from bgfdi_cli._lazy import lazy_attributes
from bgfdi_cli.config import (
    CANONICAL_SIGNALS,
    VEHICLE_SIGNALS,
    WHEEL_SIGNALS,
    SignalMap,
    VehicleConfig,
    load_config,
)
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._assemble import RawLog, assemble
from bgfdi_cli.logs._contents import (
    FileContents,
    Stream,
    contents_json,
    describe_file,
    format_contents,
    map_coverage,
)
from bgfdi_cli.logs._describe import describe_log, format_description, unavailable_residuals
from bgfdi_cli.logs._formats import DECIMALS, FORMAT_KINDS, FORMATS, REQUIRED_SIGNALS, detect_format
from bgfdi_cli.logs._inputs import expand_inputs
from bgfdi_cli.logs._scaling import apply_scaling
from bgfdi_cli.logs._types import Log, MaskedInterval, Provenance, SourceInfo
from bgfdi_cli.logs._uniform import uniform_time_base

#: the rewriters load on first use (pyarrow's CSV module, the compiled MCAP scanner)
_WHERE = {"rewrite_csv": "_csv_rewrite", "rewrite_mcap": "mcap.rewrite", "open_blocks": "_blocks",
          "BlockedLog": "_blocks", "LogBlock": "_blocks", "StreamUnsupported": "_blocks"}

if TYPE_CHECKING:
    from bgfdi_cli.logs._blocks import BlockedLog, LogBlock, StreamUnsupported, open_blocks
    from bgfdi_cli.logs._csv_rewrite import rewrite_csv
    from bgfdi_cli.logs.mcap.rewrite import rewrite_mcap

__getattr__, __dir__ = lazy_attributes(__name__, _WHERE, globals())


def default_csv_map() -> dict[str, str]:
    """Canonical signal → CSV column for signals the signal map leaves out: the canonical name."""
    return {"time": "time", **{s: s for s in CANONICAL_SIGNALS}}


def default_mcap_map() -> dict[str, tuple[str, str]]:
    """Canonical signal → (topic, field) for signals the signal map leaves out (docs/design.md §1.2)."""
    out = {f"{s}_{w}": (f"/traction/{w}", s) for s in WHEEL_SIGNALS for w in WHEELS}
    out.update({v: ("/vehicle/state", v) for v in VEHICLE_SIGNALS})
    return out


def read_log(path: str | os.PathLike[str], cfg: VehicleConfig | None = None, *,
             signal_map: SignalMap | None = None) -> Log:
    """Read a log onto one time base.

    Parameters
    ----------
    path : str or PathLike
        One of :data:`FORMATS` by its suffix; anything else is a ``LogError``.
    cfg : VehicleConfig, optional
        Vehicle configuration (signal map, ``[processing]`` limits); default the reference vehicle.
    signal_map : SignalMap, optional
        Overrides ``cfg.signals``. Canonical signals that the map leaves out are read from their
        canonical column / topic (:func:`default_csv_map`, :func:`default_mcap_map`).

    Returns
    -------
    Log
        Time [s] (n,), per-wheel arrays (n, 4) in wheel order fl, fr, rl, rr, the vehicle signals
        present (all in SI), masks, and provenance (path, sha256, format, sources, notes, warnings,
        metadata; ``epoch`` and ``start_ns`` when the time base is an epoch: then ``time`` is
        seconds from the first sample).

    Raises
    ------
    LogError
        Unknown format, unreadable file, missing required signals (all named), a non-numeric
        cell (row and column), time not strictly increasing or duplicated (where), too few
        samples, a required signal mostly missing.
    """
    p = str(path)
    fmt = detect_format(p)
    if cfg is None:
        cfg = load_config()
    smap = signal_map if signal_map is not None else cfg.signals
    if not Path(p).is_file():
        raise LogError("no such file" if not Path(p).exists() else "not a file", p)
    # the digest is computed on a thread while the file is parsed (hashlib and pyarrow's reader
    # release the GIL); a file that cannot be read is reported as before, ahead of parse errors
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=1) as pool:
        hashing = pool.submit(sha256_file, p)

        def digest() -> str:
            try:
                return hashing.result()
            except OSError as exc:
                raise LogError(f"cannot read: {exc.strerror}", p) from None

        try:
            raw = _read_raw(p, fmt, smap)
        except BaseException:
            digest()  # an unreadable file: that error first
            raise
        raw.sha256 = digest()
    return _with_epoch(assemble(raw, cfg.processing))


def _read_raw(p: str, fmt: str, smap: SignalMap) -> RawLog:
    """The format's reader, then the map's units and scaling (MDF and CAN readers apply them
    themselves, with the file's or the DBC's unit where the map gives none)."""
    section = {"mcap": "mcap", "mdf": "mdf", "can": "can"}.get(FORMAT_KINDS.get(fmt, fmt), "csv")
    tspec = smap.time.get(section)
    if fmt == "mcap":
        from bgfdi_cli.logs.mcap.reader import read_mcap_raw

        raw = read_mcap_raw(p, {**default_mcap_map(), **smap.mcap}, "", time_field=smap.mcap_time)
    elif fmt == "parquet":
        from bgfdi_cli.logs._parquet import read_parquet_raw

        raw = read_parquet_raw(p, {**default_csv_map(), **smap.csv}, "",
                               time_unit=tspec.unit if tspec else "s", epoch=tspec.epoch if tspec else None)
    elif section == "mdf" and fmt == "mf4" and not smap.mdf and smap.can is not None and smap.can.signals:
        from bgfdi_cli.logs._can import read_can_raw  # CAN bus logging inside MDF4, decoded with the DBC

        return read_can_raw(p, fmt, smap.can, smap.scaling.get("can", {}), "")
    elif section == "mdf":
        from bgfdi_cli.logs._mdf import read_mdf_raw

        return read_mdf_raw(p, smap.mdf, smap.scaling.get("mdf", {}), "",
                            epoch=tspec.epoch if tspec else None)
    elif section == "can":
        from bgfdi_cli.logs._can import read_can_raw

        return read_can_raw(p, fmt, smap.can, smap.scaling.get("can", {}), "")
    else:
        from bgfdi_cli.logs._csv import read_csv_raw

        raw = read_csv_raw(p, fmt, {**default_csv_map(), **smap.csv}, "",
                           time_unit=tspec.unit if tspec else "s", epoch=tspec.epoch if tspec else None)
    apply_scaling(raw, smap.scaling.get(section, {}))
    return raw


def _with_epoch(log: Log) -> Log:
    """Mark an epoch time base in the provenance (an MCAP's log_time when it is one)."""
    import dataclasses

    from bgfdi_cli.logs._timebase import EPOCH_MIN_S, utc_text

    p = log.provenance
    if p.start_ns is None:
        return log
    notes = p.notes
    if p.format == "mcap":
        if abs(p.start_ns) < EPOCH_MIN_S * 1e9:
            return log
        notes = (*notes, f"time base is an epoch (log_time ≥ {EPOCH_MIN_S:g} s): times are seconds "
                         f"from {utc_text(p.start_ns)}")
    return dataclasses.replace(log, provenance=dataclasses.replace(p, epoch=True, notes=notes))


def write_log(log: Log, path: str | os.PathLike[str], *,
              metadata: Mapping[str, Mapping[str, str]] | None = None,
              vehicle_rate: float | None = None, compression: str = "zstd",
              message_indexes: bool = True) -> None:
    """Write a log atomically and deterministically; the format follows the file name.

    Parquet (``.parquet``): the CSV's columns as float64, zstd, one row group per 2**20 rows.
    CSV (``.csv``, ``.csv.gz``, ``.csv.zst``): canonical header ``time, voltage_fl … voltage_rr,
    current_…, motor_angle_…, wheel_angle_…`` then the vehicle signals present, one row per sample,
    fixed decimals per signal (:data:`DECIMALS`), NaN as empty cells; ``metadata`` is ignored
    (write a JSON beside). MCAP: topics ``/traction/<w>`` at the log's rate and ``/vehicle/state``
    (decimated to ``vehicle_rate`` Hz when given), JSON encoding with jsonschema schemas,
    ``log_time = publish_time = T0_NS + round(time·1e9)``, ``metadata`` as metadata records,
    chunk ``compression`` ``"zstd"``, ``"lz4"`` or ``"none"``; ``message_indexes=False`` leaves out
    the per-message index records (chunk, metadata and statistics indexes stay; readers scan the
    chunks), which halves the file of a 200 Hz log.

    Samples the loader filled (``"nan …"`` masked intervals, ``vehicle_valid`` False) are written
    as missing again, so that read → write keeps a log's missing values missing.
    """
    fmt = detect_format(path)
    if fmt in FORMAT_KINDS:
        raise LogError(f"bgfdi reads {fmt} logs but does not write them (write .csv, .parquet or .mcap)",
                       path)
    with atomic_path(path) as tmp:
        if fmt == "parquet":
            from bgfdi_cli.logs._parquet import write_parquet

            write_parquet(log, str(tmp))
        elif fmt == "mcap":
            from bgfdi_cli.logs.mcap.canonical import write_mcap

            write_mcap(log, str(tmp), metadata=metadata, vehicle_rate=vehicle_rate,
                       compression=compression, message_indexes=message_indexes)
        else:
            from bgfdi_cli.logs._csv import write_csv

            write_csv(log, str(tmp), fmt)


__all__ = [
    "BlockedLog",
    "DECIMALS",
    "FORMATS",
    "REQUIRED_SIGNALS",
    "Log",
    "MaskedInterval",
    "Provenance",
    "SourceInfo",
    "default_csv_map",
    "default_mcap_map",
    "describe_log",
    "detect_format",
    "expand_inputs",
    "format_description",
    "LogBlock",
    "open_blocks",
    "read_log",
    "rewrite_csv",
    "rewrite_mcap",
    "StreamUnsupported",
    "unavailable_residuals",
    "uniform_time_base",
    "write_log",
    # what a file holds, without a signal map (logs/_describe.py)
    "FileContents",
    "Stream",
    "contents_json",
    "describe_file",
    "format_contents",
    "map_coverage",
]

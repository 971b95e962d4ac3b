"""What the loader found in a log, as plain data (for ``bgfdi inspect`` and reports); and what a
file holds, read without a signal map (:func:`describe_file`, :class:`FileContents`), for when the
map does not fit and for ``bgfdi config init``."""

from __future__ import annotations

import importlib
import inspect
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.config import VEHICLE_SIGNALS
from bgfdi_cli.logs._formats import REQUIRED_SIGNALS
from bgfdi_cli.logs._types import Log


def unavailable_residuals(log: Log) -> tuple[tuple[str, str], ...]:
    """Residuals that cannot be computed on this log, and why: ``(("r3_fl", "no speed ..."), ...)``.

    r3 needs the vehicle ``speed`` for the tire force Fx (docs/design.md §2, §3); r1 and r2 need only the
    required per-wheel signals, which every loaded log has.
    """
    if log.speed is None:
        return tuple((f"r3_{w}", "no vehicle speed in the log (needed for the tire force Fx)")
                     for w in WHEELS)
    return ()


def accuracy_notes(log: Log) -> tuple[str, ...]:
    """Caveats on residual accuracy that follow from the signals present."""
    out = []
    if log.speed is not None and log.yaw_rate is None:
        out.append("no yaw_rate: r3 takes each wheel's ground speed as the vehicle speed "
                   "(yaw_rate = 0), less accurate in turns")
    return tuple(out)


def no_time_column(column: str, header: list[str] | tuple[str, ...], shown: int = 12) -> str:
    """The message of a CSV without the mapped time column: the header's first names and the fix."""
    names = [h for h in header if h]
    listed = ", ".join(repr(h) for h in names[:shown]) + (", …" if len(names) > shown else "")
    return (f"no time column {column!r} in the header, which has {len(names)} columns: {listed}; "
            'map the log\'s time column with [signals.csv] time = "…" in a configuration given with '
            "--config (bgfdi config init LOG -o FILE drafts one)")


def _r(x: float, nd: int = 6) -> float:
    return float(round(float(x), nd))


def describe_log(log: Log) -> dict[str, Any]:
    """A JSON-ready description: format, duration, rates per source, signals, masks, notes.

    Keys: path, sha256, format, n_samples, start_s, end_s, duration_s, rate_hz, sources
    [{name, n_samples, rate_hz, signals}], signals {present, missing}, unavailable
    [{residual, reason}], accuracy_notes, masked [{start_s, end_s, reason}],
    masked_fraction, notes, warnings, metadata.
    """
    p = log.provenance
    present = [s for s in REQUIRED_SIGNALS] + [v for v in VEHICLE_SIGNALS if v in log.vehicle]
    missing = [v for v in VEHICLE_SIGNALS if v not in log.vehicle]
    return {
        "path": p.path,
        "sha256": p.sha256,
        "format": p.format,
        "start_ns": p.start_ns,
        "n_samples": log.n,
        "start_s": _r(log.time[0]),
        "end_s": _r(log.time[-1]),
        "duration_s": _r(log.duration),
        "rate_hz": _r(1.0 / log.dt, 3),
        "sources": [{"name": s.name, "n_samples": s.n_samples, "rate_hz": _r(s.rate_hz, 3),
                     "start_s": _r(s.start_s), "end_s": _r(s.end_s), "max_step_s": _r(s.max_step_s),
                     "jitter_s": _r(s.jitter_s, 9), "signals": list(s.signals)} for s in p.sources],
        "signals": {"present": present, "missing": missing},
        "unavailable": [{"residual": r, "reason": why} for r, why in unavailable_residuals(log)],
        "accuracy_notes": list(accuracy_notes(log)),
        "masked": [{"start_s": _r(m.start_s), "end_s": _r(m.end_s), "reason": m.reason}
                   for m in log.masked],
        "masked_fraction": _r(float(np.count_nonzero(~log.valid)) / log.n),
        "notes": list(p.notes),
        "warnings": list(p.warnings),
        "metadata": dict(sorted(p.metadata.items())),
    }


def format_description(d: dict[str, Any]) -> str:
    """Human-readable text of :func:`describe_log`'s output."""
    lines = [
        f"{d['path']}",
        f"  format     {d['format']}   sha256 {d['sha256'][:16]}…",
        f"  samples    {d['n_samples']}   {d['start_s']:g} … {d['end_s']:g} s "
        f"(duration {d['duration_s']:g} s)   time base {d['rate_hz']:g} Hz",
        "  sources",
    ]
    for s in d["sources"]:
        sigs = list(s["signals"])
        if set(REQUIRED_SIGNALS) <= set(sigs):
            sigs = ["the 16 per-wheel signals"] + [v for v in sigs if v not in REQUIRED_SIGNALS]
        lines.append(f"    {s['name']:<18} {s['n_samples']:>9} samples  {s['rate_hz']:>10g} Hz  "
                     f"{s['start_s']:g} … {s['end_s']:g} s  jitter {s['jitter_s'] * 1e6:.3g} µs  "
                     f"longest step {s['max_step_s'] * 1e3:.3g} ms")
        lines.append(f"    {'':<18} {', '.join(sigs) if sigs else '(not used)'}")
    vehicle_present = [v for v in d["signals"]["present"] if v in VEHICLE_SIGNALS]
    lines.append("  signals    all 16 required per-wheel signals; vehicle: "
                 + (", ".join(vehicle_present) if vehicle_present else "none"))
    if d["signals"]["missing"]:
        lines.append("  missing    " + ", ".join(d["signals"]["missing"]))
    if d["unavailable"]:
        lines.append("  unavailable residuals")
        for u in d["unavailable"]:
            lines.append(f"    {u['residual']}: {u['reason']}")
    else:
        lines.append("  residuals  r1, r2, r3 available on every wheel")
    for note in d["accuracy_notes"]:
        lines.append(f"  note       {note}")
    if d["masked"]:
        n, span = len(d["masked"]), sum(m["end_s"] - m["start_s"] for m in d["masked"])
        lines.append(f"  masked     {span:.1f} s in {n} interval{'' if n == 1 else 's'} "
                     f"({100.0 * d['masked_fraction']:.2f} % of the samples)")
        shown = d["masked"][:20]
        for m in shown:
            lines.append(f"    {m['start_s']:>12.6f} … {m['end_s']:<12.6f} {m['reason']}")
        if len(d["masked"]) > len(shown):
            lines.append(f"    … {len(d['masked']) - len(shown)} more (see --json)")
    else:
        lines.append("  masked     none")
    for note in d["notes"]:
        lines.append(f"  done       {note}")
    for w in d["warnings"]:
        lines.append(f"  WARNING    {w}")
    if d["metadata"]:
        lines.append("  metadata")
        for k, v in d["metadata"].items():
            lines.append(f"    {k} = {v}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# what a file holds, without a signal map


@dataclass(frozen=True)
class Stream:
    """One stream of a file: a CSV/Parquet table (``name`` ``"table"``), an MCAP topic, an MDF
    channel group, a CAN message. ``fields``: its columns / numeric field paths (arrays as
    ``"a[]"``) / channels / signals; ``schema``: its type in words; ``count``: rows or messages
    when known cheaply; ``rate_hz`` when known; ``units``: the unit of each field when the file
    says them (MDF channels, DBC signals; "" for none), else ()."""

    name: str
    fields: tuple[str, ...]
    schema: str = ""
    count: int | None = None
    rate_hz: float | None = None
    units: tuple[str, ...] = ()


@dataclass(frozen=True)
class FileContents:
    """What a log file holds. ``section`` is the signal map's table for this format (``"csv"``
    for CSV and Parquet, ``"mcap"``); ``streams`` in a deterministic order; ``note``: what the
    listing lacks and why (a CAN log without a DBC), or ""."""

    path: str
    format: str
    section: str
    streams: tuple[Stream, ...]
    note: str = ""

    def candidates(self) -> list[tuple[str, Any]]:
        """(label, signal-map value) of every mappable field, in order: a column name, or
        ``{topic, field}`` for a topic (section ``"mcap"``), ``{message, signal}`` for a CAN
        message (section ``"can"``). Array fields (``"a[]"``) are left out."""
        out: list[tuple[str, Any]] = []
        for s in self.streams:
            for f in s.fields:
                if f.endswith("[]"):
                    continue
                if self.section == "mcap":
                    out.append((f"{s.name} {f}", {"topic": s.name, "field": f}))
                elif self.section == "can":
                    out.append((f"{s.name}.{f}", {"message": s.name, "signal": f}))
                else:
                    out.append((f, f))
        return out


#: The content readers, by format (the file name's ending): ``"module:function"`` taking the
#: path and returning :class:`FileContents`. A new format plugs in with one entry, e.g.
#: ``CONTENT_READERS["mf4"] = "bgfdi_cli.logs._mdf:mdf_contents"``; its map ``section`` names
#: its table of the signal map, and :meth:`FileContents.candidates` its map values (override
#: by giving ``Stream.fields`` what the map takes).
CONTENT_READERS: dict[str, str] = {
    "csv.gz": "bgfdi_cli.logs._contents:csv_contents",
    "csv.zst": "bgfdi_cli.logs._contents:csv_contents",
    "csv": "bgfdi_cli.logs._contents:csv_contents",
    "parquet": "bgfdi_cli.logs._contents:parquet_contents",
    "mcap": "bgfdi_cli.logs._contents:mcap_contents",
    "mf4": "bgfdi_cli.logs._mdf_contents:mdf_contents",
    "mdf": "bgfdi_cli.logs._mdf_contents:mdf_contents",
    "dat": "bgfdi_cli.logs._mdf_contents:mdf_contents",
    "blf": "bgfdi_cli.logs._can_contents:can_contents",
    "asc": "bgfdi_cli.logs._can_contents:can_contents",
    "trc": "bgfdi_cli.logs._can_contents:can_contents",
}


def _content_reader(path: str) -> Callable[[str], FileContents]:
    name = Path(path).name.lower()
    for fmt in sorted(CONTENT_READERS, key=len, reverse=True):
        if name.endswith("." + fmt):
            module, func = CONTENT_READERS[fmt].split(":")
            return getattr(importlib.import_module(module), func)  # type: ignore[no-any-return]
    from bgfdi_cli.errors import LogError

    raise LogError(f"unknown log format (known: {', '.join('.' + f for f in CONTENT_READERS)})", path)


def describe_file(path: str, *, dbc: str | None = None) -> FileContents:
    """What the log at ``path`` holds (columns; topics with schema, message count, fields),
    read without a signal map; ``dbc``: the DBC that names a CAN log's messages and signals
    (other formats ignore it). Raises LogError for an unknown format or an unreadable file."""
    from bgfdi_cli.errors import LogError

    if not Path(path).is_file():
        raise LogError("no such file" if not Path(path).exists() else "not a file", path)
    reader = _content_reader(path)
    if dbc is not None and "dbc" in inspect.signature(reader).parameters:
        return reader(path, dbc=dbc)  # type: ignore[call-arg]
    return reader(path)


def map_coverage(contents: FileContents, section_map: Mapping[str, Any]) -> dict[str, list[str]]:
    """Which canonical signals the signal map (``section_map``: canonical → column, or →
    ``(topic, field)``) finds in the file: ``{"found": [...], "not_found": [...]}``; each
    not-found entry says what the map looks for (``"current_fl (column 'I_FL')"``)."""
    names: set[Any] = set()
    for s in contents.streams:
        for f in s.fields:
            names.add((s.name, f) if contents.section in ("mcap", "can") else f)
    found, not_found = [], []
    for sig, where in section_map.items():
        key = tuple(where) if isinstance(where, list | tuple) else where
        if contents.section == "mcap" and isinstance(where, Mapping):
            key = (where.get("topic"), where.get("field"))
        if contents.section == "can" and isinstance(where, Mapping):
            key = (where.get("message"), where.get("signal"))
        if isinstance(key, tuple) and len(key) == 2 and isinstance(key[1], str) and "[" in key[1]:
            # "position[wheel_fl]", "a[1].b": the schema says "position[]", "a[]"
            norm = re.sub(r"\[[^\]]*\]", "[]", key[1])
            head = norm.split("[]", 1)[0] + "[]"
            if (key[0], norm) in names or (key[0], head) in names:
                found.append(sig)
                continue
        if key in names:
            found.append(sig)
        elif isinstance(key, tuple) and len(key) == 2 and contents.section == "can":
            not_found.append(f"{sig} (message {key[0]} signal {key[1]})")
        elif isinstance(key, tuple) and len(key) == 2:
            not_found.append(f"{sig} (topic {key[0]} field {key[1]})")
        else:
            not_found.append(sig if key == sig else f"{sig} (column {key!r})")
    return {"found": found, "not_found": not_found}


def contents_json(contents: FileContents) -> dict[str, Any]:
    """A JSON-ready form of :class:`FileContents`."""
    return {"path": contents.path, "format": contents.format, "map_section": contents.section,
            **({"note": contents.note} if contents.note else {}),
            "streams": [{"name": s.name, "schema": s.schema, "count": s.count, "rate_hz": s.rate_hz,
                         "fields": list(s.fields), **({"units": list(s.units)} if s.units else {})}
                        for s in contents.streams]}


_COUNTED = {"csv": "rows", "mdf": "samples", "can": "frames"}


def format_contents(contents: FileContents, coverage: Mapping[str, list[str]] | None = None,
                    *, max_fields: int = 40) -> str:
    """Human-readable text of a file's contents (and, given, of the map's coverage)."""
    lines = [f"{contents.path}", f"  format     {contents.format} (signal map [signals.{contents.section}])"]
    if contents.note:
        lines.append(f"  note       {contents.note}")
    for s in contents.streams:
        head = f"  {s.name}" if contents.section != "csv" else f"  columns ({len(s.fields)})"
        extra = [x for x in (s.schema, None if s.count is None else
                             f"{s.count} {_COUNTED.get(contents.section, 'messages')}",
                             None if s.rate_hz is None else f"{s.rate_hz:g} Hz") if x]
        lines.append(head + (f"   {', '.join(extra)}" if extra else ""))
        shown = [f"{f} [{u}]" if u else f for f, u in zip(s.fields, s.units or ("",) * len(s.fields),
                                                            strict=True)][:max_fields]
        more = len(s.fields) - len(shown)
        text = ", ".join(shown) + (f", … {more} more (see --json)" if more else "")
        empty = "(signals not named)" if contents.section == "can" else "(no numeric fields)"
        lines.append(f"    {text if text else empty}")
    if coverage is not None:
        lines.append(f"  map finds  {len(coverage['found'])} signals: "
                     + (", ".join(coverage["found"]) if coverage["found"] else "none"))
        if coverage["not_found"]:
            lines.append(f"  not found  {len(coverage['not_found'])}: " + ", ".join(coverage["not_found"]))
    return "\n".join(lines)

"""MCAP logs with JSON channels (DESIGN §1.2): reader with fallbacks, and the canonical writer.

Reading takes the fast path first: the summary's chunk indexes, messages in file order
(``log_time_order=False``), sorted afterwards with numpy. When the summary is missing, cannot be
read, or disagrees with what the chunks hold, the file is read sequentially record by record; a
file cut short (a logger that died) yields what was readable, with a warning naming the last
good time. ``time`` is ``log_time`` relative to the first message of the mapped topics.

Writing: ``/traction/<w>`` at the log's rate and ``/vehicle/state`` (optionally decimated), JSON
with jsonschema schemas, values with the CSV's fixed decimals, ``log_time = publish_time =
T0_NS + round(time·1e9)``, a fixed library string: the bytes depend only on the inputs.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from operator import itemgetter
from typing import Any, BinaryIO

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.config import VEHICLE_SIGNALS, WHEEL_SIGNALS
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._assemble import RawLog, RawSource
from bgfdi_cli.logs._formats import decimals
from bgfdi_cli.logs._types import Log

#: log_time [ns since epoch] written for ``time == 0`` (2026-01-01T00:00:00Z): fixed, so that
#: output is deterministic.
T0_NS = 1_767_225_600_000_000_000
#: Header ``library`` string written (no version, so that bytes do not change between releases).
LIBRARY = "bgfdi"
TRACTION_SCHEMA = "bgfdi.TractionSample"
VEHICLE_SCHEMA = "bgfdi.VehicleState"

#: Exceptions that mean "the bytes are not a well-formed MCAP" (mcap raises several kinds).
_BROKEN = (Exception,)


class _Collected:
    """Messages of the mapped topics: per topic, log times and raw JSON payloads."""

    def __init__(self, topics: set[str]) -> None:
        self.topics = topics
        self.times: dict[str, list[int]] = {t: [] for t in topics}
        self.datas: dict[str, list[bytes]] = {t: [] for t in topics}
        self.encoding: dict[str, str] = {}
        self.total = 0  # messages of every topic
        self.metadata: dict[str, str] = {}

    def last_time_ns(self) -> int | None:
        ends = [max(v) for v in self.times.values() if v]
        return max(ends) if ends else None


def _read_fast(fh: BinaryIO, topics: set[str]) -> tuple[_Collected | None, list[str]]:
    """Indexed read; (None, why) when the summary is missing, unreadable or inconsistent."""
    from mcap.reader import SeekingReader

    notes: list[str] = []
    try:
        reader = SeekingReader(fh)
        summary = reader.get_summary()
    except _BROKEN as exc:
        return None, [f"summary unreadable ({type(exc).__name__})"]
    if summary is None or not summary.chunk_indexes:
        return None, ["no summary or chunk index"]
    got = _Collected(topics)
    try:
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            got.total += 1
            topic = channel.topic
            if topic in topics:
                got.encoding[topic] = channel.message_encoding
                got.times[topic].append(message.log_time)
                got.datas[topic].append(message.data)
        stats = summary.statistics
        if stats is not None and stats.message_count != got.total:
            return None, [f"summary inconsistent (statistics count {stats.message_count} messages, "
                          f"the chunks hold {got.total})"]
        n_idx = len(summary.metadata_indexes)
        if (stats.metadata_count == n_idx) if stats is not None else n_idx > 0:
            for rec in reader.iter_metadata():
                _add_metadata(got.metadata, rec.name, rec.metadata)
        else:
            fh.seek(0)
            from mcap.records import Metadata
            from mcap.stream_reader import StreamReader

            for rec in StreamReader(fh, emit_chunks=True).records:
                if isinstance(rec, Metadata):
                    _add_metadata(got.metadata, rec.name, rec.metadata)
    except _BROKEN as exc:
        return None, [f"indexed read failed ({type(exc).__name__}: {exc})"]
    return got, notes


def _add_metadata(out: dict[str, str], name: str, data: Mapping[str, str]) -> None:
    for k in sorted(data):
        out[f"{name}.{k}"] = str(data[k])


def _read_sequential(fh: BinaryIO, topics: set[str], path: str) -> tuple[_Collected, str | None]:
    """Record-by-record read; returns what was read and, if the file stops early, why."""
    from mcap.records import Channel, Footer, Message, Metadata
    from mcap.stream_reader import StreamReader

    fh.seek(0)
    got = _Collected(topics)
    channels: dict[int, str] = {}
    finished = False
    try:
        for rec in StreamReader(fh, skip_magic=False).records:
            if isinstance(rec, Message):
                got.total += 1
                topic = channels.get(rec.channel_id)
                if topic is None:
                    raise LogError(f"message on unknown channel {rec.channel_id}", path)
                if topic in topics:
                    got.times[topic].append(rec.log_time)
                    got.datas[topic].append(rec.data)
            elif isinstance(rec, Channel):
                channels[rec.id] = rec.topic
                if rec.topic in topics:
                    got.encoding[rec.topic] = rec.message_encoding
            elif isinstance(rec, Metadata):
                _add_metadata(got.metadata, rec.name, rec.metadata)
            elif isinstance(rec, Footer):
                finished = True
    except LogError:
        raise
    except _BROKEN as exc:
        reason = f"{type(exc).__name__}: {exc}".rstrip(": ")
        if got.total == 0:
            if fh.seek(0) == 0 and fh.read(8) != b"\x89MCAP0\r\n":
                raise LogError("not an MCAP file (bad magic bytes)", path) from None
            raise LogError(f"unreadable MCAP: no message could be read ({reason})", path) from None
        return got, reason
    if not finished:
        return got, "no footer"
    return got, None


def _decode(topic: str, fields: list[str], times: list[int], datas: list[bytes],
            path: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Decode one topic's JSON payloads → sorted int64 log times (m,), per-field float arrays."""
    lt = np.array(times, dtype=np.int64)
    order = None
    if lt.size > 1 and np.any(np.diff(lt) < 0):
        order = np.argsort(lt, kind="stable")
        lt = lt[order]
    loads = json.loads
    try:
        objs = [loads(d) for d in datas]  # the hot path: one json.loads per message
    except (ValueError, UnicodeDecodeError):
        for i, d in enumerate(datas):
            try:
                loads(d)
            except (ValueError, UnicodeDecodeError):
                raise LogError(f"topic {topic}: message {i + 1} (log_time {times[i]} ns) is not "
                               f"valid JSON", path) from None
        raise
    values: dict[str, np.ndarray] = {}
    try:
        table = np.array(list(map(itemgetter(*fields), objs)), dtype=float).reshape(len(objs), -1)
        for j, f in enumerate(fields):
            values[f] = table[:, j]
    except (KeyError, TypeError, ValueError):
        for f in fields:
            col = [o.get(f) if isinstance(o, dict) else None for o in objs]
            if all(v is None for v in col):
                continue  # field absent on this topic: the signal is missing
            try:
                values[f] = np.array(col, dtype=float)
            except (TypeError, ValueError):
                for i, v in enumerate(col):
                    if v is not None and not isinstance(v, int | float):
                        raise LogError(f"topic {topic}, field {f}: message {i + 1} (log_time "
                                       f"{times[i]} ns) has non-numeric value {v!r}", path) from None
                raise
    if order is not None:
        values = {f: v[order] for f, v in values.items()}
    dup = np.flatnonzero(np.diff(lt) == 0)
    if dup.size:
        raise LogError(f"topic {topic}: duplicated log_time {int(lt[dup[0]])} ns "
                       f"(message {int(dup[0]) + 2} in time order); time must be strictly increasing",
                       path)
    return lt, values


def read_mcap_raw(path: str, mcap_map: Mapping[str, tuple[str, str]], sha256: str) -> RawLog:
    """Read the mapped topics/fields of an MCAP log (``mcap_map``: canonical → (topic, field))."""
    topics = {t for t, _ in mcap_map.values()}
    notes: list[str] = []
    warnings: list[str] = []
    try:
        fh = open(path, "rb")  # noqa: SIM115
    except OSError as exc:
        raise LogError(f"cannot open: {exc.strerror}", path) from None
    with fh:
        magic = fh.read(8)
        if magic != b"\x89MCAP0\r\n":
            raise LogError("not an MCAP file (bad magic bytes)", path)
        fh.seek(0)
        fast, why = _read_fast(fh, topics)
        stop = None
        if fast is not None:
            got = fast
            notes.extend(why)
        else:
            got, stop = _read_sequential(fh, topics, path)
            notes.append(f"{'; '.join(why)}: read sequentially")
    for topic, enc in got.encoding.items():
        if enc != "json":
            raise LogError(f"topic {topic} has message encoding {enc!r}; only 'json' is supported", path)
    by_topic: dict[str, list[tuple[str, str]]] = {}
    for sig, (topic, fld) in mcap_map.items():
        by_topic.setdefault(topic, []).append((sig, fld))
    decoded: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]] = {}
    for topic, pairs in sorted(by_topic.items()):
        if not got.times[topic]:
            continue
        fields = sorted({f for _, f in pairs})
        decoded[topic] = _decode(topic, fields, got.times[topic], got.datas[topic], path)
    if not decoded:
        raise LogError(f"no message on any mapped topic ({', '.join(sorted(topics))})", path)
    t0 = min(int(lt[0]) for lt, _ in decoded.values())
    sources = []
    for topic, (lt, vals) in decoded.items():
        sigs = {sig: vals[f] for sig, f in by_topic[topic] if f in vals}
        sources.append(RawSource(name=topic, time=(lt - t0) / 1e9, signals=sigs))
    if stop is not None:
        last = max(float(src.time[-1]) for src in sources)
        warnings.append(f"MCAP truncated or damaged ({stop}): read {got.total} messages; "
                        f"the last message read is at t = {last:.6f} s")
    expected = {sig: f"topic {t} field {f}" for sig, (t, f) in mcap_map.items()}
    return RawLog(path=path, sha256=sha256, format="mcap", sources=sources, expected=expected,
                  notes=notes, warnings=warnings, metadata=got.metadata, start_ns=t0)


# ----------------------------------------------------------------------------------------------
# writing


def _schema(title: str, fields: list[str]) -> bytes:
    doc = {"title": title, "type": "object",
           "properties": {f: {"type": ["number", "null"]} for f in fields}}
    return json.dumps(doc, sort_keys=True, separators=(",", ":")).encode()


def _payloads(fields: list[str], decs: list[int], data: np.ndarray) -> list[bytes]:
    """JSON objects ``{"field": value, ...}`` per row of ``data`` (m, k); NaN/inf → null."""
    tmpl = "{" + ",".join(f'"{f}":%.{d}f' for f, d in zip(fields, decs, strict=True)) + "}"
    rows = data.tolist()
    out = [(tmpl % tuple(r)).encode() for r in rows]
    bad = np.flatnonzero(~np.isfinite(data).all(axis=1))
    for i in bad.tolist():
        obj = ",".join(f'"{f}":' + ("null" if not np.isfinite(v) else f"%.{d}f" % v)
                       for f, d, v in zip(fields, decs, rows[i], strict=True))
        out[i] = ("{" + obj + "}").encode()
    return out


def write_mcap(log: Log, tmp_path: str, *, metadata: Mapping[str, Mapping[str, str]] | None,
               vehicle_rate: float | None, compression: str, **writer_options: Any) -> None:
    """Write the canonical MCAP layout to ``tmp_path`` (``writer_options`` go to mcap's Writer)."""
    from mcap.writer import CompressionType, Writer

    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE}.get(compression)
    if comp is None:
        raise ValueError(f"compression must be 'zstd', 'lz4' or 'none', not {compression!r}")
    n = log.n
    if not np.all(np.isfinite(log.time)) or (n > 1 and np.any(np.diff(log.time) <= 0)):
        raise ValueError("time must be finite and strictly increasing to be written")
    stamps = T0_NS + np.round(np.asarray(log.time, dtype=float) * 1e9).astype(np.int64)
    fields = list(WHEEL_SIGNALS)
    tdecs = [decimals(f"{s}_fl") for s in fields]
    traction = [_payloads(fields, tdecs, np.column_stack([getattr(log, s)[:, j] for s in fields]))
                for j in range(len(WHEELS))]
    vnames = [v for v in VEHICLE_SIGNALS if v in log.vehicle]
    vidx = np.arange(n)
    if vnames and vehicle_rate is not None and n > 1:
        step = max(1, int(round(1.0 / (log.dt * vehicle_rate))))
        vidx = vidx[::step]
    vpay = (_payloads(vnames, [decimals(v) for v in vnames],
                      np.column_stack([np.asarray(log.vehicle[v], dtype=float)[vidx] for v in vnames]))
            if vnames else [])
    with open(tmp_path, "wb") as fh:
        w = Writer(fh, compression=comp, **writer_options)
        w.start(profile="", library=LIBRARY)
        sid = w.register_schema(TRACTION_SCHEMA, "jsonschema", _schema(TRACTION_SCHEMA, fields))
        chans = [w.register_channel(f"/traction/{wh}", "json", sid) for wh in WHEELS]
        vch = None
        if vnames:
            vsid = w.register_schema(VEHICLE_SCHEMA, "jsonschema", _schema(VEHICLE_SCHEMA, vnames))
            vch = w.register_channel("/vehicle/state", "json", vsid)
        is_v = np.zeros(n, dtype=bool)
        is_v[vidx] = bool(vnames)
        vpos = np.cumsum(is_v) - 1
        add = w.add_message
        c0, c1, c2, c3 = chans
        p0, p1, p2, p3 = traction
        for k, ts, v, vp in zip(range(n), stamps.tolist(), is_v.tolist(), vpos.tolist(), strict=True):
            add(c0, ts, p0[k], ts)
            add(c1, ts, p1[k], ts)
            add(c2, ts, p2[k], ts)
            add(c3, ts, p3[k], ts)
            if v:
                add(vch, ts, vpay[vp], ts)
        for name in sorted(metadata or {}):
            md = metadata[name]
            w.add_metadata(name, {str(k): str(md[k]) for k in sorted(md)})
        w.finish()


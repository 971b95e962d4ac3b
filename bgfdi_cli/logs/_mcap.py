"""MCAP logs with JSON channels (DESIGN §1.2): reader with fallbacks, and the canonical writer.

Reading takes the fast path first: the summary's chunk indexes, chunks in file order (no
time-ordering merge), records scanned by a compiled kernel (:mod:`._mcap_scan`), the payloads of
one channel in a chunk decoded by a single ``json.loads`` of their JSON array, messages sorted
afterwards with numpy. This replaces ``mcap.reader.iter_messages(log_time_order=False)``, whose
per-record Python parsing cost ~3x more on a 100 s, 1 kHz log. When the summary is missing,
cannot be read, or disagrees with what the chunks hold, the file is read sequentially (mcap's
``StreamReader``); a damaged chunk is skipped with a warning; a file cut short (a logger that
died) yields what was readable, with a warning naming the last good time. ``time`` is
``log_time`` relative to the first message of the mapped topics.

ROS 2 channels (``cdr`` messages, ``ros2msg`` schemas) are decoded per batch too: payloads are
grouped by length, those whose structural bytes equal a traced template's (kept per channel and
length across chunks) have their mapped values read from the chunk buffer by compiled passes
(:mod:`._cdr`), and the rest are decoded message by message; the table is the one the
per-message decoder gives, bit for bit (1,000 s at 1 kHz of JointState + Float64MultiArray +
50 Hz Odometry: ~64 s → ~1.3 s).

Writing: ``/traction/<w>`` at the log's rate and ``/vehicle/state`` (optionally decimated), JSON
with jsonschema schemas, values with the CSV's fixed decimals, ``log_time = publish_time =
T0_NS + round(time·1e9)``, a fixed library string: the bytes depend only on the inputs.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping
from operator import itemgetter
from typing import Any, BinaryIO

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.config import VEHICLE_SIGNALS, WHEEL_SIGNALS
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._assemble import RawLog, RawSource
from bgfdi_cli.logs._cdr import (
    CdrError,
    Template,
    compile_path,
    extract,
    get_path,
    make_decoder,
    make_template,
    make_tracer,
    matching,
)
from bgfdi_cli.logs._formats import decimals, signal_columns
from bgfdi_cli.logs._mcap_scan import (
    MESSAGE_HEADER,
    OP_CHANNEL,
    OP_MESSAGE,
    OP_SCHEMA,
    join_payloads,
    message_headers,
    scan_records,
)
from bgfdi_cli.logs._types import Log

#: log_time [ns since epoch] written for ``time == 0`` (2026-01-01T00:00:00Z): fixed, so that
#: output is deterministic.
T0_NS = 1_767_225_600_000_000_000
#: Header ``library`` string written (no version, so that bytes do not change between releases).
LIBRARY = "bgfdi"
TRACTION_SCHEMA = "bgfdi.TractionSample"
VEHICLE_SCHEMA = "bgfdi.VehicleState"

#: Exceptions that mean "the bytes are not a well-formed MCAP" (mcap, zstd, lz4, struct raise
#: several kinds; a damaged file may raise almost anything while being parsed).
_BROKEN = (Exception,)
_MAGIC = b"\x89MCAP0\r\n"
#: CDR batches (and groups of equal-length payloads) smaller than this are decoded message by
#: message; larger ones take the traced fast path (:meth:`_Topics._cdr_fast`).
CDR_BATCH_MIN = 16
#: structures kept per (channel, payload length), and new ones traced per group of a batch
_CDR_TEMPLATES = 4
_CDR_KEYS = 32  # (channel, payload length) keys kept in the template cache, least recently used out


class _Topics:
    """Accumulates decoded messages of the mapped topics, batch by batch (bounded memory)."""

    def __init__(self, fields: Mapping[str, list[str]], path: str) -> None:
        self.fields = fields  # topic → JSON fields to extract, sorted
        self.path = path
        self.times: dict[str, list[np.ndarray]] = {t: [] for t in fields}
        self.values: dict[str, list[np.ndarray]] = {t: [] for t in fields}
        self.seen: dict[str, set[str]] = {t: set() for t in fields}
        self.channels: dict[int, tuple[str, str]] = {}  # channel id → (topic, message encoding)
        self.schemas: dict[int, tuple[str, str, bytes]] = {}  # schema id → (name, encoding, data)
        self._channel_schema: dict[int, int] = {}
        self._decoders: dict[int, Any] = {}  # channel id → CDR decoder
        self._tracers: dict[int, Any] = {}  # channel id → CDR tracer (:func:`make_tracer`)
        self._templates: dict[tuple[int, int], list[Template]] = {}  # (channel, length) → structures
        self._paths = {t: [compile_path(f) for f in fs] for t, fs in fields.items()}
        self.total = 0  # messages of every topic
        self.metadata: dict[str, str] = {}
        self.damaged: list[tuple[int, int, str]] = []  # skipped chunks: (start_ns, end_ns, why)
        # top-level messages (unchunked files): channel id → (log times, payloads)
        self._pending: dict[int, tuple[list[int], list[bytes]]] = {}

    def add_schema(self, sid: int, name: str, encoding: str, data: bytes) -> None:
        self.schemas[sid] = (name, encoding, data)

    def add_channel(self, cid: int, topic: str, encoding: str, schema_id: int = 0) -> None:
        self.channels[cid] = (topic, encoding)
        self._channel_schema[cid] = schema_id
        if topic in self.fields and encoding not in ("json", "cdr"):
            raise LogError(f"topic {topic} has message encoding {encoding!r}; only 'json' and "
                           f"'cdr' (ROS 2) are supported", self.path)

    def _cdr_decoder(self, cid: int) -> Any:
        dec = self._decoders.get(cid)
        if dec is None:
            topic = self.channels[cid][0]
            name, enc, data = self.schemas.get(self._channel_schema[cid], ("", "", b""))
            if enc != "ros2msg":
                raise LogError(f"topic {topic}: CDR messages need a 'ros2msg' schema, found "
                               f"{enc or 'none'!r}", self.path)
            try:
                text = data.decode("utf-8")
                dec = make_decoder(name, text)
            except (CdrError, UnicodeDecodeError) as exc:
                raise LogError(f"topic {topic}: schema {name}: {exc}", self.path) from None
            self._decoders[cid] = dec
            self._tracers[cid] = make_tracer(name, text)
        return dec

    def _decode_cdr(self, cid: int, lt: np.ndarray, data: bytes, starts: np.ndarray,
                    ends: np.ndarray) -> None:
        """Decode one batch of a CDR channel (payload i = ``data[starts[i]:ends[i]]``).

        The result is the table that decoding every payload and :meth:`_extract` would give:
        payloads that share a traced structure (:meth:`_cdr_fast`) are read with numpy, the
        rest are decoded one by one and go through :meth:`_table`, with its errors. Fast-path
        payloads cannot fail to decode, so the first failing payload in batch order is the one
        reported, as when every payload is decoded.
        """
        dec = self._cdr_decoder(cid)
        topic = self.channels[cid][0]
        m = lt.shape[0]
        fast = self._cdr_fast(cid, topic, data, starts, ends) if m >= CDR_BATCH_MIN else None
        if fast is None:
            rest = list(range(m))
        else:
            table, done, seen = fast
            rest = np.flatnonzero(~done).tolist()
        objs = []
        sl, el = (starts.tolist(), ends.tolist()) if rest else ([], [])
        for i in rest:  # per message: CDR has no batch form
            try:
                objs.append(dec(data[sl[i]:el[i]]))
            except CdrError as exc:
                raise LogError(f"topic {topic}: message at log_time {int(lt[i])} ns: {exc}",
                               self.path) from None
        if fast is None:
            self._extract(topic, lt, objs)
            return
        if objs:
            sub = np.array(rest, dtype=np.int64)
            table[sub] = self._table(topic, lt[sub], objs)
        self.seen[topic].update(seen)
        self.times[topic].append(lt)
        self.values[topic].append(table)

    def _cdr_fast(self, cid: int, topic: str, data: bytes, starts: np.ndarray,
                  ends: np.ndarray) -> tuple[np.ndarray, np.ndarray, set[str]] | None:
        """The batch's field table for the payloads whose structure is traced.

        Payloads are grouped by length; in a group, each payload whose structural bytes (CDR
        header, counts, strings) equal a template's (:func:`._cdr.matching`) takes its mapped
        values from the template's leaf offsets (:func:`._cdr.extract`), read in place in
        ``data``. Returns the (m, k) table (NaN elsewhere), which rows it holds, and the fields
        it saw; None when a field resolves to something that is not a number (the per-message
        path then decides).
        """
        m = starts.shape[0]
        table = np.full((m, len(self.fields[topic])), np.nan)
        done = np.zeros(m, dtype=bool)
        seen: set[str] = set()
        buf = np.frombuffer(data, dtype=np.uint8)
        lengths = ends - starts
        if lengths.min() == lengths.max():
            groups: list[tuple[int, np.ndarray | None]] = [(int(lengths[0]), None)]
        else:
            uniq, inv, counts = np.unique(lengths, return_inverse=True, return_counts=True)
            groups = [(int(n), np.flatnonzero(inv == u)) for u, n in enumerate(uniq.tolist())
                      if counts[u] >= CDR_BATCH_MIN]
        for length, idx in groups:
            if length < 4:
                continue  # no CDR header: the per-message path says so
            left = self._cdr_group(cid, topic, buf, starts if idx is None else starts[idx], length,
                                   table, idx, seen)
            if left is None:
                return None
            if idx is None:
                done[~left] = True
            else:
                done[idx[~left]] = True
        return table, done, seen

    def _cdr_group(self, cid: int, topic: str, buf: np.ndarray, starts: np.ndarray, length: int,
                   table: np.ndarray, idx: np.ndarray | None, seen: set[str]) -> np.ndarray | None:
        """Fill ``table`` for the payloads of one length (at ``starts``; batch rows ``idx``, None = all).

        Returns which payloads are left over (bool), or None when a field is not a number.
        """
        fields = self.fields[topic]
        paths = self._paths[topic]
        left = np.ones(starts.shape[0], dtype=bool)
        cached = self._templates.get((cid, length), [])
        used: list[Template] = []

        def apply(tpl: Template) -> None:
            cand = None if left.all() else np.flatnonzero(left)
            ok = matching(buf, starts if cand is None else starts[cand], tpl)
            if cand is None and ok.all():
                at, sel = (slice(None) if idx is None else idx), starts
            else:
                ok = np.flatnonzero(ok) if cand is None else cand[ok]
                if ok.size == 0:
                    return
                at, sel = (ok if idx is None else idx[ok]), starts[ok]
            used.append(tpl)
            for j, col in enumerate(extract(buf, sel, tpl)):
                if col is not None:
                    table[at, j] = col
                    seen.add(fields[j])
            left[ok] = False

        for tpl in cached:  # the structures of earlier batches first
            if not left.any():
                break
            apply(tpl)
        traced = 0
        while left.any() and traced < _CDR_TEMPLATES:  # then new ones, from what is left
            traced += 1
            s = int(starts[int(np.argmax(left))])
            try:
                tpl = make_template(self._tracers[cid], buf[s:s + length].tobytes(), fields, paths)
            except CdrError:
                break  # a payload that does not decode: the per-message path reports it
            if tpl is None:
                return None
            apply(tpl)  # matches at least the payload it was traced from
        kept = used + [t for t in cached if t not in used]
        # least recently used first out: a topic whose payload length keeps changing (a text
        # field) must not grow the cache with the log (DESIGN §8); a dropped structure is only
        # traced again, with the same result
        self._templates.pop((cid, length), None)
        self._templates[(cid, length)] = kept[:_CDR_TEMPLATES]
        while len(self._templates) > _CDR_KEYS:
            del self._templates[next(iter(self._templates))]
        return left

    def add_chunk(self, data: bytes) -> None:
        """All records of a decompressed chunk."""
        from mcap.data_stream import ReadDataStream
        from mcap.records import Channel, Schema

        buf, ops, starts, ends, stop = scan_records(data)
        if stop != len(data):
            raise ValueError(f"chunk records overrun the chunk at byte {stop}")
        for i in np.flatnonzero((ops == OP_CHANNEL) | (ops == OP_SCHEMA)).tolist():
            stream = ReadDataStream(io.BytesIO(data[starts[i]:ends[i]]))
            if ops[i] == OP_SCHEMA:
                sc = Schema.read(stream)
                self.add_schema(sc.id, sc.name, sc.encoding, sc.data)
            else:
                ch = Channel.read(stream)
                self.add_channel(ch.id, ch.topic, ch.message_encoding, ch.schema_id)
        msg = ops == OP_MESSAGE
        ms, me = starts[msg], ends[msg]
        if ms.size == 0:
            return
        self.total += int(ms.size)
        cid, lt = message_headers(buf, ms)
        ids = np.unique(cid).tolist()
        for c in ids:
            if c not in self.channels:
                raise LogError(f"message on channel {c}, which no channel record defines", self.path)
            topic = self.channels[c][0]
            if topic not in self.fields:
                continue
            sel = np.flatnonzero(cid == c) if len(ids) > 1 else slice(None)
            if self.channels[c][1] == "cdr":
                self._decode_cdr(c, lt[sel], data, ms[sel] + MESSAGE_HEADER, me[sel])
            else:
                self._decode(topic, lt[sel], join_payloads(buf, ms[sel], me[sel]))

    def add_message(self, cid: int, log_time: int, data: bytes) -> None:
        """One top-level message record (files written without chunks)."""
        self.total += 1
        if cid not in self.channels:
            raise LogError(f"message on channel {cid}, which no channel record defines", self.path)
        if self.channels[cid][0] in self.fields:
            times, datas = self._pending.setdefault(cid, ([], []))
            times.append(log_time)
            datas.append(data)
            if len(times) >= 100_000:
                self.flush()

    def flush(self) -> None:
        for cid, (times, datas) in self._pending.items():
            if times and self.channels[cid][1] == "cdr":
                sizes = np.fromiter(map(len, datas), dtype=np.int64, count=len(datas))
                ends = np.cumsum(sizes)
                self._decode_cdr(cid, np.array(times, dtype=np.int64), b"".join(datas),
                                 ends - sizes, ends)
            elif times:
                self._decode(self.channels[cid][0], np.array(times, dtype=np.int64),
                             b"[" + b",".join(datas) + b"]")
        self._pending = {}

    def _decode(self, topic: str, lt: np.ndarray, text: bytes) -> None:
        """Decode one batch: ``text`` is a JSON array of the batch's message payloads."""
        try:
            objs = json.loads(text)  # one call for the whole batch: the hot path
        except (ValueError, UnicodeDecodeError):
            objs = None
        if not isinstance(objs, list) or len(objs) != lt.shape[0]:
            self._bad_json(topic, lt, text)
        self._extract(topic, lt, objs)

    def _extract(self, topic: str, lt: np.ndarray, objs: list[Any]) -> None:
        """Field values of decoded messages → one (m, k) float table for the batch, appended."""
        self.times[topic].append(lt)
        self.values[topic].append(self._table(topic, lt, objs))

    def _table(self, topic: str, lt: np.ndarray, objs: list[Any]) -> np.ndarray:
        """The (m, k) float table of the decoded messages ``objs`` (log times ``lt``), NaN where a
        field is absent; fields with a value are marked seen. A non-numeric value is a LogError."""
        fields = self.fields[topic]
        paths = self._paths[topic]
        try:
            if any(p is not None for p in paths):
                raise KeyError  # nested paths: the general form below
            table = np.array(list(map(itemgetter(*fields), objs)), dtype=float)
            table = table.reshape(len(objs), len(fields))
            self.seen[topic].update(fields)
        except (KeyError, TypeError, ValueError):
            table = np.full((len(objs), len(fields)), np.nan)
            for j, (f, path) in enumerate(zip(fields, paths, strict=True)):
                col = ([o.get(f) if isinstance(o, dict) else None for o in objs] if path is None
                       else [get_path(o, path) for o in objs])
                if all(v is None for v in col):
                    continue
                self.seen[topic].add(f)
                try:
                    table[:, j] = np.array(col, dtype=float)
                except (TypeError, ValueError):
                    i = next(i for i, v in enumerate(col)
                             if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)))
                    raise LogError(f"topic {topic}, field {f}: message at log_time {int(lt[i])} ns "
                                   f"has non-numeric value {col[i]!r}", self.path) from None
        return table

    def _bad_json(self, topic: str, lt: np.ndarray, text: bytes) -> None:
        # locate the culprit: decode the payloads one by one (error path only)
        dec = json.JSONDecoder()
        body = text[1:-1].decode("utf-8", errors="replace")
        pos, i = 0, 0
        while pos < len(body):
            try:
                _, end = dec.raw_decode(body, pos)
            except ValueError:
                break
            pos, i = end + 1, i + 1
        at = f" (log_time {int(lt[min(i, lt.shape[0] - 1)])} ns)" if lt.shape[0] else ""
        raise LogError(f"topic {topic}: a message{at} is not a valid JSON value", self.path)

    def result(self) -> dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]:
        """Per topic with messages: sorted int64 log times (m,), field → float array (m,)."""
        self.flush()
        out = {}
        for topic, fields in sorted(self.fields.items()):
            if not self.times[topic]:
                continue
            lt = np.concatenate(self.times[topic])
            table = np.concatenate(self.values[topic])
            if lt.size > 1 and np.any(np.diff(lt) < 0):  # file order → time order, with numpy
                order = np.argsort(lt, kind="stable")
                lt, table = lt[order], table[order]
            dup = np.flatnonzero(np.diff(lt) == 0)
            if dup.size:
                raise LogError(f"topic {topic}: duplicated log_time {int(lt[dup[0]])} ns (message "
                               f"{int(dup[0]) + 2} in time order); time must be strictly increasing",
                               self.path)
            out[topic] = (lt, {f: table[:, j] for j, f in enumerate(fields) if f in self.seen[topic]})
        return out


def _decompress(chunk: Any) -> bytes:
    if chunk.compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    if chunk.compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(chunk.data)
    if chunk.compression == "":
        return chunk.data
    raise ValueError(f"unsupported chunk compression {chunk.compression!r}")


def _add_metadata(out: dict[str, str], name: str, data: Mapping[str, str]) -> None:
    for k in sorted(data):
        out[f"{name}.{k}"] = str(data[k])


def _read_fast(fh: BinaryIO, acc: _Topics) -> None:
    """Indexed read (summary → chunk indexes → chunks in file order) into ``acc``.

    Raises :class:`_NoIndex` (saying why) when the summary cannot be used, :class:`LogError` for
    content errors, and anything else on damaged bytes; the caller then reads sequentially.
    """
    from mcap.data_stream import ReadDataStream
    from mcap.reader import SeekingReader
    from mcap.records import Chunk, Metadata
    from mcap.stream_reader import StreamReader

    fh.seek(0)
    reader = SeekingReader(fh)
    summary = reader.get_summary()
    if summary is None or not summary.chunk_indexes:
        raise _NoIndex("no summary or chunk index")
    for sc in summary.schemas.values():
        acc.add_schema(sc.id, sc.name, sc.encoding, sc.data)
    for ch in summary.channels.values():
        acc.add_channel(ch.id, ch.topic, ch.message_encoding, ch.schema_id)
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        fh.seek(ci.chunk_start_offset)
        head = fh.read(9)
        if len(head) != 9 or head[0] != 0x06:
            raise _NoIndex(f"chunk index points at byte {ci.chunk_start_offset}, which is no chunk")
        acc.add_chunk(_decompress(Chunk.read(ReadDataStream(fh))))
    stats = summary.statistics
    if stats is not None and stats.message_count != acc.total:
        raise _NoIndex(f"summary inconsistent (statistics count {stats.message_count} messages, "
                       f"the chunks hold {acc.total})")
    n_idx = len(summary.metadata_indexes)
    if (stats.metadata_count == n_idx) if stats is not None else n_idx > 0:
        for rec in reader.iter_metadata():
            _add_metadata(acc.metadata, rec.name, rec.metadata)
    else:  # metadata not indexed: a cheap pass that skips over chunks
        fh.seek(0)
        for rec in StreamReader(fh, emit_chunks=True).records:
            if isinstance(rec, Metadata):
                _add_metadata(acc.metadata, rec.name, rec.metadata)


class _NoIndex(Exception):
    """The indexed read cannot be used; the message says why."""


def _read_sequential(fh: BinaryIO, acc: _Topics, path: str) -> str | None:
    """Record-by-record read. Returns None when the file ends properly, else why it stops."""
    from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    fh.seek(0)
    try:
        for rec in StreamReader(fh, skip_magic=False, emit_chunks=True).records:
            if isinstance(rec, Chunk):
                try:
                    acc.add_chunk(_decompress(rec))
                except LogError:
                    raise
                except _BROKEN as exc:  # one damaged chunk: skip it, keep reading
                    acc.damaged.append((rec.message_start_time, rec.message_end_time,
                                        f"{type(exc).__name__}: {exc}".rstrip(": ")))
            elif isinstance(rec, Message):
                acc.add_message(rec.channel_id, rec.log_time, rec.data)
            elif isinstance(rec, Channel):
                acc.add_channel(rec.id, rec.topic, rec.message_encoding, rec.schema_id)
            elif isinstance(rec, Schema):
                acc.add_schema(rec.id, rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Metadata):
                _add_metadata(acc.metadata, rec.name, rec.metadata)
            elif isinstance(rec, Footer):
                return None
    except LogError:
        raise
    except _BROKEN as exc:
        reason = f"{type(exc).__name__}: {exc}".rstrip(": ")
        if acc.total == 0:
            raise LogError(f"unreadable MCAP: no message could be read ({reason})", path) from None
        return reason
    return "no footer"


def read_mcap_raw(path: str, mcap_map: Mapping[str, tuple[str, str]], sha256: str) -> RawLog:
    """Read the mapped topics/fields of an MCAP log (``mcap_map``: canonical → (topic, field))."""
    by_topic: dict[str, list[tuple[str, str]]] = {}
    for sig, (topic, fld) in mcap_map.items():
        by_topic.setdefault(topic, []).append((sig, fld))
    fields = {t: sorted({f for _, f in pairs}) for t, pairs in by_topic.items()}
    notes: list[str] = []
    warnings: list[str] = []
    try:
        fh = open(path, "rb")  # noqa: SIM115
    except OSError as exc:
        raise LogError(f"cannot open: {exc.strerror}", path) from None
    stop = None
    with fh:
        if fh.read(8) != _MAGIC:
            raise LogError("not an MCAP file (bad magic bytes)", path)
        acc = _Topics(fields, path)
        try:
            _read_fast(fh, acc)
        except LogError:
            raise
        except _BROKEN as exc:
            why = str(exc) if isinstance(exc, _NoIndex) else f"indexed read failed ({type(exc).__name__})"
            acc = _Topics(fields, path)
            stop = _read_sequential(fh, acc, path)
            notes.append(f"{why}: read sequentially")
        decoded = acc.result()
    if not decoded:
        raise LogError(f"no message on any mapped topic ({', '.join(sorted(fields))})", path)
    t0 = min(int(lt[0]) for lt, _ in decoded.values())
    sources = []
    for topic, (lt, vals) in decoded.items():
        sigs = {sig: vals[f] for sig, f in by_topic[topic] if f in vals}
        sources.append(RawSource(name=topic, time=(lt - t0) / 1e9, signals=sigs))
    if stop is not None:
        last = max(float(src.time[-1]) for src in sources)
        warnings.append(f"MCAP truncated or damaged ({stop}): read {acc.total} messages; "
                        f"the last message read is at t = {last:.6f} s")
    for a, b, why in acc.damaged:
        warnings.append(f"damaged chunk skipped ({why}): messages from t = {(a - t0) / 1e9:.6f} s "
                        f"to {(b - t0) / 1e9:.6f} s lost")
    expected = {sig: f"topic {t} field {f}" for sig, (t, f) in mcap_map.items()}
    return RawLog(path=path, sha256=sha256, format="mcap", sources=sources, expected=expected,
                  notes=notes, warnings=warnings, metadata=acc.metadata, start_ns=t0)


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
    cols = signal_columns(log)
    traction = [_payloads(fields, tdecs, np.column_stack([cols[f"{s}_{w}"] for s in fields]))
                for w in WHEELS]
    vnames = [v for v in VEHICLE_SIGNALS if v in log.vehicle]
    vidx = np.arange(n)
    if vnames and vehicle_rate is not None and n > 1:
        step = max(1, int(round(1.0 / (log.dt * vehicle_rate))))
        vidx = vidx[::step]
    vpay = (_payloads(vnames, [decimals(v) for v in vnames],
                      np.column_stack([cols[v][vidx] for v in vnames]))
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


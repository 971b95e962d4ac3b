"""Rewrite an MCAP log with changed values: same topics, schemas, channels, message order and times.

Two passes over the data section (records parsed with :mod:`struct`, chunks decompressed with
zstd/lz4). The first decodes the mapped fields of the mapped topics (JSON message encoding, one
``json.loads`` per topic); the second writes every record in order — schemas, channels, messages,
attachments, metadata — re-encoding only the messages whose mapped fields change (compact JSON,
other fields and their order kept; a missing value is ``null``), and adds a ``bgfdi.scenario``
metadata record. Unchanged messages keep their exact bytes (and sequence numbers, log and publish
times). The output is a standard MCAP with the input's chunk compression (zstd, lz4 or none) in
chunks of about 1 MiB, message indexes when the input has them, and a summary (schemas, channels,
statistics, chunk/attachment/metadata indexes, summary offsets). Bytes depend only on the inputs.
"""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Callable, Iterator, Mapping
from operator import itemgetter
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from bgfdi_cli.errors import LogError

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX = 0x07, 0x08, 0x09, 0x0A
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F
CHUNK_SIZE = 1 << 20

_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")


# ----------------------------------------------------------------------------------------------
# reading


class _Cursor:
    __slots__ = ("b", "p")

    def __init__(self, b: memoryview, p: int = 0) -> None:
        self.b, self.p = b, p

    def u16(self) -> int:
        v = _U16.unpack_from(self.b, self.p)[0]
        self.p += 2
        return v

    def u32(self) -> int:
        v = _U32.unpack_from(self.b, self.p)[0]
        self.p += 4
        return v

    def u64(self) -> int:
        v = _U64.unpack_from(self.b, self.p)[0]
        self.p += 8
        return v

    def raw(self, n: int) -> bytes:
        v = bytes(self.b[self.p:self.p + n])
        if len(v) != n:
            raise ValueError("record field overruns its record")
        self.p += n
        return v

    def str(self) -> str:
        return self.raw(self.u32()).decode("utf-8")

    def strmap(self) -> dict[str, str]:
        end = self.u32() + self.p
        out = {}
        while self.p < end:
            k = self.str()
            out[k] = self.str()
        return out


def _decompress(kind: str, data: bytes, size: int) -> bytes:
    if kind == "":
        return data
    if kind == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if kind == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise ValueError(f"unsupported chunk compression {kind!r}")


def _compress(kind: str, data: bytes) -> bytes:
    if kind == "":
        return data
    if kind == "zstd":
        import zstandard

        return zstandard.ZstdCompressor(level=3).compress(data)
    if kind == "lz4":
        import lz4.frame

        return lz4.frame.compress(data)
    raise ValueError(f"unsupported chunk compression {kind!r}")


def _layout(data: bytes) -> tuple[str, str, bool]:
    """The input's header profile, first chunk compression, and whether it has message indexes."""
    top = memoryview(data)
    profile, compression, indexed = "", "zstd", False
    seen_chunk = False
    for op, s, _e in _records(top, 8, len(data)):
        if op == OP_HEADER:
            profile = _Cursor(top, s).str()
        elif op == OP_CHUNK and not seen_chunk:
            c = _Cursor(top, s)
            c.p += 28
            compression = c.str()
            seen_chunk = True
        elif op == OP_MESSAGE_INDEX:
            indexed = True
        elif op in (OP_DATA_END, OP_FOOTER):
            break
        if seen_chunk and indexed:
            break
    if not seen_chunk:  # unchunked input: write indexed zstd chunks
        indexed = True
    return profile, compression, indexed


def _records(buf: memoryview, start: int, stop: int) -> Iterator[tuple[int, int, int]]:
    """(opcode, body start, body end) of the records in buf[start:stop]."""
    p = start
    unpack = _REC.unpack_from
    while p + 9 <= stop:
        op, n = unpack(buf, p)
        s = p + 9
        e = s + n
        if e > stop:
            raise ValueError(f"record at byte {p} overruns the data")
        yield op, s, e
        p = e


def _data_records(data: bytes) -> Iterator[tuple[int, memoryview, int, int]]:
    """Every data-section record in file order, chunks expanded: (opcode, buffer, start, end)."""
    if data[:8] != MAGIC:
        raise ValueError("not an MCAP file (bad magic bytes)")
    top = memoryview(data)
    for op, s, e in _records(top, 8, len(data)):
        if op in (OP_DATA_END, OP_FOOTER):
            return
        if op == OP_CHUNK:
            c = _Cursor(top, s)
            c.u64()
            c.u64()
            usize = c.u64()
            c.u32()
            kind = c.str()
            n = c.u64()
            inner = _decompress(kind, bytes(top[c.p:c.p + n]), usize)
            mv = memoryview(inner)
            for op2, s2, e2 in _records(mv, 0, len(inner)):
                yield op2, mv, s2, e2
        else:
            yield op, top, s, e


# ----------------------------------------------------------------------------------------------
# writing


def _str(s: str) -> bytes:
    b = s.encode("utf-8")
    return _U32.pack(len(b)) + b


def _strmap(m: Mapping[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(m[k]) for k in sorted(m))
    return _U32.pack(len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return _REC.pack(op, len(body)) + body


class _Writer:
    """A minimal indexed MCAP writer (zstd chunks, message indexes, full summary)."""

    def __init__(self, fh: BinaryIO, profile: str, library: str, *, compression: str = "zstd",
                 message_indexes: bool = True) -> None:
        self.fh = fh
        self.compression = compression
        self.message_indexes = message_indexes
        self.pos = 0
        self.schemas: dict[int, bytes] = {}  # id → Schema record
        self.channels: dict[int, bytes] = {}  # id → Channel record
        self.chunk = bytearray()
        self.chunk_index: dict[int, list[tuple[int, int]]] = {}
        self.chunk_t: list[int] = []
        self.chunk_indexes: list[bytes] = []
        self.attachment_indexes: list[bytes] = []
        self.metadata_indexes: list[bytes] = []
        self.counts: dict[int, int] = {}
        self.t_min: int | None = None
        self.t_max: int | None = None
        self.n_messages = 0
        self._write(MAGIC)
        self._write(_record(OP_HEADER, _str(profile) + _str(library)))

    def _write(self, b: bytes) -> None:
        self.fh.write(b)
        self.pos += len(b)

    def schema(self, sid: int, body: bytes) -> None:
        if sid not in self.schemas:
            rec = _record(OP_SCHEMA, body)
            self.schemas[sid] = rec
            self.chunk += rec

    def channel(self, cid: int, body: bytes) -> None:
        if cid not in self.channels:
            rec = _record(OP_CHANNEL, body)
            self.channels[cid] = rec
            self.chunk += rec

    def message(self, cid: int, seq: int, log_time: int, pub_time: int, data: bytes) -> None:
        self.chunk_index.setdefault(cid, []).append((log_time, len(self.chunk)))
        self.chunk += _REC.pack(OP_MESSAGE, 22 + len(data)) + _MSG.pack(cid, seq, log_time, pub_time) + data
        self.chunk_t.append(log_time)
        self.counts[cid] = self.counts.get(cid, 0) + 1
        self.n_messages += 1
        if len(self.chunk) >= CHUNK_SIZE:
            self.flush()

    def flush(self) -> None:
        if not self.chunk:
            return
        raw = bytes(self.chunk)
        comp = _compress(self.compression, raw)
        t0 = min(self.chunk_t) if self.chunk_t else 0
        t1 = max(self.chunk_t) if self.chunk_t else 0
        if self.chunk_t:
            self.t_min = t0 if self.t_min is None else min(self.t_min, t0)
            self.t_max = t1 if self.t_max is None else max(self.t_max, t1)
        body = (_U64.pack(t0) + _U64.pack(t1) + _U64.pack(len(raw)) + _U32.pack(zlib.crc32(raw))
                + _str(self.compression) + _U64.pack(len(comp)) + comp)
        start = self.pos
        self._write(_record(OP_CHUNK, body))
        chunk_len = self.pos - start
        idx_start = self.pos
        offsets = {}
        for cid in sorted(self.chunk_index) if self.message_indexes else ():
            entries = b"".join(_U64.pack(t) + _U64.pack(o) for t, o in self.chunk_index[cid])
            offsets[cid] = self.pos
            self._write(_record(OP_MESSAGE_INDEX, _U16.pack(cid) + _U32.pack(len(entries)) + entries))
        offs = b"".join(_U16.pack(c) + _U64.pack(o) for c, o in offsets.items())
        self.chunk_indexes.append(_record(OP_CHUNK_INDEX, _U64.pack(t0) + _U64.pack(t1) + _U64.pack(start)
                                          + _U64.pack(chunk_len) + _U32.pack(len(offs)) + offs
                                          + _U64.pack(self.pos - idx_start) + _str(self.compression)
                                          + _U64.pack(len(comp)) + _U64.pack(len(raw))))
        self.chunk = bytearray()
        self.chunk_index = {}
        self.chunk_t = []

    def attachment(self, body: bytes) -> None:
        self.flush()
        c = _Cursor(memoryview(body))
        log_time, create_time = c.u64(), c.u64()
        name, media = c.str(), c.str()
        size = c.u64()
        start = self.pos
        self._write(_record(OP_ATTACHMENT, body))
        self.attachment_indexes.append(_record(
            OP_ATTACHMENT_INDEX, _U64.pack(start) + _U64.pack(self.pos - start) + _U64.pack(log_time)
            + _U64.pack(create_time) + _U64.pack(size) + _str(name) + _str(media)))

    def metadata(self, name: str, md: Mapping[str, str]) -> None:
        self.flush()
        start = self.pos
        self._write(_record(OP_METADATA, _str(name) + _strmap(md)))
        self.metadata_indexes.append(_record(OP_METADATA_INDEX, _U64.pack(start) + _U64.pack(self.pos - start)
                                             + _str(name)))

    def finish(self) -> None:
        self.flush()
        self._write(_record(OP_DATA_END, _U32.pack(0)))
        summary_start = self.pos
        groups: list[tuple[int, int, int]] = []

        def group(op: int, recs: list[bytes]) -> None:
            if recs:
                s = self.pos
                for r in recs:
                    self._write(r)
                groups.append((op, s, self.pos - s))

        group(OP_SCHEMA, [self.schemas[k] for k in sorted(self.schemas)])
        group(OP_CHANNEL, [self.channels[k] for k in sorted(self.channels)])
        counts = b"".join(_U16.pack(c) + _U64.pack(self.counts[c]) for c in sorted(self.counts))
        stats = (_U64.pack(self.n_messages) + _U16.pack(len(self.schemas)) + _U32.pack(len(self.channels))
                 + _U32.pack(len(self.attachment_indexes)) + _U32.pack(len(self.metadata_indexes))
                 + _U32.pack(len(self.chunk_indexes)) + _U64.pack(self.t_min or 0) + _U64.pack(self.t_max or 0)
                 + _U32.pack(len(counts)) + counts)
        group(OP_STATISTICS, [_record(OP_STATISTICS, stats)])
        group(OP_CHUNK_INDEX, self.chunk_indexes)
        group(OP_ATTACHMENT_INDEX, self.attachment_indexes)
        group(OP_METADATA_INDEX, self.metadata_indexes)
        offset_start = self.pos
        for op, s, n in groups:
            self._write(_record(OP_SUMMARY_OFFSET, bytes([op]) + _U64.pack(s) + _U64.pack(n)))
        self._write(_record(OP_FOOTER, _U64.pack(summary_start) + _U64.pack(offset_start) + _U32.pack(0)))
        self._write(MAGIC)


# ----------------------------------------------------------------------------------------------
# the rewrite


def rewrite_mcap(src: str, dst: str, mcap_map: Mapping[str, tuple[str, str]], start_ns: int | None,
                 transform: Callable[[str, np.ndarray, np.ndarray], np.ndarray],
                 metadata: Mapping[str, Mapping[str, str]], library: str) -> int:
    """Copy MCAP ``src`` to ``dst`` (a temporary path) with mapped fields transformed.

    Parameters
    ----------
    mcap_map : canonical signal → (topic, field) (``cfg.signals.mcap``)
    start_ns : log_time [ns] of the log's ``time == 0`` (None: the first mapped message)
    transform : ``(canonical_name, t (m,) [s], values (m,)) -> new values (m,)``, called once per
        mapped signal with that topic's messages in file order
    metadata : further metadata records to add, name → {key: value}
    library : the header's ``library`` string

    Returns the number of re-encoded messages.
    """
    try:
        data = Path(src).read_bytes()
    except OSError as exc:
        raise LogError(f"cannot open: {exc.strerror}", src) from None
    try:
        return _rewrite(data, src, dst, mcap_map, start_ns, transform, metadata, library)
    except (ValueError, struct.error, UnicodeDecodeError, RuntimeError) as exc:
        if isinstance(exc, LogError):
            raise
        raise LogError(f"cannot rewrite this MCAP ({exc}); is it damaged or truncated?", src) from None
    except Exception as exc:  # zstd/lz4 errors on a damaged chunk
        if isinstance(exc, LogError):
            raise
        raise LogError(f"cannot rewrite this MCAP ({type(exc).__name__}: {exc}); is it damaged?", src) from None


def _rewrite(data: bytes, src: str, dst: str, mcap_map: Mapping[str, tuple[str, str]], start_ns: int | None,
             transform: Callable[[str, np.ndarray, np.ndarray], np.ndarray],
             metadata: Mapping[str, Mapping[str, str]], library: str) -> int:
    by_topic: dict[str, list[tuple[str, str]]] = {}
    for sig, (topic, fld) in mcap_map.items():
        by_topic.setdefault(topic, []).append((sig, fld))
    # pass 1: the mapped fields of the mapped topics
    chan_topic: dict[int, str] = {}
    times: dict[str, list[int]] = {t: [] for t in by_topic}
    payloads: dict[str, list[bytes]] = {t: [] for t in by_topic}
    unpack_msg = _MSG.unpack_from
    for op, buf, s, e in _data_records(data):
        if op == OP_CHANNEL:
            c = _Cursor(buf, s)
            cid = c.u16()
            c.u16()
            topic, enc = c.str(), c.str()
            chan_topic[cid] = topic
            if topic in by_topic and enc != "json":
                raise LogError(f"topic {topic} has message encoding {enc!r}; inject rewrites only "
                               "'json' topics", src)
        elif op == OP_MESSAGE:
            cid, _, lt, _ = unpack_msg(buf, s)
            topic = chan_topic.get(cid)
            if topic in by_topic:
                times[topic].append(lt)
                payloads[topic].append(bytes(buf[s + 22:e]))
    present = [t for t in by_topic if times[t]]
    if not present:
        raise LogError(f"no message on any mapped topic ({', '.join(sorted(by_topic))})", src)
    t0 = start_ns if start_ns is not None else min(min(times[t]) for t in present)
    new_vals: dict[str, np.ndarray] = {}
    changed: dict[str, np.ndarray] = {}
    for topic in present:
        try:
            objs = json.loads(b"[" + b",".join(payloads[topic]) + b"]")
        except (ValueError, UnicodeDecodeError):
            raise LogError(f"topic {topic}: a message is not valid JSON", src) from None
        fields = [f for _, f in by_topic[topic]]
        try:  # the common case: every message has every field, as a number
            get = itemgetter(*fields)
            old = np.array([get(o) if len(fields) > 1 else (get(o),) for o in objs], dtype=float)
            old = old.reshape(len(objs), len(fields))
        except (KeyError, TypeError, ValueError):
            old = np.array([[_num(o, f) for f in fields] for o in objs], dtype=float).reshape(len(objs), -1)
        lt = np.asarray(times[topic], dtype=np.int64)
        t = (lt - t0) / 1e9
        new = old.copy()
        for c, (sig, _) in enumerate(by_topic[topic]):
            new[:, c] = np.asarray(transform(sig, t, old[:, c]), dtype=float)
        diff = ~((new == old) | (np.isnan(new) & np.isnan(old)))
        if diff.any():
            new_vals[topic] = new
            changed[topic] = diff
    del payloads
    # pass 2: copy, re-encoding changed messages
    count = {t: 0 for t in by_topic}
    n_changed = 0
    profile, compression, indexed = _layout(data)
    with open(dst, "wb") as fh:
        w = _Writer(fh, profile, library, compression=compression, message_indexes=indexed)
        for op, buf, s, e in _data_records(data):
            if op == OP_MESSAGE:
                cid, seq, lt, pt = unpack_msg(buf, s)
                payload = buf[s + 22:e]
                topic = chan_topic.get(cid)
                if topic in count:
                    k = count[topic]
                    count[topic] += 1
                    if topic in changed and changed[topic][k].any():
                        obj = json.loads(bytes(payload))
                        row = changed[topic][k]
                        for c, (_, fld) in enumerate(by_topic[topic]):
                            if row[c]:
                                v = float(new_vals[topic][k, c])
                                obj[fld] = v if np.isfinite(v) else None
                        payload = json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()
                        n_changed += 1
                w.message(cid, seq, lt, pt, bytes(payload))
            elif op == OP_SCHEMA:
                w.schema(_U16.unpack_from(buf, s)[0], bytes(buf[s:e]))
            elif op == OP_CHANNEL:
                w.channel(_U16.unpack_from(buf, s)[0], bytes(buf[s:e]))
            elif op == OP_ATTACHMENT:
                w.attachment(bytes(buf[s:e]))
            elif op == OP_METADATA:
                c = _Cursor(buf, s)
                w.metadata(c.str(), c.strmap())
        for name in sorted(metadata):
            md = metadata[name]
            w.metadata(name, {str(k): str(md[k]) for k in md})
        w.finish()
    return n_changed


def _num(obj: Any, field: str) -> float:
    v = obj.get(field) if isinstance(obj, dict) else None
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else np.nan

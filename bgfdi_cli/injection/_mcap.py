"""Rewrite an MCAP log with changed values: same topics, schemas, channels, message order and times.

Two passes over the data section, in memory bounded whatever the file's size (DESIGN §8): the
input is read in windows of :data:`WINDOW` bytes of top-level records (into one reused buffer; a
longer record is read on its own), one chunk is decompressed at a time, and the output is written
chunk by chunk as it fills. Top-level records and the records of each decompressed (zstd/lz4)
chunk are located by the reader's compiled scanner (:mod:`bgfdi_cli.logs._mcap_scan`). Held for
the whole log: the mapped fields' values and the mapped messages' log times (floats and ints, as
the log's own arrays), and the summary's indexes. The first pass decodes the mapped fields of the
mapped topics (JSON message encoding, one ``json.loads`` of a joined array per topic and chunk or
window) and decides, per topic and vectorized, which messages change. The second writes every
record in order — schemas, channels, messages, attachments, metadata — copying runs of unchanged
records as raw bytes (no JSON work, no per-message numpy call) and re-encoding only the changed
messages (their payloads decoded by one ``json.loads`` per topic and chunk; compact JSON, other
fields and their order kept; a missing value is ``null``), and adds a ``bgfdi.scenario`` metadata
record. Unchanged messages keep their exact bytes (and sequence numbers, log and publish times).
The output is a standard MCAP with the input's chunk compression (zstd, lz4 or none) in chunks of
about 1 MiB, message indexes when the input has them, and a summary (schemas, channels,
statistics, chunk/attachment/metadata indexes, summary offsets). Bytes depend only on the inputs
(not on :data:`WINDOW`).
"""

from __future__ import annotations

import json
import math
import os
import struct
import zlib
from collections.abc import Callable, Iterator, Mapping
from operator import itemgetter
from typing import Any, BinaryIO

import numpy as np

from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._mcap_scan import MESSAGE_HEADER, join_payloads, message_headers, scan_records

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX = 0x07, 0x08, 0x09, 0x0A
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F
CHUNK_SIZE = 1 << 20
#: Bytes of top-level records read from the input at a time.
WINDOW = 2 << 20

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


def _decompress(kind: str, data: bytes | memoryview, size: int) -> bytes | memoryview:
    if kind == "":
        return data
    if kind == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if kind == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise ValueError(f"unsupported chunk compression {kind!r}")


def _compress(kind: str, data: bytes | bytearray) -> bytes | bytearray:
    if kind == "":
        return data
    if kind == "zstd":
        import zstandard

        return zstandard.ZstdCompressor(level=3).compress(data)
    if kind == "lz4":
        import lz4.frame

        return lz4.frame.compress(data)
    raise ValueError(f"unsupported chunk compression {kind!r}")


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
    """A minimal indexed MCAP writer (chunks, message indexes, full summary).

    Records reach the open chunk in blocks (:meth:`block`): bytes holding whole records, with
    the offsets, channel ids and log times of the message records among them; the chunk is closed
    after the first message that brings it to :data:`CHUNK_SIZE` bytes or more.
    """

    def __init__(self, fh: BinaryIO, profile: str, library: str, *, compression: str = "zstd",
                 message_indexes: bool = True) -> None:
        self.fh = fh
        self.compression = compression
        self.message_indexes = message_indexes
        self.pos = 0
        self.schemas: dict[int, bytes] = {}  # id → Schema record
        self.channels: dict[int, bytes] = {}  # id → Channel record
        self.chunk = bytearray()
        self._cid: list[np.ndarray] = []  # open chunk: channel ids, log times, offsets of messages
        self._lt: list[np.ndarray] = []
        self._off: list[np.ndarray] = []
        self.chunk_indexes: list[bytes] = []
        self.attachment_indexes: list[bytes] = []
        self.metadata_indexes: list[bytes] = []
        self.counts: dict[int, int] = {}
        self.t_min: int | None = None
        self.t_max: int | None = None
        self.n_messages = 0
        self._write(MAGIC)
        self._write(_record(OP_HEADER, _str(profile) + _str(library)))

    def _write(self, b: bytes | bytearray | memoryview) -> None:
        self.fh.write(b)
        self.pos += len(b)

    def block(self, data: bytes | memoryview, m_start: np.ndarray, m_end: np.ndarray, cid: np.ndarray,
              lt: np.ndarray) -> None:
        """Append whole records ``data``; message records at ``data[m_start[i]:m_end[i]]`` (sorted)."""
        cut, mi, n = 0, 0, m_end.shape[0]
        data = memoryview(data)
        while True:
            need = CHUNK_SIZE - len(self.chunk)
            j = max(int(np.searchsorted(m_end, cut + need, side="left")), mi)
            last = j >= n
            hi = len(data) if last else int(m_end[j])
            sel = slice(mi, n if last else j + 1)
            self._cid.append(cid[sel])
            self._lt.append(lt[sel])
            self._off.append(m_start[sel] - cut + len(self.chunk))
            self.chunk += data[cut:hi]
            if last:
                return
            self.flush()
            cut, mi = hi, j + 1

    def flush(self) -> None:
        if not self.chunk:
            return
        raw = self.chunk
        comp = _compress(self.compression, raw)
        cids = np.concatenate(self._cid) if self._cid else np.zeros(0, np.int64)
        lts = np.concatenate(self._lt).astype(np.uint64) if self._lt else np.zeros(0, np.uint64)
        offs = np.concatenate(self._off).astype(np.uint64) if self._off else np.zeros(0, np.uint64)
        t0 = int(lts.min()) if lts.size else 0
        t1 = int(lts.max()) if lts.size else 0
        if lts.size:
            self.t_min = t0 if self.t_min is None else min(self.t_min, t0)
            self.t_max = t1 if self.t_max is None else max(self.t_max, t1)
            ids, cnt = np.unique(cids, return_counts=True)
            for c, k in zip(ids.tolist(), cnt.tolist(), strict=True):
                self.counts[c] = self.counts.get(c, 0) + k
            self.n_messages += int(lts.size)
        head = (_U64.pack(t0) + _U64.pack(t1) + _U64.pack(len(raw)) + _U32.pack(zlib.crc32(raw))
                + _str(self.compression) + _U64.pack(len(comp)))
        start = self.pos
        self._write(_REC.pack(OP_CHUNK, len(head) + len(comp)) + head)  # the chunk record, not joined
        self._write(comp)
        chunk_len = self.pos - start
        idx_start = self.pos
        offsets = {}
        for cid in np.unique(cids).tolist() if self.message_indexes else ():
            sel = cids == cid
            pairs = np.empty((int(sel.sum()), 2), dtype="<u8")
            pairs[:, 0] = lts[sel]
            pairs[:, 1] = offs[sel]
            entries = pairs.tobytes()
            offsets[cid] = self.pos
            self._write(_record(OP_MESSAGE_INDEX, _U16.pack(cid) + _U32.pack(len(entries)) + entries))
        offs_b = b"".join(_U16.pack(c) + _U64.pack(o) for c, o in offsets.items())
        self.chunk_indexes.append(_record(OP_CHUNK_INDEX, _U64.pack(t0) + _U64.pack(t1) + _U64.pack(start)
                                          + _U64.pack(chunk_len) + _U32.pack(len(offs_b)) + offs_b
                                          + _U64.pack(self.pos - idx_start) + _str(self.compression)
                                          + _U64.pack(len(comp)) + _U64.pack(len(raw))))
        self.chunk = bytearray()
        self._cid, self._lt, self._off = [], [], []

    def attachment(self, body: bytes | memoryview) -> None:
        self.flush()
        c = _Cursor(memoryview(body))
        log_time, create_time = c.u64(), c.u64()
        name, media = c.str(), c.str()
        size = c.u64()
        start = self.pos
        self._write(_REC.pack(OP_ATTACHMENT, len(body)))
        self._write(body)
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
        fh = open(src, "rb")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise LogError(f"cannot open: {exc.strerror}", src) from None
    try:
        with fh:
            return _rewrite(_Source(fh), src, dst, mcap_map, start_ns, transform, metadata, library)
    except (ValueError, struct.error, UnicodeDecodeError, RuntimeError) as exc:
        if isinstance(exc, LogError):
            raise
        raise LogError(f"cannot rewrite this MCAP ({exc}); is it damaged or truncated?", src) from None
    except Exception as exc:  # zstd/lz4 errors on a damaged chunk
        if isinstance(exc, LogError):
            raise
        raise LogError(f"cannot rewrite this MCAP ({type(exc).__name__}: {exc}); is it damaged?", src) from None


class _Source:
    """The input file, read at offsets."""

    __slots__ = ("fh", "size")

    def __init__(self, fh: BinaryIO) -> None:
        self.fh = fh
        self.size = os.fstat(fh.fileno()).st_size

    def read(self, pos: int, n: int) -> bytes:
        self.fh.seek(pos)
        return self.fh.read(n)

    def read_into(self, pos: int, buf: memoryview) -> int:
        """Fill ``buf`` from ``pos`` (less only at the end of the file); the number of bytes read."""
        self.fh.seek(pos)
        got = 0
        while got < len(buf):
            k = self.fh.readinto(buf[got:])
            if not k:
                break
            got += k
        return got


class _Layout:
    """The input's header profile, first chunk compression, and whether it has message indexes."""

    __slots__ = ("profile", "compression", "indexed", "seen_chunk")

    def __init__(self) -> None:
        self.profile, self.compression, self.indexed, self.seen_chunk = "", "zstd", False, False

    @property
    def done(self) -> bool:
        return self.seen_chunk and self.indexed

    def top(self, mv: memoryview, ops: np.ndarray, starts: np.ndarray) -> None:
        """Top-level records, in file order."""
        for i in np.flatnonzero((ops == OP_HEADER) | (ops == OP_MESSAGE_INDEX)).tolist():
            if self.done:
                return
            if ops[i] == OP_HEADER:
                self.profile = _Cursor(mv, int(starts[i])).str()
            else:
                self.indexed = True

    def result(self) -> tuple[str, str, bool]:
        # unchunked input: write indexed zstd chunks
        return self.profile, self.compression, self.indexed or not self.seen_chunk


class _Segment:
    """A run of data-section records: a chunk, or top-level records between chunks.

    ``buf`` is the chunk's compressed data, or the window of the file holding the records.
    """

    __slots__ = ("buf", "kind", "size", "ops", "starts", "ends")

    def __init__(self, buf: bytes | memoryview, kind: str | None, size: int, ops: np.ndarray,
                 starts: np.ndarray, ends: np.ndarray) -> None:
        self.buf, self.kind, self.size = buf, kind, size  # kind: compression of a chunk, None otherwise
        self.ops, self.starts, self.ends = ops, starts, ends

    def records(self) -> tuple[bytes | memoryview, np.ndarray, np.ndarray, np.ndarray]:
        """(buffer, opcodes, body starts, body ends); a chunk is decompressed and scanned."""
        if self.kind is None:
            return self.buf, self.ops, self.starts, self.ends
        inner = _decompress(self.kind, self.buf, self.size)
        ops, starts, ends, stop = _scan(inner)
        if stop != len(inner):
            raise ValueError(f"chunk records overrun the chunk at byte {stop}")
        return inner, ops, starts, ends


def _scan(buf: bytes | memoryview) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """:func:`scan_records` without its byte array (its record arrays are already of their own size)."""
    _, ops, starts, ends, stop = scan_records(buf)
    return ops, starts, ends, stop


def _segments(src: _Source, layout: _Layout | None = None) -> Iterator[_Segment]:
    """The data section of the input as segments, in file order, read a window at a time.

    The windows are read into one buffer: a segment's buffer is valid only until the next segment
    is taken. ``layout`` is filled on the way.
    """
    if src.read(0, 8) != MAGIC:
        raise ValueError("not an MCAP file (bad magic bytes)")
    window = memoryview(bytearray(WINDOW))
    readonly = window.toreadonly()  # read-only arrays, as of bytes: the compiled kernels' one signature
    p = 8
    while True:
        win: bytes | memoryview = readonly[:src.read_into(p, window)]
        if len(win) < 9:
            return
        ops, starts, ends, stop = _scan(win)
        if ops.shape[0] == 0:  # a record longer than the window, or one that overruns the file
            op, n = _REC.unpack_from(win, 0)
            if n > src.size - p - 9:
                raise ValueError(f"record at byte {p} overruns the data")
            win = src.read(p, 9 + n)
            ops, starts, ends, stop = np.array([op], np.uint8), np.array([9]), np.array([9 + n]), 9 + n
        mv = memoryview(win)
        lo, k = 0, ops.shape[0]
        for i in [*np.flatnonzero((ops == OP_CHUNK) | (ops == OP_DATA_END) | (ops == OP_FOOTER)).tolist(), k]:
            if i > lo:
                if layout is not None:
                    layout.top(mv, ops[lo:i], starts[lo:i])
                yield _Segment(win, None, 0, ops[lo:i], starts[lo:i], ends[lo:i])
            if i == k:
                break
            if ops[i] != OP_CHUNK:
                return
            c = _Cursor(mv, int(starts[i]))
            c.u64()
            c.u64()
            usize = c.u64()
            c.u32()
            kind = c.str()
            n = c.u64()
            if c.p + n > int(ends[i]):
                raise ValueError("record field overruns its record")
            if layout is not None and not layout.seen_chunk:
                layout.compression, layout.seen_chunk = kind, True
            yield _Segment(mv[c.p:c.p + n], kind, usize, _EMPTY_U8, _EMPTY_I64, _EMPTY_I64)
            lo = i + 1
        p += stop


_EMPTY_U8 = np.zeros(0, np.uint8)
_EMPTY_I64 = np.zeros(0, np.int64)


def _compact_dumps() -> Callable[[Any], str]:
    """``json.dumps(o, separators=(",", ":"), allow_nan=False)`` with its encoder built once."""
    enc = json.JSONEncoder(separators=(",", ":"), allow_nan=False)
    make = getattr(json.encoder, "c_make_encoder", None)
    if make is None:
        return enc.encode
    # the C encoder json.dumps would build for each call (JSONEncoder.iterencode, one-shot form)
    c_enc = make({}, enc.default, json.encoder.encode_basestring_ascii, None, ":", ",", False, False, False)
    return lambda o: "".join(c_enc(o, 0))


def _fields_table(objs: list[Any], fields: list[str]) -> np.ndarray | None:
    """(m, k) float values of ``fields`` in ``objs`` by the fast path; None when it does not apply."""
    try:  # the common case: every message has every field, as a number
        get = itemgetter(*fields)
        old = np.array([get(o) if len(fields) > 1 else (get(o),) for o in objs], dtype=float)
        return old.reshape(len(objs), len(fields))
    except (KeyError, TypeError, ValueError):
        return None


def _loads(text: bytes, m: int, topic: str, src: str) -> list[Any]:
    try:
        objs = json.loads(text)
    except (ValueError, UnicodeDecodeError):
        objs = None
    if not isinstance(objs, list) or len(objs) != m:
        raise LogError(f"topic {topic}: a message is not valid JSON", src)
    return objs


def _rewrite(source: _Source, src: str, dst: str, mcap_map: Mapping[str, tuple[str, str]], start_ns: int | None,
             transform: Callable[[str, np.ndarray, np.ndarray], np.ndarray],
             metadata: Mapping[str, Mapping[str, str]], library: str) -> int:
    by_topic: dict[str, list[tuple[str, str]]] = {}
    for sig, (topic, fld) in mcap_map.items():
        by_topic.setdefault(topic, []).append((sig, fld))
    topics = list(by_topic)
    fields = {t: [f for _, f in by_topic[t]] for t in topics}
    layout = _Layout()
    # pass 1: the mapped fields of the mapped topics, one json.loads per topic and segment
    chan_topic: dict[int, str] = {}
    tix = np.full(1 << 16, -1, dtype=np.int64)  # channel id → index in topics (-1: not mapped)
    times: dict[str, list[np.ndarray]] = {t: [] for t in topics}
    tables: dict[str, list[np.ndarray | None]] = {t: [] for t in topics}
    fallback: set[str] = set()

    def channels(buf: bytes | memoryview, ops: np.ndarray, starts: np.ndarray) -> None:
        mv = memoryview(buf)
        for i in np.flatnonzero(ops == OP_CHANNEL).tolist():
            c = _Cursor(mv, int(starts[i]))
            cid = c.u16()
            c.u16()
            topic, enc = c.str(), c.str()
            chan_topic[cid] = topic
            tix[cid] = topics.index(topic) if topic in by_topic else -1
            if topic in by_topic and enc != "json":
                raise LogError(f"topic {topic} has message encoding {enc!r}; inject rewrites only "
                               "'json' topics", src)

    def mapped(buf: bytes | memoryview, ops: np.ndarray, starts: np.ndarray, ends: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Message records: positions in the segment, body starts/ends, channel ids, log times."""
        pos = np.flatnonzero(ops == OP_MESSAGE)
        ms, me = starts[pos], ends[pos]
        if np.any(me - ms < MESSAGE_HEADER):
            raise ValueError("message record shorter than its header")
        cid, lt = message_headers(np.frombuffer(buf, dtype=np.uint8), ms)
        return pos, ms, me, cid, lt

    for seg in _segments(source, layout):
        buf, ops, starts, ends = seg.records()
        channels(buf, ops, starts)
        _, ms, me, cid, lt = mapped(buf, ops, starts, ends)
        ti = tix[cid]
        arr = np.frombuffer(buf, dtype=np.uint8)
        for k in np.unique(ti[ti >= 0]).tolist():
            topic = topics[k]
            sel = np.flatnonzero(ti == k)
            times[topic].append(lt[sel])
            objs = _loads(join_payloads(arr, ms[sel], me[sel]), sel.size, topic, src)
            table = None if topic in fallback else _fields_table(objs, fields[topic])
            if table is None:
                fallback.add(topic)
            tables[topic].append(table if table is not None else
                                 np.array([[_num(o, f) for f in fields[topic]] for o in objs],
                                          dtype=float).reshape(len(objs), -1))
    present = [t for t in topics if times[t]]
    if not present:
        raise LogError(f"no message on any mapped topic ({', '.join(sorted(by_topic))})", src)
    for topic in fallback & set(present):  # one message off the fast path: all of the topic by _num
        tables[topic] = []
        for seg in _segments(source):
            buf, ops, starts, ends = seg.records()
            _, ms, me, cid, _lt = mapped(buf, ops, starts, ends)
            sel = np.flatnonzero(tix[cid] == topics.index(topic))
            if sel.size:
                objs = _loads(join_payloads(np.frombuffer(buf, dtype=np.uint8), ms[sel], me[sel]),
                              sel.size, topic, src)
                tables[topic].append(np.array([[_num(o, f) for f in fields[topic]] for o in objs],
                                              dtype=float).reshape(len(objs), -1))
    lts = {t: np.concatenate(times.pop(t)) for t in present}  # the per-segment pieces freed as joined
    t0 = start_ns if start_ns is not None else min(int(lts[t].min()) for t in present)
    new_vals: dict[str, np.ndarray] = {}
    changed: dict[str, np.ndarray] = {}
    for topic in present:  # whole-log arrays of one topic at a time
        old = np.concatenate(tables.pop(topic))
        t = (lts.pop(topic) - t0) / 1e9
        new = old.copy()
        for c, (sig, _) in enumerate(by_topic[topic]):
            new[:, c] = np.asarray(transform(sig, t, old[:, c]), dtype=float)
        diff = ~((new == old) | (np.isnan(new) & np.isnan(old)))
        if diff.any():
            new_vals[topic] = new
            changed[topic] = diff
        del old, new, t
    del tables, times, lts
    row_changed = {t: changed[t].any(axis=1) for t in changed}
    # pass 2: copy records as raw bytes, re-encoding only the changed messages
    count = dict.fromkeys(topics, 0)
    n_changed = 0
    profile, compression, indexed = layout.result()
    dumps = _compact_dumps()
    keep_op = np.zeros(256, dtype=bool)
    keep_op[[OP_MESSAGE, OP_SCHEMA, OP_CHANNEL]] = True
    with open(dst, "wb") as fh:
        w = _Writer(fh, profile, library, compression=compression, message_indexes=indexed)
        for seg in _segments(source):
            buf, ops, starts, ends = seg.records()
            mv = memoryview(buf)
            arr = np.frombuffer(buf, dtype=np.uint8)
            pos, ms, me, cid, lt = mapped(buf, ops, starts, ends)
            ti = tix[cid]
            # the new payloads of the changed messages: record position → new record bytes
            repl: dict[int, bytes] = {}
            for k in np.unique(ti[ti >= 0]).tolist():
                topic = topics[k]
                sel = np.flatnonzero(ti == k)
                base = count[topic]
                count[topic] += sel.size
                if topic not in changed:
                    continue
                rows = np.flatnonzero(row_changed[topic][base:base + sel.size])
                if rows.size == 0:
                    continue
                which = sel[rows]
                objs = _loads(join_payloads(arr, ms[which], me[which]), which.size, topic, src)
                flds = fields[topic]
                vals = new_vals[topic][base + rows].tolist()
                flags = changed[topic][base + rows].tolist()
                for obj, v, f, p, s in zip(objs, vals, flags, pos[which].tolist(), ms[which].tolist(),
                                           strict=True):
                    for c, fld in enumerate(flds):
                        if f[c]:
                            obj[fld] = v[c] if math.isfinite(v[c]) else None
                    payload = dumps(obj).encode()
                    repl[p] = _REC.pack(OP_MESSAGE, MESSAGE_HEADER + len(payload)) + mv[s:s + MESSAGE_HEADER] \
                        + payload
                n_changed += len(rows)
            # the records this segment contributes, in order: chunk records, breaks
            cuts = np.flatnonzero((ops == OP_ATTACHMENT) | (ops == OP_METADATA)).tolist()
            lo = 0
            for hi in [*cuts, ops.shape[0]]:
                if hi > lo:
                    _emit(w, mv, ops, starts, ends, lo, hi, keep_op, repl)
                if hi < ops.shape[0]:
                    s, e = int(starts[hi]), int(ends[hi])
                    if ops[hi] == OP_ATTACHMENT:
                        w.attachment(mv[s:e])
                    else:
                        c = _Cursor(mv, s)
                        w.metadata(c.str(), c.strmap())
                lo = hi + 1
        for name in sorted(metadata):
            md = metadata[name]
            w.metadata(name, {str(k): str(md[k]) for k in md})
        w.finish()
    return n_changed


def _emit(w: _Writer, mv: memoryview, ops: np.ndarray, starts: np.ndarray, ends: np.ndarray, lo: int, hi: int,
          keep_op: np.ndarray, repl: Mapping[int, bytes]) -> None:
    """Append records ``lo:hi`` of a segment to the writer's chunks (raw bytes unless replaced).

    Messages, and schemas/channels not written before, are kept; other records are dropped.
    """
    o = ops[lo:hi]
    keep = keep_op[o]
    for i in np.flatnonzero((o == OP_SCHEMA) | (o == OP_CHANNEL)).tolist():
        s, e = int(starts[lo + i]), int(ends[lo + i])
        sid = _U16.unpack_from(mv, s)[0]
        table = w.schemas if o[i] == OP_SCHEMA else w.channels
        if sid in table:
            keep[i] = False
        else:
            table[sid] = _record(int(o[i]), bytes(mv[s:e]))
    rs = starts[lo:hi] - 9  # whole records: header then body
    re_ = ends[lo:hi]
    special = np.flatnonzero(~keep).tolist()
    special += [p - lo for p in repl if lo <= p < hi]
    special.sort()
    lens = np.where(keep, re_ - rs, 0)
    pieces: list[bytes | memoryview] = []
    prev = int(rs[0]) if hi > lo else 0
    for i in special:
        a = int(rs[i])
        if a > prev:
            pieces.append(mv[prev:a])
        if keep[i]:
            new = repl[lo + i]
            pieces.append(new)
            lens[i] = len(new)
        prev = int(re_[i])
    if hi > lo and int(re_[-1]) > prev:
        pieces.append(mv[prev:int(re_[-1])])
    ends_out = np.cumsum(lens)
    msg = np.flatnonzero(o == OP_MESSAGE)
    if not pieces:
        return
    block = pieces[0] if len(pieces) == 1 else b"".join(pieces)
    m_end = ends_out[msg]
    m_start = m_end - lens[msg]
    cid = np.frombuffer(mv, dtype=np.uint8)
    s_body = starts[lo:hi][msg]
    cids = cid[s_body].astype(np.int64) | (cid[s_body + 1].astype(np.int64) << 8)
    _, lt = message_headers(cid, s_body)
    w.block(block, m_start, m_end, cids, lt)


def _num(obj: Any, field: str) -> float:
    v = obj.get(field) if isinstance(obj, dict) else None
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else np.nan

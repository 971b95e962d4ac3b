"""Rewrite an MCAP log with changed values: same topics, schemas, channels, message order and times.

Two passes over the data section, in memory bounded whatever the file's size (docs/design.md §8):
the input is read a window or a chunk at a time (:mod:`.segments`), and the output is written
chunk by chunk as it fills (:class:`.writer.McapWriter`, :data:`.writer.REWRITE_LAYOUT`). Held for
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
(not on :data:`.segments.WINDOW`).
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Callable, Mapping
from operator import itemgetter
from typing import Any

import numpy as np

from bgfdi_cli.errors import LogError
from bgfdi_cli.logs.mcap.cdr_patch import CdrTopics
from bgfdi_cli.logs.mcap.records import (
    MESSAGE_HEADER,
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_MESSAGE,
    OP_METADATA,
    OP_SCHEMA,
    REC,
    U16,
    Cursor,
    record,
)
from bgfdi_cli.logs.mcap.scan import join_payloads, message_headers
from bgfdi_cli.logs.mcap.segments import InputLayout, Source, segments
from bgfdi_cli.logs.mcap.writer import REWRITE_LAYOUT, McapWriter


def rewrite_mcap(src: str, dst: str, mcap_map: Mapping[str, tuple[str, str]], start_ns: int | None,
                 transform: Callable[[str, np.ndarray, np.ndarray], np.ndarray],
                 metadata: Mapping[str, Mapping[str, str]], library: str, *,
                 time_field: str | None = None) -> int:
    """Copy MCAP ``src`` to ``dst`` (a temporary path) with mapped fields transformed.

    Parameters
    ----------
    mcap_map : canonical signal → (topic, field) (``cfg.signals.mcap``)
    start_ns : log_time [ns] of the log's ``time == 0`` (None: the first mapped message)
    transform : ``(canonical_name, t (m,) [s], values (m,)) -> new values (m,)``, called once per
        mapped signal with that topic's messages in file order
    metadata : further metadata records to add, name → {key: value}
    library : the header's ``library`` string
    time_field : ``[signals.mcap] time`` (CDR topics: the samples' times are that field's stamps)

    Returns the number of re-encoded messages.
    """
    try:
        fh = open(src, "rb")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise LogError(f"cannot open: {exc.strerror}", src) from None
    try:
        with fh:
            return _rewrite(Source(fh), src, dst, mcap_map, start_ns, transform, metadata, library, time_field)
    except (ValueError, struct.error, UnicodeDecodeError, RuntimeError) as exc:
        if isinstance(exc, LogError):
            raise
        raise LogError(f"cannot rewrite this MCAP ({exc}); is it damaged or truncated?", src) from None
    except Exception as exc:  # zstd/lz4 errors on a damaged chunk
        if isinstance(exc, LogError):
            raise
        raise LogError(f"cannot rewrite this MCAP ({type(exc).__name__}: {exc}); is it damaged?", src) from None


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


def _rewrite(source: Source, src: str, dst: str, mcap_map: Mapping[str, tuple[str, str]], start_ns: int | None,
             transform: Callable[[str, np.ndarray, np.ndarray], np.ndarray],
             metadata: Mapping[str, Mapping[str, str]], library: str, time_field: str | None) -> int:
    by_topic: dict[str, list[tuple[str, str]]] = {}
    for sig, (topic, fld) in mcap_map.items():
        by_topic.setdefault(topic, []).append((sig, fld))
    topics = list(by_topic)
    fields = {t: [f for _, f in by_topic[t]] for t in topics}
    layout = InputLayout()
    # pass 1: the mapped fields of the mapped topics, one json.loads per topic and segment
    chan_topic: dict[int, str] = {}
    tix = np.full(1 << 16, -1, dtype=np.int64)  # channel id → index in topics (-1: not mapped)
    times: dict[str, list[np.ndarray]] = {t: [] for t in topics}
    tables: dict[str, list[np.ndarray | None]] = {t: [] for t in topics}
    fallback: set[str] = set()
    cdr = CdrTopics(src, fields, time_field)

    def channels(buf: bytes | memoryview, ops: np.ndarray, starts: np.ndarray) -> None:
        mv = memoryview(buf)
        for i in np.flatnonzero(ops == OP_SCHEMA).tolist():
            cdr.schema(mv, int(starts[i]))
        for i in np.flatnonzero(ops == OP_CHANNEL).tolist():
            c = Cursor(mv, int(starts[i]))
            cid = c.u16()
            sid = c.u16()
            topic, enc = c.str(), c.str()
            chan_topic[cid] = topic
            tix[cid] = topics.index(topic) if topic in by_topic else -1
            if topic in by_topic and enc == "cdr":
                cdr.channel(cid, sid, topic)
            elif topic in by_topic and enc != "json":
                raise LogError(f"topic {topic} has message encoding {enc!r}; inject rewrites 'json' "
                               "and 'cdr' (ROS 2) topics", src)
            elif topic in by_topic and time_field is not None:
                raise LogError(f"topic {topic}: inject takes [signals.mcap] time from CDR topics only; "
                               "this one is JSON", src)

    def mapped(buf: bytes | memoryview, ops: np.ndarray, starts: np.ndarray, ends: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Message records: positions in the segment, body starts/ends, channel ids, log times."""
        pos = np.flatnonzero(ops == OP_MESSAGE)
        ms, me = starts[pos], ends[pos]
        if np.any(me - ms < MESSAGE_HEADER):
            raise ValueError("message record shorter than its header")
        cid, lt = message_headers(np.frombuffer(buf, dtype=np.uint8), ms)
        return pos, ms, me, cid, lt

    for seg in segments(source, layout):
        buf, ops, starts, ends = seg.records()
        channels(buf, ops, starts)
        _, ms, me, cid, lt = mapped(buf, ops, starts, ends)
        ti = tix[cid]
        arr = np.frombuffer(buf, dtype=np.uint8)
        for k in np.unique(ti[ti >= 0]).tolist():
            topic = topics[k]
            sel = np.flatnonzero(ti == k)
            if topic in cdr.topics:
                t_ns, tab = cdr.read(topic, arr, ms[sel] + MESSAGE_HEADER, me[sel], cid[sel], lt[sel])
                times[topic].append(t_ns)
                tables[topic].append(tab)
                continue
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
        for seg in segments(source):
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
        w = McapWriter(fh, profile, library, compression=compression, message_indexes=indexed,
                        layout=REWRITE_LAYOUT)
        for seg in segments(source):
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
                if topic in cdr.topics:
                    for p, r, s, e in zip(pos[which].tolist(), (base + rows).tolist(), ms[which].tolist(),
                                          me[which].tolist(), strict=True):
                        payload = cdr.patch(topic, r, bytes(mv[s + MESSAGE_HEADER:e]),
                                            new_vals[topic][r], changed[topic][r])
                        repl[p] = REC.pack(OP_MESSAGE, MESSAGE_HEADER + len(payload)) + mv[s:s + MESSAGE_HEADER] \
                            + payload
                    n_changed += len(rows)
                    continue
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
                    repl[p] = REC.pack(OP_MESSAGE, MESSAGE_HEADER + len(payload)) + mv[s:s + MESSAGE_HEADER] \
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
                    w.close_chunk()  # the record stays after the messages before it
                    if ops[hi] == OP_ATTACHMENT:
                        w.attachment(mv[s:e])
                    else:
                        c = Cursor(mv, s)
                        w.metadata(c.str(), c.strmap())
                lo = hi + 1
        w.close_chunk()
        for name in sorted(metadata):
            md = metadata[name]
            w.metadata(name, {str(k): str(md[k]) for k in md})
        w.finish()
    return n_changed


def _emit(w: McapWriter, mv: memoryview, ops: np.ndarray, starts: np.ndarray, ends: np.ndarray, lo: int, hi: int,
          keep_op: np.ndarray, repl: Mapping[int, bytes]) -> None:
    """Append records ``lo:hi`` of a segment to the writer's chunks (raw bytes unless replaced).

    Messages, and schemas/channels not written before, are kept; other records are dropped.
    """
    o = ops[lo:hi]
    keep = keep_op[o]
    for i in np.flatnonzero((o == OP_SCHEMA) | (o == OP_CHANNEL)).tolist():
        s, e = int(starts[lo + i]), int(ends[lo + i])
        rid = U16.unpack_from(mv, s)[0]
        if not w.register(int(o[i]), rid, record(int(o[i]), bytes(mv[s:e]))):
            keep[i] = False  # written before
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

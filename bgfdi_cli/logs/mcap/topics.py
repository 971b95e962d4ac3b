"""The mapped topics of an MCAP log, decoded batch by batch into numpy tables (the reader's core).

JSON channels: the payloads of one channel in a chunk are joined into one JSON array and decoded
by a single ``json.loads`` (:func:`.scan.join_payloads`), then the mapped fields become one float
table per batch. ROS 2 channels (``cdr`` messages, ``ros2msg`` schemas) are decoded per batch
too: payloads are grouped by length, those whose structural bytes equal a traced template's (kept
per channel and length across chunks) have their mapped values read from the chunk buffer by
compiled passes (:mod:`bgfdi_cli.logs._cdr`), and the rest are decoded message by message; the
table is the one the per-message decoder gives, bit for bit (1,000 s at 1 kHz of JointState +
Float64MultiArray + 50 Hz Odometry: ~64 s → ~1.3 s).
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping
from operator import itemgetter
from typing import Any

import numpy as np

from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._cdr import (
    CdrError,
    Template,
    compile_path,
    extract,
    get_path,
    make_template,
    matching,
)
from bgfdi_cli.logs.mcap.records import MESSAGE_HEADER, OP_CHANNEL, OP_MESSAGE, OP_SCHEMA
from bgfdi_cli.logs.mcap.ros2 import CdrChannel, PayloadError, decompress_payloads
from bgfdi_cli.logs.mcap.scan import join_payloads, message_headers, scan_records

#: CDR batches (and groups of equal-length payloads) smaller than this are decoded message by
#: message; larger ones take the traced fast path (:meth:`Topics._cdr_fast`).
CDR_BATCH_MIN = 16
#: structures kept per (channel, payload length), and new ones traced per group of a batch
CDR_TEMPLATES = 4
CDR_KEYS = 32  # (channel, payload length) keys kept in the template cache, least recently used out


class Topics:
    """Accumulates decoded messages of the mapped topics, batch by batch (bounded memory)."""

    def __init__(self, fields: Mapping[str, list[str]], path: str) -> None:
        self.fields = fields  # topic → JSON fields to extract, sorted
        self.path = path
        self.times: dict[str, list[np.ndarray]] = {t: [] for t in fields}
        self.values: dict[str, list[np.ndarray]] = {t: [] for t in fields}
        self.present: dict[str, list[np.ndarray]] = {t: [] for t in fields}  # bool, as values
        self.seen: dict[str, set[str]] = {t: set() for t in fields}
        self.channels: dict[int, tuple[str, str]] = {}  # channel id → (topic, message encoding)
        self.schemas: dict[int, tuple[str, str, bytes]] = {}  # schema id → (name, encoding, data)
        self._channel_schema: dict[int, int] = {}
        self._decoders: dict[int, CdrChannel] = {}  # channel id → CDR decoders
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
        chan = self._decoders.get(cid)
        if chan is None:
            topic = self.channels[cid][0]
            name, enc, data = self.schemas.get(self._channel_schema[cid], ("", "", b""))
            if enc not in ("ros2msg", "ros2idl"):
                raise LogError(f"topic {topic}: CDR messages need a 'ros2msg' or 'ros2idl' schema, "
                               f"found {enc or 'none'!r}", self.path)
            try:
                chan = CdrChannel(name, enc, data.decode("utf-8"))
            except (ValueError, UnicodeDecodeError) as exc:
                raise LogError(f"topic {topic}: schema {name}: {exc}", self.path) from None
            self._decoders[cid] = chan
            self._tracers[cid] = chan.tracer
        return chan.decode

    def fallback_notes(self) -> list[str]:
        """One note per topic whose messages (some or all) rosbags' deserializer decoded."""
        counts: dict[str, int] = {}
        for cid, chan in self._decoders.items():
            topic = self.channels[cid][0]
            counts[topic] = counts.get(topic, 0) + chan.fallbacks
        return [f"topic {t}: {n} messages decoded by rosbags' deserializer (bgfdi's CDR decoder "
                f"does not read them)" for t, n in sorted(counts.items()) if n]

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
        try:  # rosbag2's per-message compression: zstd frames instead of CDR payloads
            data, starts, ends = decompress_payloads(data, starts, ends)
        except PayloadError as exc:
            raise LogError(f"topic {topic}: message at log_time {int(lt[exc.index])} ns: {exc}",
                           self.path) from None
        batch = m >= CDR_BATCH_MIN and self._tracers[cid] is not None
        fast = self._cdr_fast(cid, topic, data, starts, ends) if batch else None
        if fast is None:
            rest = list(range(m))
        else:
            table, present, done, seen = fast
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
            table[sub], present[sub] = self._table(topic, lt[sub], objs)
        self.seen[topic].update(seen)
        self.times[topic].append(lt)
        self.values[topic].append(table)
        self.present[topic].append(present)

    def _cdr_fast(self, cid: int, topic: str, data: bytes, starts: np.ndarray,
                  ends: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, set[str]] | None:
        """The batch's field table for the payloads whose structure is traced.

        Payloads are grouped by length; in a group, each payload whose structural bytes (CDR
        header, counts, strings) equal a template's (``_cdr.matching``) takes its mapped values
        from the template's leaf offsets (``_cdr.extract``), read in place in ``data``. Returns
        the (m, k) table (NaN elsewhere), where a field has a value (bool (m, k)), which rows it
        holds, and the fields it saw; None when a field resolves to something that is not a
        number (the per-message path then decides).
        """
        m = starts.shape[0]
        table = np.full((m, len(self.fields[topic])), np.nan)
        present = np.zeros(table.shape, dtype=bool)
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
                                   (table, present), idx, seen)
            if left is None:
                return None
            if idx is None:
                done[~left] = True
            else:
                done[idx[~left]] = True
        return table, present, done, seen

    def _cdr_group(self, cid: int, topic: str, buf: np.ndarray, starts: np.ndarray, length: int,
                   out: tuple[np.ndarray, np.ndarray], idx: np.ndarray | None,
                   seen: set[str]) -> np.ndarray | None:
        """Fill ``out`` (the table, where values are) for the payloads of one length (at
        ``starts``; batch rows ``idx``, None = all).

        Returns which payloads are left over (bool), or None when a field is not a number.
        """
        fields = self.fields[topic]
        paths = self._paths[topic]
        table, present = out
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
                    present[at, j] = True
                    seen.add(fields[j])
            left[ok] = False

        for tpl in cached:  # the structures of earlier batches first
            if not left.any():
                break
            apply(tpl)
        traced = 0
        while left.any() and traced < CDR_TEMPLATES:  # then new ones, from what is left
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
        # field) must not grow the cache with the log (docs/design.md §8); a dropped structure is only
        # traced again, with the same result
        self._templates.pop((cid, length), None)
        self._templates[(cid, length)] = kept[:CDR_TEMPLATES]
        while len(self._templates) > CDR_KEYS:
            del self._templates[next(iter(self._templates))]
        return left

    def add_chunk(self, data: bytes, only: set[str] | None = None) -> None:
        """All records of a decompressed chunk (``only``: the messages of these topics only)."""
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
            if topic not in self.fields or (only is not None and topic not in only):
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
        table, present = self._table(topic, lt, objs)
        self.times[topic].append(lt)
        self.values[topic].append(table)
        self.present[topic].append(present)

    def _table(self, topic: str, lt: np.ndarray, objs: list[Any]) -> tuple[np.ndarray, np.ndarray]:
        """The (m, k) float table of the decoded messages ``objs`` (log times ``lt``), NaN where a
        field is absent, and where fields have a value (bool (m, k)); fields with a value are
        marked seen. A non-numeric value is a LogError."""
        fields = self.fields[topic]
        paths = self._paths[topic]
        try:
            if any(p is not None for p in paths):
                raise KeyError  # nested paths: the general form below
            table = np.array(list(map(itemgetter(*fields), objs)), dtype=float)
            table = table.reshape(len(objs), len(fields))
            self.seen[topic].update(fields)
            present = np.ones(table.shape, dtype=bool)
        except (KeyError, TypeError, ValueError):
            table = np.full((len(objs), len(fields)), np.nan)
            present = np.zeros(table.shape, dtype=bool)
            for j, (f, path) in enumerate(zip(fields, paths, strict=True)):
                col = ([o.get(f) if isinstance(o, dict) else None for o in objs] if path is None
                       else [get_path(o, path) for o in objs])
                if all(v is None for v in col):
                    continue
                self.seen[topic].add(f)
                present[:, j] = [v is not None for v in col]
                try:
                    table[:, j] = np.array(col, dtype=float)
                except (TypeError, ValueError):
                    i = next(i for i, v in enumerate(col)
                             if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)))
                    raise LogError(f"topic {topic}, field {f}: message at log_time {int(lt[i])} ns "
                                   f"has non-numeric value {col[i]!r}", self.path) from None
        return table, present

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

    def result(self) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]]:
        """Per topic with messages, in file order: int64 log times (m,), the (m, k) float table
        of ``fields[topic]``, where each field has a value (bool (m, k)), and the fields seen."""
        self.flush()
        out = {}
        for topic, fields in sorted(self.fields.items()):
            if not self.times[topic]:
                continue
            out[topic] = (np.concatenate(self.times[topic]), np.concatenate(self.values[topic]),
                          np.concatenate(self.present[topic]), [f for f in fields if f in self.seen[topic]])
        return out

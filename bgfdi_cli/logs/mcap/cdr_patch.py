"""Reading and re-encoding mapped numbers of CDR payloads in place (``bgfdi inject`` on ROS 2 logs).

A CDR payload's numbers sit at fixed offsets given its structure (:func:`bgfdi_cli.logs._cdr.make_tracer`):
a changed value is re-encoded in its field's own type and byte order at its offset, and every other
byte of the payload is kept — the same payload rosbags' serializer would give for the message
with that field changed, as the layout does not depend on the numbers. Structures are traced
once per payload length and shape (:class:`Locator`), and payloads of one structure are read
with the batch kernels of :mod:`bgfdi_cli.logs._cdr`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from bgfdi_cli.logs._cdr import CdrError, Leaf, Template, compile_path, extract, make_template, matching


class NotANumber(ValueError):
    """A mapped field that is not a number in a message (a string, a list, a message)."""


class Locator:
    """The traced structures of one CDR channel's payloads, and the mapped fields' leaves in them.

    ``templates[i]`` is structure i; :meth:`read` gives each payload's structure index and values.
    """

    def __init__(self, tracer: Callable[[bytes], Any], fields: list[str]) -> None:
        self.tracer = tracer
        self.fields = fields
        self.paths = [compile_path(f) for f in fields]
        self.templates: list[Template] = []
        self._by_length: dict[int, list[int]] = {}

    def read(self, buf: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Structure index (int64 (m,)) and values (float (m, k), NaN where absent) of payloads
        ``buf[starts[i]:ends[i]]``. Raises :class:`CdrError` on a payload that does not decode,
        :class:`NotANumber` when a mapped field is not a number."""
        m, k = starts.shape[0], len(self.fields)
        which = np.full(m, -1, dtype=np.int64)
        table = np.full((m, k), np.nan)
        lengths = ends - starts
        for length in np.unique(lengths).tolist():
            idx = np.flatnonzero(lengths == length)
            known = self._by_length.setdefault(int(length), [])
            left = np.ones(idx.size, dtype=bool)
            j = 0
            while left.any():
                if j == len(known):  # a structure not seen yet: trace the first payload left
                    s = int(starts[idx[int(np.argmax(left))]])
                    tpl = make_template(self.tracer, buf[s:s + int(length)].tobytes(), self.fields, self.paths)
                    if tpl is None:
                        raise NotANumber("a mapped field is not a number")
                    self.templates.append(tpl)
                    known.append(len(self.templates) - 1)
                tid = known[j]
                j += 1
                cand = idx[left]
                ok = matching(buf, starts[cand], self.templates[tid])
                if not ok.any():
                    continue
                rows = cand[ok]
                which[rows] = tid
                for c, col in enumerate(extract(buf, starts[rows], self.templates[tid])):
                    if col is not None:
                        table[rows, c] = col
                left[np.flatnonzero(left)[ok]] = False
        return which, table

    def patch(self, payload: bytes, tid: int, values: dict[int, float]) -> bytes:
        """``payload`` (of structure ``tid``) with field c set to ``values[c]``, in the field's type."""
        out = bytearray(payload)
        for c, v in values.items():
            leaf = self.templates[tid].leaves[c]
            if leaf is None:
                continue
            raw = encode(leaf, v, self.fields[c])
            out[leaf.offset:leaf.offset + len(raw)] = raw
        return bytes(out)


def encode(leaf: Leaf, v: float, field: str) -> bytes:
    """``v`` in the leaf's type and byte order; integers rounded to the nearest (ValueError when
    the value is not finite or out of the type's range)."""
    dt = np.dtype(leaf.dtype)
    if leaf.is_bool:
        if not np.isfinite(v):
            raise ValueError(f"field {field} is a bool; the new value {v!r} is not finite")
        return bytes([1 if v != 0 else 0])
    if dt.kind == "f":
        return np.array(v, dtype=dt).tobytes()
    info = np.iinfo(dt)
    r = round(v) if np.isfinite(v) else None
    if r is None or not info.min <= r <= info.max:
        raise ValueError(f"field {field} is a {dt.name}; the new value {v!r} does not fit it")
    return np.array(r, dtype=dt).tobytes()


class CdrTopics:
    """The mapped CDR topics of a rewrite: their schemas and channels, each message's structure
    (channel, traced structure, per-message zstd) from the first pass, for the second's patches.

    ``fields[topic]`` are the fields the transform changes; with ``time_field`` the samples'
    times are that field's stamps (``sec``, ``nanosec``) instead of ``log_time``.
    """

    def __init__(self, path: str, fields: dict[str, list[str]], time_field: str | None) -> None:
        self.path = path
        self.fields = fields
        self.time_field = time_field
        self.topics: set[str] = set()
        self._schemas: dict[int, tuple[str, str, bytes]] = {}
        self._chan: dict[int, tuple[int, str]] = {}  # channel → (schema id, topic)
        self._loc: dict[int, Locator] = {}
        self._rows: dict[str, list[np.ndarray]] = {}  # topic → [(m, 3) int64: channel, structure, zstd]
        self._joined: dict[str, np.ndarray] = {}

    def schema(self, mv: memoryview, start: int) -> None:
        from bgfdi_cli.logs.mcap.records import Cursor

        c = Cursor(mv, start)
        sid = c.u16()
        name, enc = c.str(), c.str()
        self._schemas[sid] = (name, enc, c.raw(c.u32()))

    def channel(self, cid: int, sid: int, topic: str) -> None:
        self._chan[cid] = (sid, topic)
        self.topics.add(topic)

    def _locator(self, cid: int) -> Locator:
        from bgfdi_cli.errors import LogError
        from bgfdi_cli.logs.mcap.ros2 import CdrChannel

        loc = self._loc.get(cid)
        if loc is None:
            sid, topic = self._chan[cid]
            name, enc, data = self._schemas.get(sid, ("", "", b""))
            try:
                chan = CdrChannel(name, enc, data.decode("utf-8")) if enc in ("ros2msg", "ros2idl") else None
            except (ValueError, UnicodeDecodeError) as exc:
                raise LogError(f"topic {topic}: schema {name}: {exc}", self.path) from None
            if chan is None or chan.tracer is None:
                raise LogError(f"topic {topic}: inject rewrites CDR messages with a ros2msg schema bgfdi "
                               f"reads; this one is {enc or 'missing'!r} ({name})", self.path)
            extra = [] if self.time_field is None else [f"{self.time_field}.sec", f"{self.time_field}.nanosec"]
            loc = self._loc[cid] = Locator(chan.tracer, self.fields[topic] + extra)
        return loc

    def read(self, topic: str, arr: np.ndarray, starts: np.ndarray, ends: np.ndarray, cid: np.ndarray,
             lt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One segment's messages of ``topic`` (payloads ``arr[starts[i]:ends[i]]``): their
        sample times [ns] and the (m, k) values of the topic's fields."""
        from bgfdi_cli.errors import LogError
        from bgfdi_cli.logs.mcap.ros2 import PayloadError, decompress_payloads

        m, k = starts.shape[0], len(self.fields[topic])
        zipped = np.zeros(m, dtype=bool)
        long = np.flatnonzero(ends - starts >= 4)
        if long.size:
            zipped[long] = (arr[starts[long][:, None] + np.arange(4)] == np.array([0x28, 0xB5, 0x2F, 0xFD])).all(axis=1)
        try:
            data, ps, pe = decompress_payloads(arr, starts, ends)
        except PayloadError as exc:
            raise LogError(f"topic {topic}: message at log_time {int(lt[exc.index])} ns: {exc}", self.path) from None
        buf = np.frombuffer(data, dtype=np.uint8)
        table = np.full((m, k + (0 if self.time_field is None else 2)), np.nan)
        tids = np.full(m, -1, dtype=np.int64)
        for c in np.unique(cid).tolist():
            sel = np.flatnonzero(cid == c)
            try:
                tids[sel], table[sel] = self._locator(c).read(buf, ps[sel], pe[sel])
            except CdrError as exc:
                raise LogError(f"topic {topic}: a message does not decode ({exc})", self.path) from None
            except NotANumber:
                raise LogError(f"topic {topic}: a mapped field is not a number ({', '.join(self.fields[topic])})",
                               self.path) from None
        self._rows.setdefault(topic, []).append(np.column_stack([cid, tids, zipped.astype(np.int64)]))
        t_ns = lt
        if self.time_field is not None:
            sec, nsec = table[:, k], table[:, k + 1]
            if np.isnan(sec).any() or np.isnan(nsec).any():
                i = int(np.argmax(np.isnan(sec) | np.isnan(nsec)))
                raise LogError(f"topic {topic}: message at log_time {int(lt[i])} ns has no field "
                               f"{self.time_field} ([signals.mcap] time)", self.path)
            t_ns = sec.astype(np.int64) * 1_000_000_000 + nsec.astype(np.int64)
        return t_ns, table[:, :k]

    def patch(self, topic: str, row: int, payload: bytes, new: np.ndarray, changed: np.ndarray) -> bytes:
        """Message ``row`` of ``topic`` (in file order) with its changed fields re-encoded."""
        from bgfdi_cli.errors import LogError

        rows = self._joined.get(topic)
        if rows is None:
            rows = self._joined[topic] = np.concatenate(self._rows.pop(topic))
        cid, tid, zipped = (int(v) for v in rows[row])
        if zipped:
            import zstandard

            payload = zstandard.ZstdDecompressor().decompressobj().decompress(payload)
        try:
            out = self._loc[cid].patch(payload, tid, {c: float(new[c]) for c in np.flatnonzero(changed).tolist()})
        except ValueError as exc:
            raise LogError(f"topic {topic}: {exc}", self.path) from None
        if zipped:
            import zstandard

            out = zstandard.ZstdCompressor(level=3).compress(out)
        return out


__all__ = ["CdrError", "CdrTopics", "Locator", "NotANumber", "encode"]

"""An MCAP log's decoded chunks onto the time base, in batches (:mod:`.blocks`' first pass).

Each topic is one source of :mod:`~bgfdi_cli.logs._block_feed`: its rows arrive chunk by chunk,
and go onto the time base as that module puts them. The chunks are read in the order the output
needs them (:meth:`Rows.order`): the next chunk of the topic that holds the time base back, each
topic's chunks in file order. Loggers interleave the topics in time, and the order is then the
file's; a file written topic after topic is read so too, each topic's chunks as the time base
reaches them, so that no topic's rows pile up while another's are read.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Any, BinaryIO

import numpy as np

from bgfdi_cli import cancel
from bgfdi_cli.logs import _block_feed
from bgfdi_cli.logs._assemble import Alignment
from bgfdi_cli.logs._block_feed import feeds_of, take_rows
from bgfdi_cli.logs._block_plan import StreamUnsupported


class Rows:
    """Pass 1's batches: the decoded chunks' rows on the time base of an :class:`Alignment`, each
    topic's sample times checked against those pass 0 read."""

    def __init__(self, al: Alignment, fields: Mapping[str, list[str]],
                 by_topic: Mapping[str, list[tuple[str, str]]], scaling: Mapping, t0: int,
                 time_of: Callable[[str, np.ndarray, np.ndarray, np.ndarray], np.ndarray]) -> None:
        self.al = al
        self.t0 = t0  # [ns]: time 0
        self.time_of = time_of  # (topic, log times, table, present) → the sample times [ns]
        self.fields = fields
        self.feeds = feeds_of(al, lambda name, sigs: [fields[name].index(dict(by_topic[name])[s]) for s in sigs],
                              scaling)
        self.signals = [s for f in self.feeds.values() for s in f.sigs]
        self._full: dict[str, np.ndarray] = {}  # joint-named field → present in every message so far
        #: the topics the chunk being read goes to (None: all; :meth:`order`)
        self.feeding: set[str] | None = None

    def batches(self, fh: BinaryIO, summary: Any, acc: Any) -> Iterator[dict[str, np.ndarray]]:
        from bgfdi_cli.logs.mcap.reader import indexed_chunks

        t = self.al.t
        n = t.shape[0]
        u0 = 0
        for ci, records in indexed_chunks(fh, summary, self.order(summary)):
            cancel.checkpoint()  # Ctrl-C stops the decoding between chunks
            if isinstance(records, BaseException):
                raise StreamUnsupported(f"damaged chunk at byte {ci.chunk_start_offset}")
            acc.add_chunk(records, self.feeding)
            del records
            for topic in self.fields:
                if not acc.times[topic]:
                    continue
                present = np.concatenate(acc.present[topic])
                full = present.all(axis=0)
                self._full[topic] = full if topic not in self._full else self._full[topic] & full
                feed = self.feeds.get(topic)
                table = np.concatenate(acc.values[topic]) if len(acc.values[topic]) > 1 else acc.values[topic][0]
                # the rows are those whose times pass 0 read (a file changed, or message indexes
                # that disagree with their chunks, are read whole)
                ns = self.time_of(topic, np.concatenate(acc.times[topic]), table, present)
                if feed is None or not np.array_equal((ns - self.t0) / 1e9,
                                                      feed.src.time[feed.read:feed.read + ns.shape[0]]):
                    raise StreamUnsupported(f"the chunks' messages on {topic} are not those their index or an "
                                            "earlier read gave")
                feed.add(table)
                acc.times[topic].clear()
                acc.values[topic].clear()
                acc.present[topic].clear()
            u1 = min(f.ready(t) for f in self.feeds.values())
            if u1 - u0 >= _block_feed.BATCH_ROWS or (u1 == n and u1 > u0):
                yield self._take(u0, u1)
                u0 = u1
        if u0 < n:
            raise StreamUnsupported("the chunks changed between passes")

    def order(self, summary: Any) -> Iterator[Any]:
        """The chunk indexes in the order to read them (module docstring), each chosen when the
        previous one has been fed: the next chunk of the topic that holds the time base back. Its
        messages go to the topics whose next chunk it is (:attr:`feeding`); a chunk that also
        holds the later messages of a topic read ahead (the chunk where one topic ends and the
        next begins, in a file written topic after topic) is decoded again for that topic when it
        gets there. Chunks without any mapped topic are skipped; without message index records
        (which say what a chunk holds), every chunk is read once, in file order."""
        from collections import deque

        chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        self.feeding = None
        if any(not ci.message_index_offsets for ci in chunks):
            yield from chunks
            return
        chan = {c.id: c.topic for c in summary.channels.values()}
        holds = [{chan.get(c) for c in ci.message_index_offsets} & set(self.fields) for ci in chunks]
        queue = {topic: deque(k for k, h in enumerate(holds) if topic in h) for topic in self.fields}
        t = self.al.t
        while left := [topic for topic, q in queue.items() if q]:
            lag = min(left, key=lambda topic: self.feeds[topic].ready(t) if topic in self.feeds else -1)
            k = queue[lag][0]
            self.feeding = {topic for topic in holds[k] if queue[topic] and queue[topic][0] == k}
            for topic in self.feeding:
                queue[topic].popleft()
            yield chunks[k]

    def _take(self, u0: int, u1: int) -> dict[str, np.ndarray]:
        return take_rows(self.feeds, self.al.t, u0, u1)

    def seen(self, acc: Any) -> dict[str, set[str]]:
        """Topic → the fields with a value somewhere, as the reader's streams hold them; a field
        named by joint that some messages lack (several streams on one topic) is read whole."""
        from bgfdi_cli.logs.mcap.streams import _joints

        out: dict[str, set[str]] = {}
        for topic, fields in self.fields.items():
            seen = acc.seen[topic]
            full = self._full.get(topic)
            for j, f in enumerate(fields):
                if f in seen and _joints(f) and full is not None and not full[j]:
                    raise StreamUnsupported(f"topic {topic}: field {f} is not in every message "
                                            f"(one stream per set of joints is read whole)")
            out[topic] = set(seen)
        return out



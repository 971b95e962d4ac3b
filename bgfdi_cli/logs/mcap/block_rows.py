"""An MCAP log's decoded chunks onto the time base, in batches (:mod:`.blocks`' first pass).

Each topic is one source of :mod:`~bgfdi_cli.logs._block_feed`: its rows arrive chunk by chunk in
file order, and go onto the time base as that module puts them.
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

    def batches(self, fh: BinaryIO, summary: Any, acc: Any) -> Iterator[dict[str, np.ndarray]]:
        from bgfdi_cli.logs.mcap.reader import indexed_chunks

        t = self.al.t
        n = t.shape[0]
        u0 = 0
        for ci, records in indexed_chunks(fh, summary):
            cancel.checkpoint()  # Ctrl-C stops the decoding between chunks
            if isinstance(records, BaseException):
                raise StreamUnsupported(f"damaged chunk at byte {ci.chunk_start_offset}")
            acc.add_chunk(records)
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



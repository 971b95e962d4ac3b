"""An MCAP log's decoded chunks onto the time base, in batches (:mod:`.blocks`' first pass), and
the temporary file that keeps the batches for the second.

Each topic's rows arrive chunk by chunk in time order; a row of the time base is put out once the
rows of every topic it reads are there: a topic taken as it is (the loader's ``_same_time``) at
its own index, an interpolated one through the two samples that bracket it — ``np.interp`` on
those samples, by the path the whole-log call takes (``_blocks._interp``), is the whole-log value.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterator, Mapping
from typing import IO, Any, BinaryIO

import numpy as np

from bgfdi_cli import cancel
from bgfdi_cli.logs._assemble import Alignment, RawSource
from bgfdi_cli.logs._block_plan import StreamUnsupported

#: rows of the time base per batch of the first pass (and of the temporary file)
BATCH_ROWS = 1 << 16


class _Feed:
    """One topic's rows on their way to the time base: the decoded values read so far (from
    source row ``b0`` on), and how the loader aligns them (``out`` None: taken as they are)."""

    def __init__(self, src: RawSource, sigs: list[str], out: np.ndarray | None, offset: int,
                 columns: list[int], scaling: Mapping) -> None:
        self.src, self.sigs, self.out, self.offset = src, sigs, out, offset
        self.columns = columns  # the column of each signal in the topic's decoded table
        self.scaling = [scaling.get(s) for s in sigs]
        self.parts: list[np.ndarray] = []  # (m, len(sigs)) decoded, scaled
        self.b0 = 0  # source row of the first buffered row
        self.read = 0  # source rows read

    def add(self, table: np.ndarray) -> None:
        from bgfdi_cli.logs._scaling import to_si

        part = table[:, self.columns]
        for j, sc in enumerate(self.scaling):
            if sc is not None:
                part[:, j] = to_si(part[:, j], self.sigs[j], sc.unit, sc.scale, sc.offset)
        self.parts.append(part)
        self.read += part.shape[0]

    def ready(self, t: np.ndarray) -> int:
        """Rows of the time base whose values this topic's rows read so far give."""
        m = self.src.time.shape[0]
        if self.out is None:
            return max(0, min(t.shape[0], self.read - self.offset))
        if self.read == m:
            return t.shape[0]
        # np.interp at x reads the samples bracketing it: both read while x < the last one read
        return 0 if self.read == 0 else int(np.searchsorted(t, self.src.time[self.read - 1], side="left"))

    def take(self, t: np.ndarray, u0: int, u1: int) -> list[np.ndarray]:
        """The values of rows [u0, u1) of the time base, one array per signal."""
        from bgfdi_cli.logs._blocks import _interp

        buf = np.concatenate(self.parts) if len(self.parts) > 1 else self.parts[0]
        self.parts = [buf]
        if self.out is None:
            a = u0 + self.offset - self.b0
            vals = [np.ascontiguousarray(buf[a:a + u1 - u0, j]) for j in range(len(self.sigs))]
            drop = u1 + self.offset
        else:
            x = t[u0:u1]
            xp = self.src.time
            j0 = max(0, int(np.searchsorted(xp, x[0], side="right")) - 1)
            j1 = min(xp.shape[0], int(np.searchsorted(xp, x[-1], side="left")) + 1)
            slopes = xp.shape[0] <= t.shape[0]  # as the whole log's np.interp(t, src.time, v)
            out = self.out[u0:u1]
            vals = []
            for j in range(len(self.sigs)):
                v = _interp(x, xp[j0:j1], np.ascontiguousarray(buf[j0 - self.b0:j1 - self.b0, j]), slopes)
                v[out] = np.nan
                vals.append(v)
            drop = max(0, int(np.searchsorted(xp, t[u1], side="right")) - 1) if u1 < t.shape[0] else self.read
        drop = min(max(drop, self.b0), self.read)
        self.parts = [buf[drop - self.b0:]]
        self.b0 = drop
        return vals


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
        self.feeds: dict[str, _Feed] = {}
        for src, sigs, out in al.feeds:
            fld = dict(by_topic[src.name])
            offset = int(np.argmax(al.keep)) if src is al.base and al.keep is not None else 0
            self.feeds[src.name] = _Feed(src, sigs, out, offset, [fields[src.name].index(fld[s]) for s in sigs],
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
            if u1 - u0 >= BATCH_ROWS or (u1 == n and u1 > u0):
                yield self._take(u0, u1)
                u0 = u1
        if u0 < n:
            raise StreamUnsupported("the chunks changed between passes")

    def _take(self, u0: int, u1: int) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for f in self.feeds.values():
            out.update(zip(f.sigs, f.take(self.al.t, u0, u1), strict=True))
        return out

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


class RowFile:
    """Pass 1's batches in an unlinked temporary file (``$TMPDIR``), read back in pass 2."""

    def __init__(self) -> None:
        self._fh: IO[bytes] = tempfile.TemporaryFile(prefix="bgfdi-rows-")
        self._index: list[tuple[int, int]] = []  # (byte offset, rows) per batch
        self._names: list[str] = []
        self._end = 0

    def tee(self, batches: Iterator[dict[str, np.ndarray]]) -> Iterator[dict[str, np.ndarray]]:
        for b in batches:
            if not self._names:
                self._names = list(b)
            m = next(iter(b.values())).shape[0]
            for s in self._names:  # signal after signal: the (signals, m) block the reader reads
                self._fh.write(memoryview(np.ascontiguousarray(b[s], dtype=np.float64)).cast("B"))
            self._index.append((self._end, m))
            self._end += 8 * m * len(self._names)
            yield b
        self._fh.flush()

    def reader(self, names: list[str]) -> Any:
        """A callable giving the batches again (only the signals ``names``); it keeps the file
        open (and so alive) as long as it lives."""
        cols = [self._names.index(s) for s in names]
        k = len(self._names)
        fh, index = self._fh, self._index

        def batches() -> Iterator[dict[str, np.ndarray]]:
            for off, m in index:
                block = np.empty((k, m))
                view = memoryview(block).cast("B")
                fh.seek(off)
                got = 0
                while got < block.nbytes:
                    k_read = fh.readinto(view[got:])
                    if not k_read:
                        raise StreamUnsupported("the temporary file of the decoded rows was cut short")
                    got += k_read
                yield {s: block[j] for s, j in zip(names, cols, strict=True)}

        return batches

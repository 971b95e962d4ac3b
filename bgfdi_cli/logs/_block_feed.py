"""Sources read piece by piece onto a log's time base, in batches, and the temporary file that
keeps the batches for the block reader's second pass (:mod:`._blocks`).

A log with several sources at their own times (MCAP topics, MDF channel groups, CAN messages) is
aligned by the loader (:func:`~bgfdi_cli.logs._assemble.align`) from the sources' time stamps
alone; each source's values then arrive piece by piece, in time order. A row of the time base is put out once the rows
of every source it reads are there: a source taken as it is (the loader's ``_same_time``) at its
own index, an interpolated one through the two samples that bracket it — ``np.interp`` on those
samples, by the path the whole-log call takes (``_blocks._interp``), is the whole-log value.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterator, Mapping
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from bgfdi_cli import cancel
from bgfdi_cli.config import ProcessingConfig
from bgfdi_cli.logs._assemble import Alignment, RawLog, RawSource
from bgfdi_cli.logs._block_plan import StreamUnsupported

if TYPE_CHECKING:
    from bgfdi_cli.logs._blocks import BlockedLog

#: rows of the time base per batch of the first pass (and of the temporary file)
BATCH_ROWS = 1 << 16


class Feed:
    """One source's rows on their way to the time base: the decoded values read so far (from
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
        """Rows of the time base whose values this source's rows read so far give."""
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


def feeds_of(al: Alignment, columns: Callable[[str, list[str]], list[int]], scaling: Mapping) -> dict[str, Feed]:
    """Source name → its :class:`Feed`, for the sources an alignment reads; ``columns(name,
    signals)``: the column of each signal in the tables that source's pieces come as."""
    feeds: dict[str, Feed] = {}
    for src, sigs, out in al.feeds:
        offset = int(np.argmax(al.keep)) if src is al.base and al.keep is not None else 0
        feeds[src.name] = Feed(src, sigs, out, offset, columns(src.name, sigs), scaling)
    return feeds


def take_rows(feeds: Mapping[str, Feed], t: np.ndarray, u0: int, u1: int) -> dict[str, np.ndarray]:
    """Rows [u0, u1) of the time base ``t``: signal → values, from every feed."""
    out: dict[str, np.ndarray] = {}
    for f in feeds.values():
        out.update(zip(f.sigs, f.take(t, u0, u1), strict=True))
    return out


def rows_by_lag(feeds: Mapping[str, Feed], t: np.ndarray, piece: Callable[[str, Feed], np.ndarray],
                what: str) -> Iterator[dict[str, np.ndarray]]:
    """The rows of the time base ``t`` in batches of :data:`BATCH_ROWS`, the sources' values given
    to their feeds in the order the output needs them: the feed that holds it back gets its next
    piece (``piece(name, feed)``: the table of its rows from ``feed.read`` on), so that sources at
    different rates advance together. ``what`` names the sources in the error raised when they
    end before the time base."""
    n = t.shape[0]
    u0 = 0
    while u0 < n:
        cancel.checkpoint()  # Ctrl-C stops the reading between pieces
        ready = {name: f.ready(t) for name, f in feeds.items()}
        u1 = min(ready.values())
        if u1 - u0 >= BATCH_ROWS or u1 == n:
            yield take_rows(feeds, t, u0, u1)
            u0 = u1
            continue
        lag = min((name for name, f in feeds.items() if f.read < f.src.time.shape[0]),
                  key=ready.__getitem__, default=None)
        if lag is None:
            raise StreamUnsupported(f"the {what} end before the time base")
        feeds[lag].add(piece(lag, feeds[lag]))


def plan_of_feeds(path: str, fmt: str, raw: RawLog, al: Alignment, feeds: Mapping[str, Feed],
                  batches: Iterator[dict[str, np.ndarray]], proc: ProcessingConfig) -> BlockedLog:
    """The block reader's first pass on ``batches`` (the feeds' rows on the time base of ``al``,
    kept in a :class:`RowFile` for the second pass) and the whole log's decisions on it
    (:func:`~._block_plan.assemble_plan`, ``raw``: the sources with their time stamps, the
    reader's notes and warnings, as they stand once the batches are read): the
    :class:`~._blocks.BlockedLog`."""
    from bgfdi_cli.logs._block_plan import _pass1, assemble_plan
    from bgfdi_cli.logs._blocks import BlockedLog

    cols = {s: s for f in feeds.values() for s in f.sigs}
    spill = RowFile()
    try:
        _, nonfinite, count, anchors, n = _pass1(path, fmt, [], cols, {}, 0, batches=spill.tee(batches))
    except OSError as exc:
        raise StreamUnsupported(f"writing the rows to the temporary folder failed ({exc})") from None
    if n != al.t.shape[0]:
        raise StreamUnsupported("the sources changed between passes")
    plan = assemble_plan(path, fmt, cols, al.t, nonfinite, count, anchors, raw, proc, "")
    blocked = BlockedLog(path, fmt, [], plan.columns, al.t, plan.fills, plan.valid, plan.vehicle_bad,
                         plan.vehicle, plan.masked, plan.provenance, {}, 0, plan.grid)
    blocked._source_batches = spill.reader(list(plan.columns))
    return blocked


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

"""MDF 4 / 3 logs in blocks (:mod:`._blocks`): each channel group read a range of records at a time.

asammdf gives a range of a group's records as one fragment of its data blocks (the fragments
its own ``iter_get`` reads; ``select`` and ``get`` with ``record_offset`` read the whole group to
cut the range out of it), and decodes the master and each channel from that fragment, so a long
log is never held whole:

0. each mapped group's master time (8 bytes a record), read range by range, and, from its first
   record, each channel's unit and kind; from these alone the loader's decisions on the sources
   (:func:`~bgfdi_cli.logs._assemble.align`: the time base, its trimming, which groups are
   interpolated), as the whole-log reader (:func:`~bgfdi_cli.logs._mdf.read_mdf_raw`) makes them;
1. the groups' records, range after range, the group that holds the time base back read next
   (groups at different rates advance together), put onto the time base by
   :mod:`._block_feed`, in batches that go to the block reader's first pass and to an unlinked
   temporary file, which the second pass reads back.

CAN bus logging in an MDF4 file (decoded with a DBC) is read by :mod:`._blocks_can`. Any problem the whole-log
reader reports (a channel of text, a master time that does not increase, an unknown unit)
raises :class:`StreamUnsupported`, so that the whole-log reader reports it; so does an asammdf
without the fragment reader (its ``_load_data``, not public: the versions the project pins).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bgfdi_cli import cancel
from bgfdi_cli.config import SignalMap, VehicleConfig
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._block_plan import StreamUnsupported

if TYPE_CHECKING:
    from bgfdi_cli.logs._blocks import BlockedLog

#: records of a channel group read at a time
RECORDS = 1 << 17
_EMPTY = np.empty(0)


def mdf_samples(path: str, smap: SignalMap) -> int | None:
    """Records of the channel group that holds ``voltage_fl``, from the file's block headers (None
    when the file or the channel cannot be found so: the whole-log reader decides)."""
    from bgfdi_cli.logs._mdf import _open, _quiet, mapped

    try:
        with _quiet():
            mdf = _open(path)
            try:
                _, _, where, _ = mapped(mdf, smap.mdf, path)
                return int(mdf.groups[where["voltage_fl"][0]].channel_group.cycles_nr)  # type: ignore[attr-defined]
            finally:
                mdf.close()  # type: ignore[attr-defined]
    except Exception:  # noqa: BLE001 - no usable header: the whole-log reader reports it
        return None


def plan_mdf(path: str, fmt: str, cfg: VehicleConfig, smap: SignalMap) -> BlockedLog:
    """Passes 0 and 1 over an MDF log (module docstring): its :class:`~._blocks.BlockedLog`."""
    from bgfdi_cli.logs._block_plan import with_digest
    from bgfdi_cli.logs._mdf import _open, _quiet

    if not Path(path).is_file():
        raise LogError("no such file" if not Path(path).exists() else "not a file", path)

    def plan() -> BlockedLog:
        # the file read through a file object: asammdf maps a file it opens itself into memory,
        # and every page read would count in the process's resident memory
        with _quiet(), open(path, "rb") as stream:
            try:
                mdf = _open(path, stream)
            except LogError as exc:
                raise StreamUnsupported(f"{exc} (reported by the whole-log reader)") from None
            try:
                return _plan(mdf, path, fmt, cfg, smap)
            except StreamUnsupported:
                raise
            except LogError as exc:
                raise StreamUnsupported(f"{exc} (reported by the whole-log reader)") from None
            except Exception as exc:  # noqa: BLE001 - damaged blocks: the whole-log reader reports them
                raise StreamUnsupported(f"the file needs the whole-log reader ({type(exc).__name__}: {exc})") from None
            finally:
                mdf.close()  # type: ignore[attr-defined]

    return with_digest(path, plan)


def _plan(mdf: Any, path: str, fmt: str, cfg: VehicleConfig, smap: SignalMap) -> BlockedLog:
    from bgfdi_cli.logs._assemble import RawLog, RawSource, align
    from bgfdi_cli.logs._block_feed import RowFile, feeds_of
    from bgfdi_cli.logs._block_plan import _pass1, assemble_plan
    from bgfdi_cli.logs._blocks import BlockedLog
    from bgfdi_cli.logs._mdf import _start_ns, channel_unit, check_master, mapped, numbers, reader_notes
    from bgfdi_cli.logs._scaling import describe
    from bgfdi_cli.units import si_unit

    proc = cfg.processing
    tspec = smap.time.get("mdf")
    scaling = smap.scaling.get("mdf", {})
    wanted, expected, where, by_group = mapped(mdf, smap.mdf, path)
    groups: list[_Group] = []
    done: list[str] = []
    for g in sorted(by_group):
        grp = _Group(mdf, g, [(s, wanted[s].channel, where[s][1]) for s in by_group[g]], scaling, path)
        first = mdf.select([(ch, g, i) for _, ch, i in grp.channels], record_offset=0, record_count=1)
        t = grp.master()
        for (s, _, _), sg in zip(grp.channels, first, strict=True):
            numbers(sg.name, g, s, np.asarray(sg.samples), min(1, t.shape[0]), path)
            grp.units.append(unit := channel_unit(s, sg.unit, scaling))
            grp.names.append(sg.name)
            if (unit is not None and unit != si_unit(s)) or s in scaling:
                done.append(describe(s, unit, scaling.get(s)))
        check_master(t, g, path)
        grp.time = t
        groups.append(grp)
    notes, start_ns = reader_notes(done, _start_ns(mdf), tspec.epoch if tspec else None)
    raw = RawLog(path=path, sha256="", format=fmt,
                 sources=[RawSource(f"group {grp.g}", grp.time, dict.fromkeys(grp.sigs, _EMPTY)) for grp in groups],
                 expected=expected, notes=notes, start_ns=start_ns)
    al = align(raw, proc)
    raw.notes = al.notes
    feeds = feeds_of(al, lambda name, sigs: [by_name(groups, name).sigs.index(s) for s in sigs], {})
    spill = RowFile()
    try:
        _, nonfinite, count, anchors, n = _pass1(
            path, fmt, [], {s: s for f in feeds.values() for s in f.sigs}, {}, 0,
            batches=spill.tee(_rows(al, feeds, {f"group {grp.g}": grp for grp in groups})))
    except OSError as exc:
        raise StreamUnsupported(f"writing the rows to the temporary folder failed ({exc})") from None
    if n != al.t.shape[0]:
        raise StreamUnsupported("the channel groups changed between passes")
    from bgfdi_cli.logs._mdf import invalid_warnings

    raw.warnings = invalid_warnings({s: k for grp in groups for s, k in zip(grp.sigs, grp.invalid, strict=True)})
    cols = {s: s for f in feeds.values() for s in f.sigs}
    plan = assemble_plan(path, fmt, cols, al.t, nonfinite, count, anchors, raw, proc, "")
    blocked = BlockedLog(path, fmt, [], plan.columns, al.t, plan.fills, plan.valid, plan.vehicle_bad,
                         plan.vehicle, plan.masked, plan.provenance, {}, 0, plan.grid)
    blocked._source_batches = spill.reader(list(plan.columns))
    return blocked


class _Group:
    """One channel group's mapped channels, read a range of records at a time in SI."""

    def __init__(self, mdf: Any, g: int, channels: list[tuple[str, str, int]], scaling: Mapping,
                 path: str) -> None:
        self.mdf, self.g, self.channels, self.scaling, self.path = mdf, g, channels, scaling, path
        self.sigs = [s for s, _, _ in channels]
        self.units: list[str | None] = []
        self.names: list[str] = []
        self.invalid = [0] * len(channels)  # samples the file marks invalid, per channel, so far
        self.time = _EMPTY

    def fragments(self, offset: int, count: int) -> Iterator[Any]:
        """asammdf's fragments of records [offset, offset + count) of the group."""
        load = getattr(self.mdf._mdf, "_load_data", None)
        if load is None:
            raise StreamUnsupported("this asammdf reads no range of records by itself")
        yield from load(self.mdf.groups[self.g], record_offset=offset, record_count=count)

    def master(self) -> np.ndarray:
        """The group's master time [s], read a range of records at a time."""
        n = int(self.mdf.groups[self.g].channel_group.cycles_nr)
        parts = [np.asarray(self.mdf._mdf.get_master(self.g, data=f), dtype=np.float64)
                 for off in range(0, n, RECORDS) for f in self.fragments(off, RECORDS)]
        return np.concatenate(parts) if parts else _EMPTY

    def table(self, offset: int) -> np.ndarray:
        """Records [offset, offset + :data:`RECORDS`) as a (m, channels) table in SI, their
        timestamps checked against the master pass 0 read."""
        from bgfdi_cli.logs._mdf import invalid, numbers, si_values

        parts = []
        at = offset
        for f in self.fragments(offset, RECORDS):
            ts = np.asarray(self.mdf._mdf.get_master(self.g, data=f), dtype=np.float64)
            m = ts.shape[0]
            if m == 0 or not np.array_equal(ts, self.time[at:at + m]):
                raise StreamUnsupported(f"channel group {self.g}: the records read are not those of its master time")
            out = np.empty((m, len(self.channels)))
            for j, (s, _, i) in enumerate(self.channels):
                got, bits = self.mdf.get(group=self.g, index=i, data=f, samples_only=True,
                                         ignore_invalidation_bits=True)
                v = np.asarray(got)
                numbers(self.names[j], self.g, s, v, m, self.path)
                out[:, j] = si_values(self.names[j], self.g, s, v, self.units[j], self.scaling, self.path)
                self.invalid[j] += invalid(out[:, j], bits)
            parts.append(out)
            at += m
        if not parts:
            raise StreamUnsupported(f"channel group {self.g}: no records from {offset} on")
        return np.concatenate(parts) if len(parts) > 1 else parts[0]


def by_name(groups: list[_Group], name: str) -> _Group:
    return next(grp for grp in groups if f"group {grp.g}" == name)


def _rows(al: Any, feeds: Mapping[str, Any], groups: Mapping[str, _Group]) -> Iterator[dict[str, np.ndarray]]:
    """Pass 1's batches on the time base: the group that holds the output back is read next."""
    from bgfdi_cli.logs import _block_feed
    from bgfdi_cli.logs._block_feed import take_rows

    t = al.t
    n = t.shape[0]
    u0 = 0
    while u0 < n:
        cancel.checkpoint()  # Ctrl-C stops the reading between ranges of records
        ready = {name: f.ready(t) for name, f in feeds.items()}
        u1 = min(ready.values())
        if u1 - u0 >= _block_feed.BATCH_ROWS or u1 == n:
            yield take_rows(feeds, t, u0, u1)
            u0 = u1
            continue
        lag = min((name for name, f in feeds.items() if f.read < f.src.time.shape[0]),
                  key=lambda name: ready[name], default=None)
        if lag is None:
            raise StreamUnsupported("the channel groups end before the time base")
        f = feeds[lag]
        f.add(groups[lag].table(f.read))

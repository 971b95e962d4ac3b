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
    from bgfdi_cli.logs._block_feed import feeds_of, plan_of_feeds, rows_by_lag
    from bgfdi_cli.logs._mdf import (
        _start_ns,
        channel_unit,
        check_master,
        invalid_warnings,
        mapped,
        numbers,
        reader_notes,
    )
    from bgfdi_cli.logs._scaling import describe
    from bgfdi_cli.units import si_unit

    tspec = smap.time.get("mdf")
    scaling = smap.scaling.get("mdf", {})
    wanted, expected, where, by_group = mapped(mdf, smap.mdf, path)
    groups: dict[str, _Group] = {}
    done: list[str] = []
    for g in sorted(by_group):
        grp = _Group(mdf, g, [(s, wanted[s].channel, where[s][1]) for s in by_group[g]], scaling, path)
        t = grp.master()
        check_master(t, g, path)
        first = next(grp.fragments(0, 1))  # the first record: each channel's name, unit and kind
        for s, _, i in grp.channels:
            sg = mdf.get(group=g, index=i, data=first, ignore_invalidation_bits=True)
            numbers(sg.name, g, s, np.asarray(sg.samples), 1, path)
            grp.units.append(unit := channel_unit(s, sg.unit, scaling))
            grp.names.append(sg.name)
            if (unit is not None and unit != si_unit(s)) or s in scaling:
                done.append(describe(s, unit, scaling.get(s)))
        grp.time = t
        groups[f"group {g}"] = grp
    notes, start_ns = reader_notes(done, _start_ns(mdf), tspec.epoch if tspec else None)
    raw = RawLog(path=path, sha256="", format=fmt,
                 sources=[RawSource(name, grp.time, dict.fromkeys(grp.sigs, _EMPTY)) for name, grp in groups.items()],
                 expected=expected, notes=notes, start_ns=start_ns)
    al = align(raw, cfg.processing)
    raw.notes = al.notes
    feeds = feeds_of(al, lambda name, sigs: [groups[name].sigs.index(s) for s in sigs], {})

    def batches() -> Iterator[dict[str, np.ndarray]]:
        yield from rows_by_lag(feeds, al.t, lambda name, f: groups[name].table(f.read), "channel groups")
        raw.warnings = invalid_warnings({s: k for grp in groups.values()
                                         for s, k in zip(grp.sigs, grp.invalid, strict=True)})

    return plan_of_feeds(path, fmt, raw, al, feeds, batches(), cfg.processing)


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

"""CAN logs in blocks (:mod:`._blocks`): BLF, ASC, TRC and CAN bus logging in MDF4, decoded with
a DBC, read once with python-can (:class:`~._canframes.CanFrames`), never held whole.

0. the frames of every mapped (arbitration id, channel): their time stamps and payload lengths
   (9 bytes a frame) kept, their payloads (cut or padded to the DBC's length) written to an
   unlinked temporary file (``$TMPDIR``), a multiplexed message's multiplexer value decoded a few
   thousand frames at a time: from these alone the whole-log reader's decisions
   (:func:`~._can.read_can_raw`: the sources, the frames shorter than the DBC dropped, the
   multiplexer's selection, the frames in time order, the frames of one time stamp, the epoch
   rebased and rounded to 1 µs, its notes and warnings, the reader's own warnings) and the
   loader's (:func:`~bgfdi_cli.logs._assemble.align`); then each source keeps its time stamps and
   which of its message's frames it reads, in time order (4 bytes a frame);
1. each source's payloads read back from that file a few thousand frames at a time, the source
   that holds the time base back next, decoded with :func:`~._candecode.physical` (as the
   whole-log reader decodes all of them), the first and last frame of each source checked
   against cantools as it checks them; the values put onto the time base by :mod:`._block_feed`,
   in batches that go to the block reader's first pass and to an unlinked temporary file, which
   the second pass reads back.

Any problem the whole-log reader reports (the map, the DBC, a unit, a damaged file it cannot
read) raises :class:`StreamUnsupported`, so that the whole-log reader reports it.
"""

from __future__ import annotations

from array import array
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bgfdi_cli import cancel
from bgfdi_cli.config import SignalMap, VehicleConfig
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._block_plan import StreamUnsupported

if TYPE_CHECKING:
    from bgfdi_cli.logs._blocks import BlockedLog

#: frames of one message whose payloads are decoded at a time
FRAMES = 1 << 12
#: frames read between two looks at Ctrl-C
_CHECK = 1 << 14
_EMPTY = np.empty(0)


def is_can(fmt: str, smap: SignalMap) -> bool:
    """Whether the log is read as CAN frames decoded with the DBC (as ``logs._read_raw`` decides:
    a BLF, ASC or TRC, or an MF4 with ``[signals.can]`` and no ``[signals.mdf]``)."""
    from bgfdi_cli.logs._formats import FORMAT_KINDS

    return FORMAT_KINDS.get(fmt) == "can" or (
        fmt == "mf4" and not smap.mdf and smap.can is not None and bool(smap.can.signals))


def can_bytes(path: str, fmt: str) -> int:
    """The size :func:`~._blocks.open_log` compares with ``STREAM_MIN_CAN_BYTES``: the file's in
    bytes of a BLF holding as many frames (python-can's writers, the tests' drive: a BLF 11 bytes a
    frame, an MF4 4.6, an ASC 62, a TRC 73; so an MF4 counts twice its size, an ASC or TRC a fifth);
    0 when the file cannot be read (the whole-log reader names the problem)."""
    try:
        size = Path(path).stat().st_size
    except OSError:
        return 0
    return {"mf4": 2 * size, "asc": size // 5, "trc": size // 5}.get(fmt, size)


class _Frames:
    """Pass 0's record of the frames of one (arbitration id, channel): times, lengths, multiplexer
    values, and the payloads (``length`` bytes each) in a temporary file."""

    def __init__(self, length: int, muxes: list[Any]) -> None:
        import tempfile

        self.length = length
        self.muxes = muxes  # the multiplexer signals the map's signals of this message select on
        self.times = array("d")
        self.lens = array("B")
        self.pending: list[bytes] = []
        self.mux: dict[str, list[np.ndarray]] = {s.name: [] for s in muxes}
        self.file = tempfile.TemporaryFile(prefix="bgfdi-can-")

    def flush(self) -> None:
        """The pending frames' payloads to the file, their multiplexer values (of the frames at
        least the DBC's length long) decoded."""
        from bgfdi_cli.logs._can import _matrix
        from bgfdi_cli.logs._candecode import physical

        if not self.pending:
            return
        n = self.length
        self.file.write(b"".join(p[:n].ljust(n, b"\0") for p in self.pending))
        if self.muxes:
            data, _ = _matrix(self.pending, n)
            for s in self.muxes:
                self.mux[s.name].append(physical(data, s))
        self.pending = []

    def payloads(self, rows: np.ndarray) -> np.ndarray:
        """The payloads of frames ``rows`` (sorted or nearly), (len(rows), length) uint8: the span of
        the file they lie in read, or, for frames far apart in it, the file mapped."""
        n = self.length
        lo, hi = int(rows.min()), int(rows.max()) + 1
        self.file.flush()
        if hi - lo <= 64 * rows.shape[0]:
            self.file.seek(lo * n)
            span = np.fromfile(self.file, dtype=np.uint8, count=(hi - lo) * n).reshape(-1, n)
            return span[rows - lo]
        return np.asarray(np.memmap(self.file, dtype=np.uint8, mode="r", shape=(len(self.lens), n))[rows])


class _Source:
    """One source of the log: the frames of its message it reads (in time order), how its signals
    are decoded."""

    def __init__(self, name: str, key: tuple[int, str], msg: Any, sigs: list[str], dbc: list[Any],
                 units: list[tuple], rows: np.ndarray, check: tuple[int, int]) -> None:
        self.name, self.key, self.msg, self.sigs, self.dbc, self.units = name, key, msg, sigs, dbc, units
        self.rows = rows  # the message's frames it reads, in time order
        self.check = check  # the frames cantools checks (the first and last before the epoch's rounding)


def plan_can(path: str, fmt: str, cfg: VehicleConfig, smap: SignalMap) -> BlockedLog:
    """Passes 0 and 1 over a CAN log (module docstring): its :class:`~._blocks.BlockedLog`."""
    from bgfdi_cli.logs._block_plan import with_digest

    if not Path(path).is_file():
        raise LogError("no such file" if not Path(path).exists() else "not a file", path)

    def plan() -> BlockedLog:
        try:
            return _plan(path, fmt, cfg, smap)
        except (LogError, ValueError) as exc:  # ValueError: a DBC signal beyond its frame (cantools lets it be)
            raise StreamUnsupported(f"{exc} (reported by the whole-log reader)") from None

    return with_digest(path, plan)


def _pass0(path: str, ids: Mapping[int, tuple[int, list[Any]]]) -> tuple[Any, dict[tuple[int, str], _Frames]]:
    """The frames' time stamps, lengths and multiplexer values per mapped (id, channel)."""
    from bgfdi_cli.logs._canframes import CanFrames

    reader = CanFrames(path)
    keys: dict[tuple[int, str], _Frames] = {}
    k = 0
    for msg in reader:
        k += 1
        if k % _CHECK == 0:
            cancel.checkpoint()  # Ctrl-C stops the reading between frames
        i = msg.arbitration_id
        if i not in ids:
            continue
        key = (i, "" if msg.channel is None else str(msg.channel))
        rec = keys.get(key)
        if rec is None:
            rec = keys[key] = _Frames(*ids[i])
        rec.times.append(msg.timestamp)
        rec.lens.append(len(msg.data))
        rec.pending.append(bytes(msg.data))
        if len(rec.pending) >= FRAMES:
            rec.flush()
    for rec in keys.values():
        rec.flush()
    return reader, keys


def _plan(path: str, fmt: str, cfg: VehicleConfig, smap: SignalMap) -> BlockedLog:
    from bgfdi_cli.logs._assemble import RawLog, RawSource, align
    from bgfdi_cli.logs._block_feed import feeds_of, plan_of_feeds, rows_by_lag
    from bgfdi_cli.logs._can import can_groups, dbc_messages, rebase, signal_unit, source_name, too_short
    from bgfdi_cli.logs._scaling import describe
    from bgfdi_cli.units import si_unit, to_si

    can_map = smap.can
    scaling = smap.scaling.get("can", {})
    db, msgs = dbc_messages(can_map, path)
    assert can_map is not None  # dbc_messages said so
    ids: dict[int, tuple[int, list[Any]]] = {}
    for s, e in can_map.signals.items():
        m = msgs[s]
        _, muxes = ids.setdefault(m.frame_id, (m.length, []))  # type: ignore[attr-defined]
        mux = m.get_signal_by_name(e.signal).multiplexer_signal  # type: ignore[attr-defined]
        if mux is not None and mux not in [x.name for x in muxes]:
            muxes.append(m.get_signal_by_name(mux))  # type: ignore[attr-defined]
    reader, keys = _pass0(path, ids)
    expected = {s: f"{e.message}.{e.signal}" for s, e in can_map.signals.items()}
    notes: list[str] = []
    warnings: list[str] = []
    done: list[str] = []
    sources: list[RawSource] = []
    plans: list[_Source] = []
    groups = can_groups(can_map, msgs, keys, path)
    for (mname, chan, mux_sig, mux_ids), sigs in groups.items():
        m = db.get_message_by_name(mname)  # type: ignore[attr-defined]
        rec = keys[(m.frame_id, chan)]
        lens = np.frombuffer(rec.lens, dtype=np.uint8)
        ok = lens >= m.length
        idx = np.flatnonzero(ok)
        t = np.frombuffer(rec.times, dtype=np.float64)[idx]
        if idx.shape[0] < ok.shape[0]:
            why = too_short(m.length, ok.shape[0] - idx.shape[0], set(np.unique(lens[~ok]).tolist()))
            warnings.append(f"{mname}: {why}")
            if idx.shape[0] == 0:
                for s in sigs:
                    expected[s] += f": all its {why}"
        if mux_sig is not None:
            sel = np.isin(np.concatenate(rec.mux[mux_sig]) if rec.mux[mux_sig] else _EMPTY, mux_ids)
            idx, t = idx[sel], t[sel]
        if t.shape[0] == 0:
            continue
        name = source_name(mname, chan, mux_ids)
        order = np.argsort(t, kind="stable")  # as the whole-log reader sorts them
        t, idx = t[order], idx[order]
        keep = np.concatenate((np.diff(t) > 0, [True]))  # frames with one timestamp: the last kept
        if not keep.all():
            warnings.append(f"{mname}: {int(np.count_nonzero(~keep))} frames with the timestamp of the "
                            "next one dropped")
            t, idx = t[keep], idx[keep]
        dbc = [m.get_signal_by_name(can_map.signals[s].signal) for s in sigs]
        units = []
        for s, sig in zip(sigs, dbc, strict=True):
            unit, sc = signal_unit(s, sig, scaling)
            units.append((s, unit, sc.scale if sc else 1.0, sc.offset if sc else 0.0))
            try:
                to_si(np.zeros(1), *units[-1])
            except ValueError as exc:
                raise StreamUnsupported(f"{mname}.{sig.name} ({s}): {exc} (reported by the whole-log reader)") from None
            if (unit is not None and unit != si_unit(s)) or sc is not None:
                done.append(describe(s, unit, sc))
        rows = idx.astype(np.int32) if ok.shape[0] < 2**31 else idx  # 4 bytes a frame
        plans.append(_Source(name, (m.frame_id, chan), m, sigs, dbc, units, rows, (int(idx[0]), int(idx[-1]))))
        sources.append(RawSource(name=name, time=t, signals=dict.fromkeys(sigs, _EMPTY)))
    if not sources:
        raise StreamUnsupported("none of the mapped messages is in the log (reported by the whole-log reader)")
    files = {p.key: keys[p.key] for p in plans}  # the payloads of the messages read
    keys.clear()  # the frames of channels no source reads
    for frames in files.values():
        frames.times = array("d")  # each source has its own
    start_ns, kept = rebase(sources, min(float(src.time[0]) for src in sources), notes, warnings)
    for p, keep in zip(plans, kept, strict=True):
        if keep is not None:
            p.rows = p.rows[keep]
    if done:
        notes.append("converted to SI (the map's unit, else the DBC's): " + ", ".join(sorted(set(done))))
    warnings.extend(reader.warnings(max(float(src.time[-1]) for src in sources)))
    if len({p.name for p in plans}) < len(plans):
        raise StreamUnsupported("two sources of one name")
    raw = RawLog(path=path, sha256="", format=fmt, sources=sources, expected=expected, notes=notes,
                 warnings=warnings, start_ns=start_ns)
    al = align(raw, cfg.processing)
    raw.notes = al.notes
    by_name = {p.name: p for p in plans}
    feeds = feeds_of(al, lambda name, sigs: [by_name[name].sigs.index(s) for s in sigs], {})
    batches = rows_by_lag(feeds, al.t, lambda name, f: _decode(by_name[name], f.read, files[by_name[name].key], path),
                          "sources")
    return plan_of_feeds(path, fmt, raw, al, feeds, batches, cfg.processing)


def _decode(src: _Source, start: int, frames: _Frames, path: str) -> np.ndarray:
    """The source's :data:`FRAMES` rows from row ``start`` on, decoded and in SI: (m, signals)."""
    from bgfdi_cli.logs._can import _check
    from bgfdi_cli.logs._candecode import physical
    from bgfdi_cli.units import to_si

    rows = src.rows[start:start + FRAMES]
    sub = frames.payloads(rows)
    table = np.empty((rows.shape[0], len(src.sigs)))
    checks = np.flatnonzero(np.isin(rows, src.check)).tolist()
    for j, sig in enumerate(src.dbc):
        v = physical(sub, sig)
        for k in checks:
            _check(src.msg, sig, sub[k:k + 1], v[k:k + 1], path)
        table[:, j] = to_si(v, *src.units[j])
    return table

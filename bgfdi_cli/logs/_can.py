"""CAN logs (BLF, ASC, TRC and the other formats python-can reads) decoded with a DBC through
cantools (docs/design.md §1.8).

``[signals.can]`` names the DBC (``dbc``, relative to the configuration file) and, per canonical
signal, ``{ message, signal }`` with an optional bus ``channel``. Frames are read once with
python-can (only the mapped arbitration ids kept), grouped by message and channel, and decoded
for all frames at once (:mod:`~bgfdi_cli.logs._candecode`; multiplexed signals from the frames
whose multiplexer selects them); the first and last frame of every message are checked against
cantools' own decode. Each message (and multiplexer value set) is one source whose sample times
are its frames' timestamps, interpolated onto the time base of the message that carries
``voltage_fl``. The DBC's scaling applies, then its unit (or the map's) is converted to SI.
A log cut short is read up to the cut with a warning (:mod:`~bgfdi_cli.logs._canframes`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from bgfdi_cli.config import CanMap, Scaling
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import _timebase
from bgfdi_cli.logs._assemble import RawLog, RawSource
from bgfdi_cli.logs._candecode import physical
from bgfdi_cli.logs._canframes import CanFrames
from bgfdi_cli.logs._scaling import describe
from bgfdi_cli.logs._text import one_line
from bgfdi_cli.units import si_unit, to_si


def _load_dbc(dbc: str, path: str) -> object:
    import cantools

    if not Path(dbc).is_file():
        raise LogError(f"the DBC {dbc} named by [signals.can] dbc does not exist", path)
    try:
        return cantools.database.load_file(dbc, strict=False)
    except Exception as exc:  # noqa: BLE001 - cantools raises parse errors of several kinds
        raise LogError(f"cannot read the DBC {dbc}: {one_line(exc)}", path) from None


def _frames(reader: CanFrames, ids: set[int]) -> dict[tuple[int, str], tuple[list[float], list[bytes]]]:
    """(arbitration id, channel) → (timestamps, payloads) of the data frames with a mapped id."""
    out: dict[tuple[int, str], tuple[list[float], list[bytes]]] = {}
    for msg in reader:
        if msg.arbitration_id not in ids:
            continue
        key = (msg.arbitration_id, "" if msg.channel is None else str(msg.channel))
        ts, data = out.setdefault(key, ([], []))
        ts.append(msg.timestamp)
        data.append(bytes(msg.data))
    return out


def _matrix(payloads: list[bytes], length: int) -> tuple[np.ndarray, np.ndarray]:
    """(m, length) uint8 of the frames at least ``length`` bytes long, and which frames those are."""
    ok = np.fromiter((len(p) >= length for p in payloads), dtype=bool, count=len(payloads))
    buf = b"".join(p[:length] for p, good in zip(payloads, ok, strict=True) if good)
    return np.frombuffer(buf, dtype=np.uint8).reshape(-1, length), ok


def dbc_messages(can_map: CanMap | None, path: str) -> tuple[object, dict[str, object]]:
    """The DBC and, per mapped canonical signal, its cantools ``Message`` (the map's errors raised)."""
    if can_map is None or not can_map.signals:
        raise LogError("a CAN log needs a [signals.can] section (dbc = \"…\" and the canonical "
                       "signals' { message, signal }) in the vehicle configuration (--config)", path)
    db = _load_dbc(can_map.dbc, path)
    msgs = {}
    for s, e in can_map.signals.items():
        try:
            m = db.get_message_by_name(e.message)
        except KeyError:
            raise LogError(f"signals.can.{s}: no message {e.message!r} in {can_map.dbc}", path) from None
        if e.signal not in [x.name for x in m.signals]:
            raise LogError(f"signals.can.{s}: message {e.message} has no signal {e.signal!r} (it has "
                           f"{', '.join(x.name for x in m.signals)})", path)
        msgs[s] = m
    return db, msgs


def can_groups(can_map: CanMap, msgs: Mapping[str, object], keys: object, path: str) -> dict[tuple, list[str]]:
    """One source per (message, channel, multiplexer signal, multiplexer ids) → its canonical
    signals, from the (arbitration id, channel) pairs ``keys`` of the log's frames."""
    groups: dict[tuple, list[str]] = {}
    for s, e in can_map.signals.items():
        m = msgs[s]
        chans = sorted(c for (i, c) in keys if i == m.frame_id)  # type: ignore[attr-defined]
        if e.channel is not None:
            chans = [c for c in chans if c == e.channel]
        elif len(chans) > 1:
            raise LogError(f"message {m.name} ({s}) is on several channels ({', '.join(chans)}): say which "
                           f"with channel = … in signals.can.{s}", path)
        if not chans:
            continue  # missing: assemble names it (required) or leaves it out (optional)
        sig = m.get_signal_by_name(e.signal)
        mux = tuple(sig.multiplexer_ids) if sig.multiplexer_ids else None
        groups.setdefault((m.name, chans[0], sig.multiplexer_signal, mux), []).append(s)
    return dict(sorted(groups.items(), key=lambda kv: str(kv[0])))


def source_name(mname: str, chan: str, mux_ids: tuple | None) -> str:
    """A CAN source's name: ``INV_FL_STATUS [0]``, ``VOLTS (mux 1)``."""
    return mname + (f" [{chan}]" if chan else "") + (f" (mux {'/'.join(map(str, mux_ids))})" if mux_ids else "")


def signal_unit(s: str, sig: object, scaling: Mapping[str, Scaling]) -> tuple[str | None, Scaling | None]:
    """(the unit of canonical signal ``s`` decoded from ``sig``: the map's, else the DBC's; its scaling)."""
    sc = scaling.get(s)
    return (sc.unit if sc is not None and sc.unit is not None else ((sig.unit or "").strip() or None)), sc  # type: ignore[attr-defined]


def read_can_raw(path: str, fmt: str, can_map: CanMap | None, scaling: Mapping[str, Scaling],
                 sha256: str) -> RawLog:
    """Decode the mapped DBC signals of a CAN log."""
    db, msgs = dbc_messages(can_map, path)
    assert can_map is not None  # dbc_messages said so
    reader = CanFrames(path)
    frames = _frames(reader, {m.frame_id for m in msgs.values()})
    expected = {s: f"{e.message}.{e.signal}" for s, e in can_map.signals.items()}
    notes: list[str] = []
    warnings: list[str] = []
    done: list[str] = []
    groups = can_groups(can_map, msgs, frames, path)
    short: list[str] = []  # messages whose every frame is shorter than the DBC's length
    sources: list[RawSource] = []
    t0_all: list[float] = []
    for (mname, chan, mux_sig, mux_ids), sigs in groups.items():
        m = db.get_message_by_name(mname)
        ts, payloads = frames[(m.frame_id, chan)]
        data, ok = _matrix(payloads, m.length)
        t = np.asarray(ts, dtype=np.float64)[ok]
        if not ok.all():
            why = too_short(m.length, int(np.count_nonzero(~ok)),
                            {len(p) for p, good in zip(payloads, ok, strict=True) if not good})
            warnings.append(f"{mname}: {why}")
            if not ok.any():  # a required signal of it is then missing: the error says why
                short.append(f"{mname}: {why}")
                for s in sigs:
                    expected[s] += f": all its {why}"
        if mux_sig is not None:
            sel = np.isin(physical(data, m.get_signal_by_name(mux_sig)), mux_ids)
            data, t = data[sel], t[sel]
        if t.shape[0] == 0:
            continue
        order = np.argsort(t, kind="stable")
        t, data = t[order], data[order]
        keep = np.concatenate((np.diff(t) > 0, [True]))  # frames with one timestamp: the last kept
        if not keep.all():
            warnings.append(f"{mname}: {int(np.count_nonzero(~keep))} frames with the timestamp of the "
                            "next one dropped")
            t, data = t[keep], data[keep]
        values: dict[str, np.ndarray] = {}
        for s in sigs:
            sig = m.get_signal_by_name(can_map.signals[s].signal)
            v = physical(data, sig)
            _check(m, sig, data, v, path)
            unit, sc = signal_unit(s, sig, scaling)
            try:
                values[s] = to_si(v, s, unit, sc.scale if sc else 1.0, sc.offset if sc else 0.0)
            except ValueError as exc:
                raise LogError(f"{mname}.{sig.name} ({s}): {one_line(exc)}", path) from None
            if (unit is not None and unit != si_unit(s)) or sc is not None:
                done.append(describe(s, unit, sc))
        sources.append(RawSource(name=source_name(mname, chan, mux_ids), time=t, signals=values))
        t0_all.append(float(t[0]))
    if not sources:
        why = "".join(f"; {w}" for w in ([reader.cut] if reader.cut else []) + short)
        raise LogError(f"none of the mapped messages is in the log ({', '.join(sorted({m.name for m in msgs.values()}))})"
                       + why, path)
    start_ns, kept = rebase(sources, min(t0_all), notes, warnings)
    for src, keep in zip(sources, kept, strict=True):
        if keep is not None:
            src.signals = {k: v[keep] for k, v in src.signals.items()}
    if done:
        notes.append("converted to SI (the map's unit, else the DBC's): " + ", ".join(sorted(set(done))))
    warnings.extend(reader.warnings(max(float(src.time[-1]) for src in sources)))
    return RawLog(path=path, sha256=sha256, format=fmt, sources=sources, expected=expected, notes=notes,
                  warnings=warnings, start_ns=start_ns)


def rebase(sources: list[RawSource], first: float, notes: list[str], warnings: list[str],
           ) -> tuple[int | None, list[np.ndarray | None]]:
    """One time origin for every message, the earliest frame ``first``: epoch stamps rebased to it
    (the sources' ``time`` replaced, the note and warnings appended). Returns ``start_ns`` and,
    per source, the frames kept (None: all)."""
    tb0 = _timebase.from_float(np.array([first]))
    kept: list[np.ndarray | None] = [None] * len(sources)
    if tb0.start_ns is None:
        return None, kept
    # python-can hands epoch stamps as float seconds (±0.12 µs near 1.8e9 s): rebased exactly
    # (t − t0 of one magnitude), then rounded to 1 µs, the resolution of ASC and most BLF
    # loggers, so that a regular bus schedule reads as regular
    for j, src in enumerate(sources):
        src.time = np.round(src.time - first, 6)
        keep = np.concatenate((np.diff(src.time) > 0, [True]))
        if not keep.all():  # frames less than 1 µs apart: the last one kept
            warnings.append(f"{src.name}: {int(np.count_nonzero(~keep))} frames within 1 µs of the "
                            "next one dropped")
            src.time = src.time[keep]
            kept[j] = keep
    notes.append((tb0.note or "") + "; frame times rounded to 1 µs")
    return tb0.start_ns, kept


def too_short(length: int, count: int, sizes: set[int]) -> str:
    """What is said of a message's ``count`` frames shorter than the DBC's ``length`` bytes (of
    the sizes ``sizes``)."""
    return (f"{count} frames shorter than its {length} bytes in the DBC dropped (the frames have "
            f"{'/'.join(str(n) for n in sorted(sizes))} bytes)")


def _check(m: object, sig: object, data: np.ndarray, v: np.ndarray, path: str) -> None:
    """The vectorised values of the first and last frame equal cantools' decode of them."""
    for k in {0, data.shape[0] - 1}:
        try:
            ref = m.decode(bytes(data[k]), decode_choices=False, scaling=True, allow_truncated=True)
        except Exception:  # noqa: BLE001 - a frame cantools refuses (e.g. an unknown mux value)
            continue
        r = ref.get(sig.name)
        if isinstance(r, int | float) and not np.isclose(float(r), v[k], rtol=1e-12, atol=1e-12):
            raise LogError(f"{m.name}.{sig.name}: decoded {v[k]!r}, cantools {r!r} (frame {k}); "
                           "please report this DBC", path)

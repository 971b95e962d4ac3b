"""ASAM MDF 4 / 3 logs (``.mf4``, ``.mdf``, ``.dat``) through asammdf (docs/design.md §1.7).

``[signals.mdf]`` maps each canonical signal to a channel name, or ``{ channel, group }`` when the
name repeats across channel groups; a canonical signal left out is looked up under its canonical
name. Each channel group is one source with its own master time (channels logged at different
rates live in different groups); the loader interpolates them onto the time base of the group
that feeds ``voltage_fl``, as it does MCAP topics. Values are physical (the file's conversions
applied) and converted to SI from the map's unit, else the channel's own unit. The file's start
time is the epoch of ``time == 0`` (master times are seconds from it).
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator, Mapping

import numpy as np

from bgfdi_cli.config import CANONICAL_SIGNALS, MdfChannel, Scaling
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._assemble import RawLog, RawSource
from bgfdi_cli.logs._scaling import describe
from bgfdi_cli.logs._text import one_line
from bgfdi_cli.logs._timebase import EPOCH_MIN_S, utc_text
from bgfdi_cli.units import si_unit, to_si


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """asammdf logs its complaints on stderr itself; bgfdi reports one line of its own instead."""
    log = logging.getLogger("asammdf")
    level = log.level
    log.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        log.setLevel(level)


def _open(path: str, stream: object | None = None) -> object:
    """``asammdf.MDF(path)`` (or of ``stream``, the file opened: asammdf then reads it, instead
    of mapping it into memory), or a LogError. A damaged file leaves a half-built object whose
    ``__del__`` fails: it is collected here, its complaint silenced, not at exit on stderr."""
    import gc
    import sys

    from asammdf import MDF

    msg = ""
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _u: None
    try:
        try:
            return MDF(path if stream is None else stream)
        except Exception as exc:  # noqa: BLE001 - asammdf raises many kinds on a damaged file
            msg = one_line(exc)
        gc.collect()
    finally:
        sys.unraisablehook = hook
    raise LogError(f"cannot read MDF file: {msg}", path)


def _start_ns(mdf: object) -> int | None:
    st = getattr(mdf, "start_time", None)
    if st is None:
        return None
    import datetime as dt

    if st.tzinfo is None:  # MDF 3 stores local time without a zone: taken as UTC
        st = st.replace(tzinfo=dt.UTC)
    delta = st - dt.datetime(1970, 1, 1, tzinfo=dt.UTC)
    return (delta.days * 86_400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1000


def _locate(db: Mapping[str, object], sig: str, ch: MdfChannel, path: str) -> tuple[int, int] | None:
    occ = sorted(db.get(ch.channel, ()))
    if ch.group is not None:
        occ = [o for o in occ if o[0] == ch.group]
        if not occ:
            groups = sorted({g for g, _ in db.get(ch.channel, ())})
            where = f" (it is in group{'s' if len(groups) > 1 else ''} {', '.join(map(str, groups))})" \
                if groups else ""
            raise LogError(f"signals.mdf.{sig}: no channel {ch.channel!r} in channel group {ch.group}{where}", path)
    if not occ:
        return None
    if len(occ) > 1:
        groups = ", ".join(str(g) for g, _ in occ)
        raise LogError(f"channel {ch.channel!r} ({sig}) is in several channel groups ({groups}): say which "
                       f"with {sig} = {{ channel = \"{ch.channel}\", group = N }} in [signals.mdf]", path)
    return int(occ[0][0]), int(occ[0][1])


def mapped(mdf: object, mdf_map: Mapping[str, MdfChannel], path: str,
           ) -> tuple[dict[str, MdfChannel], dict[str, str], dict[str, tuple[int, int]], dict[int, list[str]]]:
    """(signal → channel looked for, signal → how it was looked for, signal → (group, index) of
    the channels found, group → its signals)."""
    wanted = {s: MdfChannel(s) for s in CANONICAL_SIGNALS}
    wanted.update(mdf_map)
    expected = {s: (s if ch.channel == s and ch.group is None else
                    f"channel {ch.channel!r}" + (f" of group {ch.group}" if ch.group is not None else ""))
                for s, ch in wanted.items()}
    db = mdf.channels_db  # type: ignore[attr-defined]
    where = {s: loc for s, ch in wanted.items() if (loc := _locate(db, s, ch, path)) is not None}
    by_group: dict[int, list[str]] = {}
    for s, (g, _) in where.items():
        by_group.setdefault(g, []).append(s)
    return wanted, expected, where, by_group


def numbers(name: str, g: int, s: str, v: np.ndarray, n: int, path: str) -> None:
    """A channel's samples are numbers, one per time stamp of its group, or a LogError."""
    if v.dtype.kind not in "fiub" or v.ndim != 1:
        raise LogError(f"channel {name!r} of group {g} ({s}) holds {v.dtype} values, not numbers", path)
    if v.shape[0] != n:
        raise LogError(f"channel {name!r} of group {g}: {v.shape[0]} samples for {n} time stamps", path)


def channel_unit(s: str, file_unit: object, scaling: Mapping[str, Scaling]) -> str | None:
    """The unit a signal's channel is read in: the map's, else the channel's own."""
    sc = scaling.get(s)
    return sc.unit if sc is not None and sc.unit is not None else (str(file_unit or "").strip() or None)


def si_values(name: str, g: int, s: str, v: np.ndarray, unit: str | None,
              scaling: Mapping[str, Scaling], path: str) -> np.ndarray:
    """A channel's samples in SI (float64), from ``unit`` and the map's scale and offset."""
    sc = scaling.get(s)
    try:
        return to_si(v.astype(np.float64), s, unit, sc.scale if sc else 1.0, sc.offset if sc else 0.0)
    except ValueError as exc:
        raise LogError(f"channel {name!r} of group {g} ({s}): {one_line(exc)}", path) from None


def invalid(v: np.ndarray, bits: object) -> int:
    """Samples the file marks invalid (its invalidation bits) set to NaN in ``v``, read as
    missing values; how many."""
    if bits is None:
        return 0
    bad = np.asarray(bits, dtype=bool)
    k = int(np.count_nonzero(bad))
    if k:
        v[bad] = np.nan
    return k


def invalid_warnings(counts: Mapping[str, int]) -> list[str]:
    """The warning on the samples the file marks invalid, per signal."""
    listed = ", ".join(f"{s} {k}" for s, k in sorted(counts.items()) if k)
    return [f"samples the file marks invalid, read as missing: {listed}"] if listed else []


def check_master(t: np.ndarray, g: int, path: str) -> None:
    """A channel group's master time: samples, finite, strictly increasing; or a LogError."""
    if t.shape[0] == 0:
        raise LogError(f"channel group {g} has no samples", path)
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(~np.isfinite(t[1:]) | (np.diff(t) <= 0))[0]) + 1 if t.shape[0] > 1 else 0
        raise LogError(f"channel group {g}: master time not strictly increasing at sample {k} "
                       f"({float(t[k])!r} s after {float(t[k - 1])!r} s)", path)


def reader_notes(done: list[str], start_ns: int | None, epoch: bool | None) -> tuple[list[str], int | None]:
    """The reader's notes (units converted, an epoch time base) and the epoch of time 0, if one."""
    notes: list[str] = []
    if done:
        notes.append("converted to SI (the map's unit, else the channel's): " + ", ".join(sorted(set(done))))
    is_epoch = start_ns is not None and (epoch if epoch is not None else abs(start_ns) >= EPOCH_MIN_S * 1e9)
    if is_epoch:
        notes.append(f"time base is an epoch (the file's start time): times are seconds from "
                     f"{utc_text(start_ns)}")  # type: ignore[arg-type]
    return notes, start_ns if is_epoch else None


def read_mdf_raw(path: str, mdf_map: Mapping[str, MdfChannel], scaling: Mapping[str, Scaling],
                 sha256: str, *, epoch: bool | None = None) -> RawLog:
    """Read the mapped channels of an MDF file, one source per channel group."""
    fmt = path.rsplit(".", 1)[-1].lower()
    with _quiet():
        mdf = _open(path)
        try:
            wanted, expected, where, by_group = mapped(mdf, mdf_map, path)
            sources: list[RawSource] = []
            done: list[str] = []
            bad: dict[str, int] = {}
            for g in sorted(by_group):
                sigs = by_group[g]
                try:
                    got = mdf.select([(wanted[s].channel, g, where[s][1]) for s in sigs])
                except Exception as exc:  # noqa: BLE001
                    raise LogError(f"cannot read channel group {g}: {one_line(exc)}", path) from None
                t = np.asarray(got[0].timestamps, dtype=np.float64)
                values: dict[str, np.ndarray] = {}
                for s, sg in zip(sigs, got, strict=True):
                    v = np.asarray(sg.samples)
                    numbers(sg.name, g, s, v, t.shape[0], path)
                    unit = channel_unit(s, sg.unit, scaling)
                    values[s] = si_values(sg.name, g, s, v, unit, scaling, path)
                    bad[s] = invalid(values[s], sg.invalidation_bits)
                    if (unit is not None and unit != si_unit(s)) or s in scaling:
                        done.append(describe(s, unit, scaling.get(s)))
                check_master(t, g, path)
                sources.append(RawSource(name=f"group {g}", time=t, signals=values))
            start_ns = _start_ns(mdf)
        finally:
            mdf.close()
    notes, start_ns = reader_notes(done, start_ns, epoch)
    return RawLog(path=path, sha256=sha256, format=fmt, sources=sources, expected=expected,
                  notes=notes, warnings=invalid_warnings(bad), start_ns=start_ns)

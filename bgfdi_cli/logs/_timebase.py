"""Time bases of every format, converted with float64-safe arithmetic (docs/design.md §1.9).

A logged time column is a counter (seconds, milliseconds, … since power-up; read as logged) or
an **epoch** (absolute UTC time). Float64 seconds near 1.8e9 s keep only ~0.2 µs, and anything
that compares times with a tolerance scaled by their magnitude (the alarm logic did) goes wrong by
seconds; so an epoch time base is turned into seconds *from its first stamp*, the first stamp
subtracted in exact integer nanoseconds (decimal text parsed exactly, integer stamps as int64),
and the absolute start is kept as ``start_ns`` (ns since 1970-01-01T00:00:00Z).

The time base is an epoch when the map says ``epoch = true``, when the stamps are absolute by
nature (ISO-8601 text, a Parquet timestamp column, an MDF file's start time), or when the first
stamp is at least :data:`EPOCH_MIN_S` (1e8 s ≈ 1973-03-03: a counter would need 3.2 years of
uptime); ``epoch = false`` keeps such stamps as a counter. The decision is said in the log's notes.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass

import numpy as np

from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._text import one_line

#: a numeric time base whose first stamp is at least this [s] is an epoch (unless epoch = false)
EPOCH_MIN_S = 1e8

#: time units of a time column → nanoseconds per count
TIME_UNITS: dict[str, int] = {"s": 1_000_000_000, "ms": 1_000_000, "us": 1_000, "µs": 1_000, "ns": 1}


@dataclass(frozen=True)
class TimeBase:
    """Sample times [s] (n,) and, for an epoch, the absolute time of ``time == 0`` [ns UTC]."""

    time: np.ndarray
    start_ns: int | None
    note: str | None = None


def utc_text(ns: int) -> str:
    """ISO-8601 UTC text of an epoch instant [ns], to the microsecond: ``2027-01-15T08:00:00.000000Z``."""
    sec, rem = divmod(int(ns), 1_000_000_000)
    t = _dt.datetime.fromtimestamp(sec, tz=_dt.UTC).replace(tzinfo=None)
    return f"{t.isoformat(timespec='seconds')}.{rem // 1000:06d}Z"


def _epoch_note(start_ns: int, why: str) -> str:
    return (f"time base is an epoch ({why}): times are seconds from the first sample, "
            f"{utc_text(start_ns)}")


def _is_epoch(first_s: float, epoch: bool | None) -> tuple[bool, str]:
    if epoch is not None:
        return epoch, "epoch = true in the signal map"
    return abs(first_s) >= EPOCH_MIN_S, f"first stamp {first_s:.6g} s ≥ {EPOCH_MIN_S:g} s; " \
        "set epoch = false on the time entry for a counter"


def from_float(t: np.ndarray, unit: str = "s", epoch: bool | None = None) -> TimeBase:
    """Float stamps (n,) in ``unit``. An epoch is rebased on its first stamp (t − t0 of two doubles
    of one magnitude is exact); a counter is only scaled to seconds."""
    t = np.asarray(t, dtype=np.float64)
    per = TIME_UNITS[unit]
    counts = 1e9 / per  # counts per second, exact; dividing by it rounds once (as decimal text would)
    if t.size == 0 or not np.isfinite(t[0]):
        return TimeBase(t / counts if per != 1_000_000_000 else t, None)
    is_epoch, why = _is_epoch(float(t[0]) / counts, epoch)
    if not is_epoch:
        return TimeBase(t if per == 1_000_000_000 else t / counts, None)
    t0 = float(t[0])
    start_ns = round(t0 * per)
    return TimeBase((t - t0) / counts, start_ns, _epoch_note(start_ns, why))


def from_ns(ns: np.ndarray, epoch: bool | None = None, *, absolute: str | None = None) -> TimeBase:
    """Integer stamps [ns] (n,) int64. ``absolute`` names why they are UTC by nature (e.g. an ISO
    column); otherwise the epoch rule applies. A counter keeps its origin."""
    ns = np.asarray(ns, dtype=np.int64)
    if ns.size == 0:
        return TimeBase(ns.astype(np.float64), None)
    n0 = int(ns[0])
    if absolute is not None and epoch is not False:
        is_epoch, why = True, absolute
    else:
        is_epoch, why = _is_epoch(n0 * 1e-9, epoch)
    if not is_epoch:
        return TimeBase(ns.astype(np.float64) / 1e9, None)
    # (ns − ns0) is exact; one division rounds the same as parsing the decimal seconds would
    return TimeBase((ns - n0).astype(np.float64) / 1e9, n0, _epoch_note(n0, why))


def from_text(values: object, unit: str, epoch: bool | None, what: str, path: str) -> TimeBase:
    """Time stamps as text (a pyarrow string array without nulls): decimal numbers in ``unit``,
    parsed exactly to integer ns, or ISO-8601 date-times (UTC unless they carry an offset)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    arr = values.combine_chunks() if isinstance(values, pa.ChunkedArray) else values
    per = TIME_UNITS[unit]
    scale = {1_000_000_000: 9, 1_000_000: 6, 1_000: 3, 1: 0}[per]
    first = arr[0].as_py() if len(arr) else ""
    try:
        float(first)
        numeric = True
    except (TypeError, ValueError):
        numeric = False
    if numeric:
        try:
            dec = pc.cast(arr, pa.decimal128(38, scale))
        except pa.ArrowInvalid as exc:
            if "data loss" in str(exc):  # more decimals than ns: parsed as float64
                return from_float(np.asarray(pc.cast(arr, pa.float64())), unit, epoch)
            raise LogError(f"{what}: {one_line(exc)}", path) from None
        words = np.frombuffer(dec.buffers()[1], dtype=np.int64, count=2 * (dec.offset + len(dec)))
        words = words.reshape(-1, 2)[dec.offset:]
        low, high = words[:, 0], words[:, 1]
        if not np.array_equal(high, low >> 63):
            raise LogError(f"{what}: time stamps beyond ±292 years in nanoseconds", path)
        return from_ns(low.copy(), epoch)
    try:
        ts = pc.cast(arr, pa.timestamp("ns", "UTC"))
        zone = "ISO-8601 time stamps"
    except pa.ArrowInvalid:
        try:
            ts = pc.cast(arr, pa.timestamp("ns"))
            zone = "ISO-8601 time stamps without a zone, taken as UTC"
        except pa.ArrowInvalid as exc:
            raise LogError(f"{what}: neither numbers nor ISO-8601 date-times ({one_line(exc)})", path) from None
    ns = np.asarray(ts.cast(pa.int64()))
    return from_ns(ns, epoch, absolute=zone)

"""From a topic's decoded messages to sample streams: the sample time, and fields gathered by presence.

A topic's messages need not all name every mapped joint: a JointState per wheel driver on one
topic (each message naming its own joints), or joints split over several messages. Fields
addressed by a joint name (``position[motor_fl]``) are gathered by where they have a value:
those present in the same messages form one stream with those messages' times (a JointState
topic with four drivers gives four streams, one per driver's joints). The topic's other fields,
and named fields present in every message, are one stream of all its messages, where a field a
message lacks is NaN (masked downstream, said aloud).

The sample time is the record's ``log_time`` (when the logger received the message), or, with
``[signals.mcap] time = "header.stamp"``, the ``builtin_interfaces/Time`` in the message
(``sec`` + ``nanosec``, when the sensor sampled it): receive jitter then stays out of the
samples' times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bgfdi_cli.errors import LogError


def time_fields(time_field: str | None) -> list[str]:
    """The fields the reader decodes for the sample time (none for ``log_time``)."""
    return [] if time_field is None else [f"{time_field}.sec", f"{time_field}.nanosec"]


@dataclass
class Stream:
    """One stream of samples of ``topic``: strictly increasing times [ns] (m,), field → float
    values (m,); ``name`` is the topic, or the topic and the joints the stream gathers."""

    topic: str
    name: str
    time_ns: np.ndarray
    values: dict[str, np.ndarray]


def _stamps(topic: str, lt: np.ndarray, table: np.ndarray, present: np.ndarray, fields: list[str],
            seen: list[str], time_field: str, path: str) -> np.ndarray:
    """int64 ns from the ``sec`` and ``nanosec`` columns; a message without them is an error."""
    sec_f, ns_f = time_fields(time_field)
    if sec_f not in seen or ns_f not in seen:
        raise LogError(f"topic {topic}: its messages have no field {time_field} (a builtin_interfaces/"
                       f"Time), which [signals.mcap] time names; without the key, log_time is used", path)
    j, k = fields.index(sec_f), fields.index(ns_f)
    lacking = ~(present[:, j] & present[:, k])
    if lacking.any():
        i = int(np.argmax(lacking))
        raise LogError(f"topic {topic}: message at log_time {int(lt[i])} ns has no field {time_field} "
                       f"([signals.mcap] time)", path)
    sec, nsec = table[:, j], table[:, k]  # integers, exact in float64 (int32, uint32)
    return sec.astype(np.int64) * 1_000_000_000 + nsec.astype(np.int64)


def _joints(field: str) -> set[str]:
    """The names a field path is indexed by: ``position[motor_fl]`` → {"motor_fl"}."""
    from bgfdi_cli._fieldpath import compile_path

    return {idx for _, idx in (compile_path(field) or []) if idx is not None and not idx.lstrip("-").isdigit()}


def topic_streams(topic: str, lt: np.ndarray, table: np.ndarray, present: np.ndarray,
                  fields: list[str], seen: list[str], time_field: str | None,
                  path: str) -> list[Stream]:
    """The streams of one topic.

    Parameters
    ----------
    lt : int64 (m,) — log times [ns], file order;  table : float (m, k) — values of ``fields``
    present : bool (m, k) — where a field has a value;  seen : the fields with a value somewhere
    time_field : the ``[signals.mcap] time`` field, None for ``log_time``
    """
    t = lt if time_field is None else _stamps(topic, lt, table, present, fields, seen, time_field, path)
    what = "log_time" if time_field is None else time_field
    skip = set(time_fields(time_field))
    whole: list[int] = []  # every message
    groups: dict[bytes, list[int]] = {}  # joint-named fields by the messages holding them
    for f in seen:
        if f in skip:
            continue
        j = fields.index(f)
        if not _joints(f) or present[:, j].all():
            whole.append(j)
        else:
            groups.setdefault(np.packbits(present[:, j]).tobytes(), []).append(j)
    out = []
    for cols in ([whole] if whole else []) + list(groups.values()):
        rows = present[:, cols[0]]
        every = cols is whole
        tt = t if every else t[rows]
        vals = table if every else table[rows]
        order = np.argsort(tt, kind="stable") if tt.size > 1 and np.any(np.diff(tt) < 0) else None
        if order is not None:  # file order → time order
            tt, vals = tt[order], vals[order]
        names = [fields[j] for j in cols]
        name = topic if every else f"{topic} [{', '.join(sorted(set().union(*map(_joints, names))))}]"
        dup = np.flatnonzero(np.diff(tt) == 0)
        if dup.size:
            where = "" if name == topic else f" ({', '.join(names)})"
            raise LogError(f"topic {topic}{where}: duplicated {what} {int(tt[dup[0]])} ns (message "
                           f"{int(dup[0]) + 2} in time order); time must be strictly increasing", path)
        out.append(Stream(topic=topic, name=name, time_ns=tt, values={fields[j]: vals[:, j] for j in cols}))
    return out

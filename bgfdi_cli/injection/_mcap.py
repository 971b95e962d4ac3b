"""Rewrite an MCAP log with changed values: same topics, schemas, channels, message order and times.

Two passes over the data section. The first decodes the mapped fields of the mapped topics (JSON
message encoding); the second copies every record in order — schemas, channels, messages,
attachments, metadata — re-encoding only the messages whose mapped fields change (compact JSON,
the other fields and their order kept; a missing value is ``null``), and adds a metadata record
``bgfdi.scenario``. Unchanged messages keep their exact bytes. Chunks are written zstd-compressed.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from bgfdi_cli.errors import LogError


def _records(path: str) -> Any:
    from mcap.records import DataEnd
    from mcap.stream_reader import StreamReader

    try:
        fh = open(path, "rb")  # noqa: SIM115
    except OSError as exc:
        raise LogError(f"cannot open: {exc.strerror}", path) from None
    with fh:
        try:
            for rec in StreamReader(fh, skip_magic=False).records:
                if isinstance(rec, DataEnd):
                    return
                yield rec
        except Exception as exc:  # truncated or damaged file
            raise LogError(f"cannot rewrite a damaged MCAP ({type(exc).__name__}: {exc}); "
                           "repair it first (mcap recover)", path) from None


def rewrite_mcap(src: str, dst: str, mcap_map: Mapping[str, tuple[str, str]], start_ns: int | None,
                 transform: Callable[[str, np.ndarray, np.ndarray], np.ndarray],
                 metadata: Mapping[str, Mapping[str, str]], library: str) -> int:
    """Copy MCAP ``src`` to ``dst`` (a temporary path) with mapped fields transformed.

    Parameters
    ----------
    mcap_map : canonical signal → (topic, field) (``cfg.signals.mcap``)
    start_ns : log_time [ns] of the log's ``time == 0`` (None: the first mapped message)
    transform : ``(canonical_name, t (m,) [s], values (m,)) -> new values (m,)``, called once per
        mapped signal with that topic's messages in file order
    metadata : further metadata records to add, name → {key: value}

    Returns the number of re-encoded messages.
    """
    from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
    from mcap.writer import CompressionType, Writer

    by_topic: dict[str, list[tuple[str, str]]] = {}
    for sig, (topic, fld) in mcap_map.items():
        by_topic.setdefault(topic, []).append((sig, fld))
    # pass 1: the mapped fields
    chan_topic: dict[int, str] = {}
    times: dict[str, list[int]] = {t: [] for t in by_topic}
    vals: dict[str, list[list[float]]] = {t: [] for t in by_topic}
    for rec in _records(src):
        if isinstance(rec, Channel):
            chan_topic[rec.id] = rec.topic
            if rec.topic in by_topic and rec.message_encoding != "json":
                raise LogError(f"topic {rec.topic} has message encoding {rec.message_encoding!r}; "
                               "inject rewrites only 'json' topics", src)
        elif isinstance(rec, Message):
            topic = chan_topic.get(rec.channel_id)
            if topic not in by_topic:
                continue
            try:
                obj = json.loads(rec.data)
            except (ValueError, UnicodeDecodeError):
                raise LogError(f"topic {topic}: message at log_time {rec.log_time} ns is not valid JSON",
                               src) from None
            times[topic].append(rec.log_time)
            row = []
            for _, fld in by_topic[topic]:
                v = obj.get(fld) if isinstance(obj, dict) else None
                row.append(float(v) if isinstance(v, int | float) and not isinstance(v, bool) else np.nan)
            vals[topic].append(row)
    present = [t for t in by_topic if times[t]]
    if not present:
        raise LogError(f"no message on any mapped topic ({', '.join(sorted(by_topic))})", src)
    t0 = start_ns if start_ns is not None else min(min(times[t]) for t in present)
    new_vals: dict[str, np.ndarray] = {}
    changed_rows: dict[str, np.ndarray] = {}
    for topic in present:
        lt = np.asarray(times[topic], dtype=np.int64)
        t = (lt - t0) / 1e9
        old = np.asarray(vals[topic], dtype=float).reshape(lt.size, -1)
        new = old.copy()
        for c, (sig, _) in enumerate(by_topic[topic]):
            new[:, c] = np.asarray(transform(sig, t, old[:, c]), dtype=float)
        diff = ~((new == old) | (np.isnan(new) & np.isnan(old)))
        new_vals[topic] = new
        changed_rows[topic] = diff
    # pass 2: copy, re-encoding changed messages
    count = {t: 0 for t in by_topic}
    n_changed = 0
    chan_map: dict[int, int] = {}
    schema_map: dict[int, int] = {0: 0}
    with open(dst, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        started = False
        for rec in _records(src):
            if isinstance(rec, Header):
                w.start(profile=rec.profile, library=library)
                started = True
                continue
            if not started:
                w.start(profile="", library=library)
                started = True
            if isinstance(rec, Schema):
                if rec.id not in schema_map:
                    schema_map[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel):
                if rec.id not in chan_map:
                    chan_map[rec.id] = w.register_channel(rec.topic, rec.message_encoding,
                                                          schema_map.get(rec.schema_id, 0),
                                                          dict(rec.metadata))
            elif isinstance(rec, Message):
                topic = chan_topic.get(rec.channel_id)
                data = rec.data
                if topic in changed_rows:
                    k = count[topic]
                    count[topic] += 1
                    row = changed_rows[topic][k]
                    if row.any():
                        obj = json.loads(data)
                        for c, (_, fld) in enumerate(by_topic[topic]):
                            if row[c]:
                                v = float(new_vals[topic][k, c])
                                obj[fld] = None if not np.isfinite(v) else v
                        data = json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()
                        n_changed += 1
                w.add_message(chan_map[rec.channel_id], rec.log_time, data, rec.publish_time,
                              rec.sequence)
            elif isinstance(rec, Attachment):
                w.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
            elif isinstance(rec, Metadata):
                w.add_metadata(rec.name, dict(rec.metadata))
        if not started:
            w.start(profile="", library=library)
        for name in sorted(metadata):
            md = metadata[name]
            w.add_metadata(name, {str(k): str(md[k]) for k in sorted(md)})
        w.finish()
    return n_changed

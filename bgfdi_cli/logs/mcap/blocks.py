"""MCAP logs in blocks (:mod:`bgfdi_cli.logs._blocks`): chunk by chunk, in bounded memory.

The chunks are read in file order through the summary's chunk indexes (mcap's ``SeekingReader``
and ``Chunk`` records, as the whole-log reader's indexed read, :func:`.reader.indexed_chunks`):

0. the message headers only (each chunk decompressed and scanned, no payload decoded): every
   mapped topic's log times (int64; with ``[signals.mcap] time``, the stamps of that field, the
   only one decoded), hence ``t0``, the sources' time stamps and what the loader
   decides from them alone (:func:`~bgfdi_cli.logs._assemble.align`: the time base, its trimming,
   which topics are taken as they are and which are interpolated, and where they have no data);
1. the chunks decoded as the whole-log reader decodes them (one :class:`.topics.Topics` fed one
   chunk at a time), each topic's rows put onto the time base as soon as the samples that bracket
   them are read (np.interp on those samples gives the whole-log value, as :mod:`._blocks` fills),
   in batches that go to the block reader's first pass (missing values, fills, masks:
   :func:`~bgfdi_cli.logs._block_plan.assemble_plan`) and to an unlinked temporary file;
2. the block reader's second pass reads the batches back from that file: decoding a JSON log
   costs ~7 µs of processor time a row, reading its rows back a copy.

Read so: every mapped topic's messages in increasing time (``log_time``, or ``[signals.mcap] time``) in
file order; the joints a topic's messages name the same in every message (one stream per topic);
a summary whose statistics agree with the chunks, no damaged chunk, a data section whose CRC
matches. Anything else (unchunked files, one JointState per wheel driver, a file the whole-log
reader salvages or reports) raises :class:`StreamUnsupported` with the reason: the
log is then read whole.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np

from bgfdi_cli import cancel
from bgfdi_cli.config import SignalMap, VehicleConfig
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._assemble import Alignment, RawLog, RawSource, align
from bgfdi_cli.logs._block_plan import StreamUnsupported

if TYPE_CHECKING:
    from bgfdi_cli.logs._blocks import BlockedLog

_EMPTY = np.empty(0)


def _topic_fields(mcap_map: Mapping[str, tuple[str, str]], time_field: str | None,
                  ) -> tuple[dict[str, list[tuple[str, str]]], dict[str, list[str]]]:
    """(topic → [(signal, field)] in the map's order, topic → the fields to decode, sorted), as
    :func:`.reader.read_mcap_raw` makes them."""
    from bgfdi_cli.logs.mcap.streams import time_fields

    by_topic: dict[str, list[tuple[str, str]]] = {}
    for sig, (topic, fld) in mcap_map.items():
        by_topic.setdefault(topic, []).append((sig, fld))
    return by_topic, {t: sorted({f for _, f in pairs} | set(time_fields(time_field)))
                      for t, pairs in by_topic.items()}


def base_samples(path: str, smap: SignalMap) -> int | None:
    """Messages on the topic of ``voltage_fl`` by the file's summary statistics (None when it has
    none): how long the log is, without reading it."""
    from bgfdi_cli.logs import default_mcap_map
    from bgfdi_cli.logs.mcap.reader import open_summary

    topic = {**default_mcap_map(), **smap.mcap}["voltage_fl"][0]
    try:
        with open(path, "rb") as fh:
            _, summary = open_summary(fh)
    except Exception:  # noqa: BLE001 - no usable summary: the whole-log reader decides
        return None
    stats = summary.statistics
    if stats is None:
        return None
    return sum(stats.channel_message_counts.get(c.id, 0) for c in summary.channels.values() if c.topic == topic)


def plan_mcap(path: str, cfg: VehicleConfig, smap: SignalMap) -> BlockedLog:
    """Passes 0 and 1 over an MCAP log (module docstring): its :class:`~._blocks.BlockedLog`.

    Raises :class:`StreamUnsupported` for a log to read whole (every error the whole-log reader
    would report included: it reports them), :class:`LogError` for a file that is not there.
    """
    from bgfdi_cli.logs._block_plan import with_digest

    if not Path(path).is_file():
        raise LogError("no such file" if not Path(path).exists() else "not a file", path)

    def plan() -> BlockedLog:
        try:
            with open(path, "rb") as fh:
                return _plan(fh, path, cfg, smap)
        except StreamUnsupported:
            raise
        except LogError as exc:
            raise StreamUnsupported(f"{exc} (reported by the whole-log reader)") from None
        except Exception as exc:  # noqa: BLE001 - damaged bytes: the whole-log reader salvages or reports
            raise StreamUnsupported(f"the file needs the whole-log reader ({type(exc).__name__}: {exc})") from None

    return with_digest(path, plan)


def _plan(fh: BinaryIO, path: str, cfg: VehicleConfig, smap: SignalMap) -> BlockedLog:
    from bgfdi_cli.logs import default_mcap_map
    from bgfdi_cli.logs._block_feed import RowFile
    from bgfdi_cli.logs._block_plan import assemble_plan
    from bgfdi_cli.logs._blocks import BlockedLog, _pass1
    from bgfdi_cli.logs._scaling import apply_scaling
    from bgfdi_cli.logs.mcap.block_rows import Rows
    from bgfdi_cli.logs.mcap.reader import _data_section_crc, open_summary, read_metadata
    from bgfdi_cli.logs.mcap.records import MAGIC

    proc = cfg.processing
    mcap_map = {**default_mcap_map(), **smap.mcap}
    time_field = smap.mcap_time
    by_topic, fields = _topic_fields(mcap_map, time_field)
    scaling = smap.scaling.get("mcap", {})
    if fh.read(8) != MAGIC:
        raise StreamUnsupported("not an MCAP file (the whole-log reader says so)")
    reader, summary = open_summary(fh)
    if time_field is None:
        got = _index_times(fh, summary, set(fields))
        stamps, total = got if got is not None else _log_times(fh, summary, set(fields))
    else:
        stamps, total = _field_times(fh, summary, sorted(fields), time_field, path)
    stats = summary.statistics
    if stats is not None and stats.message_count != total:
        raise StreamUnsupported("summary statistics disagree with the chunks")
    if _data_section_crc(fh) is not None:
        raise StreamUnsupported("data section CRC mismatch")
    if not stamps:
        raise StreamUnsupported("no message on any mapped topic")
    for topic, lt in stamps.items():
        if lt.shape[0] > 1 and not np.all(np.diff(lt) > 0):
            raise StreamUnsupported(f"the messages of {topic} are not in increasing "
                                    f"{time_field or 'log time'} in file order")
    t0 = min(int(lt[0]) for lt in stamps.values())
    times = _seconds(stamps, t0)
    del stamps
    expected = {sig: f"topic {t} field {f}" for sig, (t, f) in mcap_map.items()}

    def raw_log(signals: Mapping[str, list[str]], notes: list[str]) -> RawLog:
        """The sources with their time stamps and signal names (no values), as the reader's."""
        sources = [RawSource(topic, times[topic], dict.fromkeys(signals[topic], _EMPTY))
                   for topic in sorted(times) if signals[topic]]
        return RawLog(path=path, sha256="", format="mcap", sources=sources, expected=expected,
                      notes=notes, start_ns=t0)

    # every mapped field of a topic with messages, until pass 1 says which have values
    assumed = raw_log({t: [s for s, _ in by_topic[t]] for t in times}, [])
    apply_scaling(assumed, scaling)
    first = align(assumed, proc)
    rows = Rows(first, fields, by_topic, scaling, t0, _time_of(time_field, fields, path))
    spill = RowFile()
    acc = _decoder(summary, fields, path)
    try:
        _, nonfinite, count, anchors, n = _pass1(path, "mcap", [], dict.fromkeys(rows.signals), scaling, 0,
                                                 batches=spill.tee(rows.batches(fh, summary, acc)))
    except OSError as exc:
        raise StreamUnsupported(f"reading the log or writing its decoded rows to the temporary folder failed "
                                f"({exc})") from None
    if n != first.t.shape[0]:
        raise StreamUnsupported("the chunks changed between passes")
    # which fields had values (the reader's streams): the alignment again on those
    seen = rows.seen(acc)
    final = raw_log({t: [s for s, f in by_topic[t] if f in seen[t]] for t in times}, acc.fallback_notes())
    apply_scaling(final, scaling)
    if min(float(src.time[0]) for src in final.sources) != 0.0:
        raise StreamUnsupported("a topic with messages but no mapped value sets the time origin")
    second = align(final, proc)
    if not _same_alignment(first, second):
        raise StreamUnsupported("topics without values change the alignment")
    kept = {s for _, sigs, _ in second.feeds for s in sigs}
    wanted = {s: s for s in rows.signals if s in kept}
    metadata: dict[str, str] = {}
    read_metadata(fh, reader, summary, metadata)
    final.metadata = metadata
    final.notes = second.notes
    plan = assemble_plan(path, "mcap", wanted, second.t, {s: nonfinite[s] for s in wanted},
                         {s: count[s] for s in wanted}, {s: anchors[s] for s in wanted}, final, proc, "")
    blocked = BlockedLog(path, "mcap", [], plan.columns, second.t, plan.fills, plan.valid, plan.vehicle_bad,
                         plan.vehicle, plan.masked, plan.provenance, scaling, 0, plan.grid)
    blocked._source_batches = spill.reader(list(plan.columns))
    return blocked


def _time_of(time_field: str | None, fields: Mapping[str, list[str]], path: str) -> Any:
    """(topic, log times, decoded table, present) → the sample times [ns], as the reader's streams."""
    from bgfdi_cli.logs.mcap.streams import _stamps

    if time_field is None:
        return lambda topic, lt, table, present: lt
    return lambda topic, lt, table, present: _stamps(topic, lt, table, present, fields[topic], fields[topic],
                                                     time_field, path)


def _index_times(fh: BinaryIO, summary: Any, topics: set[str]) -> tuple[dict[str, np.ndarray], int] | None:
    """Pass 0 from the chunks' message index records, no chunk decompressed: what
    :func:`_log_times` gives (file order within a chunk is the order of the messages' offsets),
    or None when a chunk has no message index (files written without them: scanned instead).
    Pass 1 checks these times against the messages it decodes."""
    from bgfdi_cli.logs.mcap.records import OP_MESSAGE_INDEX

    chan = {c.id: c.topic for c in summary.channels.values()}
    parts: dict[str, list[np.ndarray]] = {}
    total = 0
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        offsets = ci.message_index_offsets
        if not offsets:
            return None
        start = min(offsets.values())
        fh.seek(start)
        data = fh.read(ci.message_index_length)
        for c in sorted(offsets):
            at = offsets[c] - start
            head = data[at:at + 15]
            if len(head) < 15 or head[0] != OP_MESSAGE_INDEX or int.from_bytes(head[9:11], "little") != c:
                raise StreamUnsupported(f"the message index of channel {c} in the chunk at byte "
                                        f"{ci.chunk_start_offset} is not where the chunk index says")
            size = int.from_bytes(head[11:15], "little")
            if size % 16 or at + 15 + size > len(data):
                raise StreamUnsupported(f"a message index overruns the chunk at byte {ci.chunk_start_offset}")
            pairs = np.frombuffer(data, dtype="<u8", count=size // 8, offset=at + 15).reshape(-1, 2)
            total += pairs.shape[0]
            if c not in chan:
                raise StreamUnsupported(f"message on channel {c}, which the summary does not list")
            if chan[c] in topics and pairs.shape[0]:
                order = np.argsort(pairs[:, 1], kind="stable")
                parts.setdefault(chan[c], []).append(pairs[order, 0].astype(np.int64))
    return {t: np.concatenate(p) for t, p in parts.items()}, total


def _log_times(fh: BinaryIO, summary: Any, topics: set[str]) -> tuple[dict[str, np.ndarray], int]:
    """Pass 0: each mapped topic's log times [ns] (int64, in file order, the reader's order within
    a chunk: channel by channel), and the number of messages of every channel."""
    from bgfdi_cli.logs.mcap.reader import indexed_chunks
    from bgfdi_cli.logs.mcap.records import OP_MESSAGE
    from bgfdi_cli.logs.mcap.scan import message_headers, scan_records

    chan = {c.id: c.topic for c in summary.channels.values()}
    parts: dict[str, list[np.ndarray]] = {}
    total = 0
    for ci, records in indexed_chunks(fh, summary):
        cancel.checkpoint()
        if isinstance(records, BaseException):
            raise StreamUnsupported(f"damaged chunk at byte {ci.chunk_start_offset} (the whole-log reader skips it)")
        buf, ops, starts, _, stop = scan_records(records)
        if stop != len(records):
            raise StreamUnsupported(f"chunk records overrun the chunk at byte {ci.chunk_start_offset}")
        ms = starts[ops == OP_MESSAGE]
        if ms.size == 0:
            continue
        total += int(ms.size)
        cid, lt = message_headers(buf, ms)
        ids = np.unique(cid).tolist()
        for c in ids:
            if c not in chan:
                raise StreamUnsupported(f"message on channel {c}, which the summary does not list")
            if chan[c] in topics:
                parts.setdefault(chan[c], []).append(lt if len(ids) == 1 else lt[cid == c])
        del buf, records
    return {t: np.concatenate(p) for t, p in parts.items()}, total


def _field_times(fh: BinaryIO, summary: Any, topics: list[str], time_field: str,
                 path: str) -> tuple[dict[str, np.ndarray], int]:
    """Pass 0 with ``[signals.mcap] time``: each mapped topic's sample times [ns] from the
    messages' ``builtin_interfaces/Time`` (decoding only that field, as the reader decodes it),
    in file order; and the number of messages of every channel."""
    from bgfdi_cli.logs.mcap.reader import indexed_chunks
    from bgfdi_cli.logs.mcap.streams import _stamps, time_fields

    tf = sorted(time_fields(time_field))
    acc = _decoder(summary, dict.fromkeys(topics, tf), path)
    parts: dict[str, list[np.ndarray]] = {}
    for ci, records in indexed_chunks(fh, summary):
        cancel.checkpoint()
        if isinstance(records, BaseException):
            raise StreamUnsupported(f"damaged chunk at byte {ci.chunk_start_offset} (the whole-log reader skips it)")
        acc.add_chunk(records)
        del records
        for topic in topics:
            if acc.times[topic]:
                lt, table, present = (np.concatenate(x[topic]) for x in (acc.times, acc.values, acc.present))
                seen = [f for f in tf if f in acc.seen[topic]]
                parts.setdefault(topic, []).append(_stamps(topic, lt, table, present, tf, seen, time_field, path))
                for x in (acc.times, acc.values, acc.present):
                    x[topic].clear()
    return {t: np.concatenate(p) for t, p in parts.items()}, acc.total


def _seconds(stamps: dict[str, np.ndarray], t0: int) -> dict[str, np.ndarray]:
    """Each topic's time [s] from t0, as the reader computes it; topics with the same stamps
    share one array."""
    out: dict[str, np.ndarray] = {}
    done: list[tuple[np.ndarray, np.ndarray]] = []
    for topic in sorted(stamps):
        lt = stamps[topic]
        same = next((s for ns, s in done if np.array_equal(ns, lt)), None)
        out[topic] = same if same is not None else (lt - t0) / 1e9
        if same is None:
            done.append((lt, out[topic]))
    return out


def _same_alignment(a: Alignment, b: Alignment) -> bool:
    """Whether two alignments put the same values on the same time base."""
    if a.base.name != b.base.name or not np.array_equal(a.t, b.t) or (a.keep is None) != (b.keep is None):
        return False
    if a.keep is not None and not np.array_equal(a.keep, b.keep):  # type: ignore[arg-type]
        return False
    how = {src.name: out for src, _, out in a.feeds}
    for src, _, out in b.feeds:
        if src.name not in how or (how[src.name] is None) != (out is None):
            return False
        if out is not None and not np.array_equal(how[src.name], out):  # type: ignore[arg-type]
            return False
    return True


def _decoder(summary: Any, fields: Mapping[str, list[str]], path: str) -> Any:
    from bgfdi_cli.logs.mcap.topics import Topics

    acc = Topics(fields, path)
    for sc in summary.schemas.values():
        acc.add_schema(sc.id, sc.name, sc.encoding, sc.data)
    for ch in summary.channels.values():
        acc.add_channel(ch.id, ch.topic, ch.message_encoding, ch.schema_id)
    return acc

"""MCAP logs with JSON or ROS 2 channels (docs/design.md §1.2): the reader, with its fallbacks.

Reading takes the fast path first: the summary's chunk indexes, chunks in file order (no
time-ordering merge), records scanned by a compiled kernel (:mod:`.scan`), the mapped topics'
payloads decoded per channel and chunk (:class:`.topics.Topics`), messages sorted afterwards with
numpy. This replaces ``mcap.reader.iter_messages(log_time_order=False)``, whose per-record Python
parsing cost ~3x more on a 100 s, 1 kHz log. When the summary is missing, cannot be read, or
disagrees with what the chunks hold, the file is read sequentially (mcap's ``StreamReader``); a
damaged chunk (a CRC-32 that does not match its records, compressed bytes that do not
decompress) is skipped with a warning naming its byte offset, and a data section whose CRC does
not match is said in a warning; a file cut short (a logger that died) yields what was
readable, with a warning naming the last good time. ``time`` is ``log_time`` (or the messages'
``header.stamp`` with ``[signals.mcap] time``) relative to the first sample of the mapped topics;
fields of one topic present in different messages (a JointState per wheel driver) become one
source each (:mod:`.streams`).
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable, Iterator, Mapping
from typing import Any, BinaryIO

from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._assemble import RawLog, RawSource
from bgfdi_cli.logs.mcap.records import MAGIC, decompress
from bgfdi_cli.logs.mcap.ros2 import rosbag2_summary
from bgfdi_cli.logs.mcap.streams import time_fields, topic_streams
from bgfdi_cli.logs.mcap.topics import Topics

#: Exceptions that mean "the bytes are not a well-formed MCAP" (mcap, zstd, lz4, struct raise
#: several kinds; a damaged file may raise almost anything while being parsed).
_BROKEN = (Exception,)


def _records(chunk: Any) -> bytes | memoryview:
    """The records of an mcap ``Chunk`` record, decompressed and checked against the chunk's
    CRC-32 (when the writer stored one: 0 means none); a mismatch raises :class:`_BadChunk`."""
    records = decompress(chunk.compression, chunk.data, chunk.uncompressed_size)
    if chunk.uncompressed_crc:
        crc = zlib.crc32(records)
        if crc != chunk.uncompressed_crc:
            raise _BadChunk(f"CRC mismatch: stored 0x{chunk.uncompressed_crc:08x}, records give 0x{crc:08x}")
    return records


class _BadChunk(ValueError):
    """A chunk whose records do not match its CRC."""


def _chunk_body_length(chunk: Any) -> int:
    """The body length of a Chunk record (its fields as the specification lays them out)."""
    return 8 + 8 + 8 + 4 + 4 + len(chunk.compression.encode()) + 8 + len(chunk.data)


def _data_section_crc(fh: BinaryIO) -> str | None:
    """Why the data section does not match the CRC its Data End record stores, else None.

    The Data End record (opcode 0x0F, 13 bytes) sits just before the summary section (or the
    footer when there is no summary); the CRC covers every byte before it, the magic included.
    Files without a readable footer or with CRC 0 are not checked.
    """
    size = fh.seek(0, 2)
    if size < 8 + 13 + 37:
        return None
    fh.seek(size - 37)
    tail = fh.read(37)
    if tail[0] != 0x02 or tail[-8:] != MAGIC:
        return None
    summary_start = int.from_bytes(tail[9:17], "little")
    end = (summary_start or size - 37) - 13
    if end < 8:
        return None
    fh.seek(end)
    rec = fh.read(13)
    if rec[0] != 0x0F or int.from_bytes(rec[1:9], "little") != 4:
        return None
    stored = int.from_bytes(rec[9:13], "little")
    if stored == 0:
        return None
    fh.seek(0)
    crc, left = 0, end
    while left:
        block = fh.read(min(left, 1 << 22))
        if not block:
            return None
        crc = zlib.crc32(block, crc)
        left -= len(block)
    if crc == stored:
        return None
    return f"data section CRC mismatch (stored 0x{stored:08x}, the bytes give 0x{crc:08x})"


def _add_metadata(out: dict[str, str], name: str, data: Mapping[str, str]) -> None:
    """``name.key`` entries; rosbag2's record (its whole ``metadata.yaml`` under
    ``serialized_metadata``) as a few lines (:func:`.ros2.rosbag2_summary`)."""
    if name == "rosbag2" and set(data) == {"serialized_metadata"}:
        summary = rosbag2_summary(str(data["serialized_metadata"]))
        if summary:
            data = summary
    for k in sorted(data):
        out[f"{name}.{k}"] = str(data[k])


def open_summary(fh: BinaryIO) -> tuple[Any, Any]:
    """mcap's ``SeekingReader`` on ``fh`` and the file's summary; :class:`_NoIndex` when it has
    no summary or no chunk index."""
    from mcap.reader import SeekingReader

    fh.seek(0)
    reader = SeekingReader(fh)
    summary = reader.get_summary()
    if summary is None or not summary.chunk_indexes:
        raise _NoIndex("no summary or chunk index")
    return reader, summary


def indexed_chunks(fh: BinaryIO, summary: Any, order: Iterable[Any] | None = None,
                   ) -> Iterator[tuple[Any, bytes | memoryview | BaseException]]:
    """The chunks the summary indexes, in file order (or ``order``'s, ChunkIndex records taken
    one at a time as it gives them): (its ChunkIndex record, its records decompressed and checked
    against the chunk's CRC — or the exception that made them unreadable).

    Raises :class:`_NoIndex` when an index points at no chunk; a chunk record that cannot be
    parsed raises what mcap raises.
    """
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk

    for ci in order if order is not None else sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        fh.seek(ci.chunk_start_offset)
        head = fh.read(9)
        if len(head) != 9 or head[0] != 0x06:
            raise _NoIndex(f"chunk index points at byte {ci.chunk_start_offset}, which is no chunk")
        chunk = Chunk.read(ReadDataStream(fh))
        try:
            records = _records(chunk)
        except _BROKEN as exc:  # one damaged chunk (CRC, compression)
            yield ci, exc
            continue
        yield ci, records


def read_metadata(fh: BinaryIO, reader: Any, summary: Any, out: dict[str, str]) -> None:
    """The file's metadata records into ``out`` (:func:`_add_metadata`): through the summary's
    metadata index when it indexes every record, else a pass over the file that skips chunks."""
    from mcap.records import Metadata
    from mcap.stream_reader import StreamReader

    stats = summary.statistics
    n_idx = len(summary.metadata_indexes)
    if (stats.metadata_count == n_idx) if stats is not None else n_idx > 0:
        for rec in reader.iter_metadata():
            _add_metadata(out, rec.name, rec.metadata)
    else:  # metadata not indexed: a cheap pass that skips over chunks
        fh.seek(0)
        for rec in StreamReader(fh, emit_chunks=True).records:
            if isinstance(rec, Metadata):
                _add_metadata(out, rec.name, rec.metadata)


def _read_fast(fh: BinaryIO, acc: Topics) -> None:
    """Indexed read (summary → chunk indexes → chunks in file order) into ``acc``.

    Raises :class:`_NoIndex` (saying why) when the summary cannot be used, :class:`LogError` for
    content errors, and anything else on damaged bytes; the caller then reads sequentially.
    """
    reader, summary = open_summary(fh)
    for sc in summary.schemas.values():
        acc.add_schema(sc.id, sc.name, sc.encoding, sc.data)
    for ch in summary.channels.values():
        acc.add_channel(ch.id, ch.topic, ch.message_encoding, ch.schema_id)
    for ci, records in indexed_chunks(fh, summary):
        if isinstance(records, BaseException):  # one damaged chunk: skip it, keep reading
            acc.damaged.append((ci.message_start_time, ci.message_end_time,
                                f"at byte {ci.chunk_start_offset}: {_why(records)}"))
            continue
        acc.add_chunk(records)
    stats = summary.statistics
    # a skipped chunk's messages are not counted: the statistics cannot agree then
    if stats is not None and stats.message_count != acc.total and not acc.damaged:
        raise _NoIndex(f"summary inconsistent (statistics count {stats.message_count} messages, "
                       f"the chunks hold {acc.total})")
    read_metadata(fh, reader, summary, acc.metadata)


def _why(exc: BaseException) -> str:
    return str(exc) if isinstance(exc, _BadChunk) else f"{type(exc).__name__}: {exc}".rstrip(": ")


class _NoIndex(Exception):
    """The indexed read cannot be used; the message says why."""


def _read_sequential(fh: BinaryIO, acc: Topics, path: str) -> str | None:
    """Record-by-record read. Returns None when the file ends properly, else why it stops."""
    from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    fh.seek(0)
    try:
        for rec in StreamReader(fh, skip_magic=False, emit_chunks=True).records:
            if isinstance(rec, Chunk):
                at = fh.tell() - 9 - _chunk_body_length(rec)  # the stream reads records whole
                try:
                    acc.add_chunk(_records(rec))
                except LogError:
                    raise
                except _BROKEN as exc:  # one damaged chunk: skip it, keep reading
                    acc.damaged.append((rec.message_start_time, rec.message_end_time,
                                        f"at byte {at}: {_why(exc)}"))
            elif isinstance(rec, Message):
                acc.add_message(rec.channel_id, rec.log_time, rec.data)
            elif isinstance(rec, Channel):
                acc.add_channel(rec.id, rec.topic, rec.message_encoding, rec.schema_id)
            elif isinstance(rec, Schema):
                acc.add_schema(rec.id, rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Metadata):
                _add_metadata(acc.metadata, rec.name, rec.metadata)
            elif isinstance(rec, Footer):
                return None
    except LogError:
        raise
    except _BROKEN as exc:
        reason = f"{type(exc).__name__}: {exc}".rstrip(": ")
        if acc.total == 0:
            raise LogError(f"unreadable MCAP: no message could be read ({reason})", path) from None
        return reason
    return "no footer"


def read_mcap_raw(path: str, mcap_map: Mapping[str, tuple[str, str]], sha256: str, *,
                  time_field: str | None = None) -> RawLog:
    """Read the mapped topics/fields of an MCAP log (``mcap_map``: canonical → (topic, field)).

    ``time_field``: the message field holding each sample's time (``"header.stamp"``, a
    ``builtin_interfaces/Time``), None for the records' ``log_time`` (:mod:`.streams`).
    """
    by_topic: dict[str, list[tuple[str, str]]] = {}
    for sig, (topic, fld) in mcap_map.items():
        by_topic.setdefault(topic, []).append((sig, fld))
    fields = {t: sorted({f for _, f in pairs} | set(time_fields(time_field))) for t, pairs in by_topic.items()}
    notes: list[str] = []
    warnings: list[str] = []
    try:
        fh = open(path, "rb")  # noqa: SIM115
    except OSError as exc:
        raise LogError(f"cannot open: {exc.strerror}", path) from None
    stop = None
    with fh:
        if fh.read(8) != MAGIC:
            raise LogError("not an MCAP file (bad magic bytes)", path)
        acc = Topics(fields, path)
        try:
            _read_fast(fh, acc)
        except LogError:
            raise
        except _BROKEN as exc:
            why = str(exc) if isinstance(exc, _NoIndex) else f"indexed read failed ({type(exc).__name__})"
            acc = Topics(fields, path)
            stop = _read_sequential(fh, acc, path)
            notes.append(f"{why}: read sequentially")
        decoded = acc.result()
        notes += acc.fallback_notes()
        try:
            bad_data = _data_section_crc(fh)
        except OSError:
            bad_data = None
    if not decoded:
        raise LogError(f"no message on any mapped topic ({', '.join(sorted(fields))})", path)
    streams = [st for topic, (lt, table, present, seen) in decoded.items()
               for st in topic_streams(topic, lt, table, present, fields[topic], seen, time_field, path)]
    t0 = min(int(st.time_ns[0]) for st in streams)
    sources = []
    for st in streams:
        sigs = {sig: st.values[f] for sig, f in by_topic[st.topic] if f in st.values}
        sources.append(RawSource(name=st.name, time=(st.time_ns - t0) / 1e9, signals=sigs))
    if stop is not None:
        last = max(float(src.time[-1]) for src in sources)
        warnings.append(f"MCAP truncated or damaged ({stop}): read {acc.total} messages; "
                        f"the last message read is at t = {last:.6f} s")
    if bad_data is not None:
        warnings.append(f"{bad_data}: the file is damaged; what its chunks hold was read"
                        + (" (skipped chunks named below)" if acc.damaged else ""))
    for a, b, why in acc.damaged:
        warnings.append(f"damaged chunk skipped ({why}): messages from t = {(a - t0) / 1e9:.6f} s "
                        f"to {(b - t0) / 1e9:.6f} s lost")
    expected = {sig: f"topic {t} field {f}" for sig, (t, f) in mcap_map.items()}
    return RawLog(path=path, sha256=sha256, format="mcap", sources=sources, expected=expected,
                  notes=notes, warnings=warnings, metadata=acc.metadata, start_ns=t0)

"""What a log file holds, read without any signal map: the columns of a CSV or Parquet table, the
topics of an MCAP file with their schema, encoding, message count and numeric fields.

These are the content readers of :data:`bgfdi_cli.logs._describe.CONTENT_READERS` (``bgfdi
inspect`` lists the contents when the map does not fit; ``bgfdi config init`` drafts a map from
them).
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator, Mapping
from typing import Any

from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._describe import (  # re-exported: the package's names for file contents
    FileContents,
    Stream,
    contents_json,
    describe_file,
    format_contents,
    map_coverage,
)

__all__ = ["FileContents", "Stream", "contents_json", "csv_contents", "describe_file", "format_contents",
           "map_coverage", "mcap_contents", "parquet_contents", "schema_fields"]

_ROS_NUMBERS = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                          "uint16", "int32", "uint32", "int64", "uint64"})
_ROS_TEXT = frozenset({"string", "wstring"})
#: how deep nested messages / objects are followed
_DEPTH = 5


def csv_contents(path: str) -> FileContents:
    """The header of a CSV log (``.csv``, ``.csv.gz``, ``.csv.zst``)."""
    from bgfdi_cli.logs._csv import _header
    from bgfdi_cli.logs._formats import detect_format

    fmt = detect_format(path)
    header = [c for c in _header(path, fmt) if c]
    return FileContents(path=path, format=fmt, section="csv",
                        streams=(Stream(name="table", fields=tuple(header)),))


def parquet_contents(path: str) -> FileContents:
    """The column names and row count of a Parquet file (its footer only)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        pf = pq.ParquetFile(path)
    except (OSError, pa.ArrowException) as exc:
        raise LogError(f"cannot read parquet file: {exc}", path) from None
    names = tuple(pf.schema_arrow.names)
    return FileContents(path=path, format="parquet", section="csv",
                        streams=(Stream(name="table", fields=names, count=pf.metadata.num_rows),))


# ---------------------------------------------------------------------------------------------- MCAP


def _json_fields(schema: Any, prefix: str = "", depth: int = 0) -> Iterator[str]:
    """Numeric leaves of a JSON schema (``"a.b"``; arrays as ``"a[]"``)."""
    if not isinstance(schema, Mapping) or depth > _DEPTH:
        return
    props = schema.get("properties")
    if not isinstance(props, Mapping):
        return
    for name, sub in props.items():
        path = f"{prefix}{name}"
        if not isinstance(sub, Mapping):
            continue
        kind = sub.get("type")
        kinds = {k for k in (kind if isinstance(kind, list) else [kind]) if isinstance(k, str)}
        if kinds & {"number", "integer", "boolean"}:
            yield path
        elif "object" in kinds:
            yield from _json_fields(sub, f"{path}.", depth + 1)
        elif "array" in kinds:
            yield f"{path}[]"


def _ros_sections(text: str) -> tuple[list[str], dict[str, list[str]]]:
    """The main message's lines, and every embedded definition's (by full and short name)."""
    parts = re.split(r"^=+\s*$", text, flags=re.M)
    defs: dict[str, list[str]] = {}
    for part in parts[1:]:
        lines = part.strip().splitlines()
        if lines and lines[0].startswith("MSG:"):
            name = lines[0][4:].strip()
            defs[name] = lines[1:]
            defs.setdefault(name.split("/")[-1], lines[1:])
    return parts[0].splitlines(), defs


def _ros_fields(lines: list[str], defs: Mapping[str, list[str]], prefix: str = "",
                depth: int = 0) -> Iterator[str]:
    """Numeric leaves of a ROS 2 message definition (``"twist.linear.x"``; arrays ``"a[]"``)."""
    if depth > _DEPTH:
        return
    for raw in lines:
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue  # a constant
        typ, name = tokens[0], tokens[1]
        array = "[" in typ
        base = typ.split("[", 1)[0].split("<=", 1)[0]
        path = f"{prefix}{name}"
        if base in _ROS_NUMBERS:
            yield f"{path}[]" if array else path
        elif base in _ROS_TEXT:
            continue
        elif not array:
            sub = defs.get(base) or defs.get(base.replace("/msg/", "/")) or defs.get(base.split("/")[-1])
            if sub is not None:
                yield from _ros_fields(sub, defs, f"{path}.", depth + 1)
        else:
            yield f"{path}[]"


def schema_fields(encoding: str, data: bytes) -> tuple[str, ...]:
    """Numeric field paths a schema declares (``jsonschema`` or ``ros2msg``); () otherwise."""
    try:
        if encoding == "jsonschema":
            return tuple(_json_fields(json.loads(bytes(data).decode("utf-8"))))
        if encoding == "ros2msg":
            main, defs = _ros_sections(bytes(data).decode("utf-8"))
            return tuple(_ros_fields(main, defs))
    except (UnicodeDecodeError, ValueError, RecursionError):
        return ()
    return ()


def _joint_names(schema_name: str, text: bytes, payload: bytes | None) -> tuple[str, ...]:
    """The ``name`` list of a message whose definition has ``string[] name`` (a JointState), from
    one CDR payload decoded with rosbags; () when there is none or it cannot be decoded."""
    if payload is None or not re.search(rb"^\s*string\[\]\s+name\s*$", text, flags=re.M):
        return ()
    try:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(bytes(text).decode("utf-8"), schema_name))
        names = store.deserialize_cdr(bytes(payload), schema_name).name  # type: ignore[attr-defined]
    except Exception:  # noqa: BLE001 - a definition or payload rosbags cannot read: no names
        return ()
    return tuple(n for n in names if isinstance(n, str) and n) if isinstance(names, list) else ()


def _with_names(fields: tuple[str, ...], names: tuple[str, ...]) -> tuple[str, ...]:
    """Top-level numeric arrays indexed by joint name: ``position[]`` → ``position[wheel_fl]`` …"""
    if not names:
        return fields
    out: list[str] = []
    for f in fields:
        if f.endswith("[]") and "." not in f:
            out += [f"{f[:-2]}[{n}]" for n in names]
        else:
            out.append(f)
    return tuple(out)


def mcap_contents(path: str) -> FileContents:
    """The topics of an MCAP file: schema name and encoding, message count, numeric fields.

    From the summary section when there is one; otherwise the file is read through once.
    """
    from mcap.reader import SeekingReader
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, tuple[str, str, bytes]] = {}
    channels: dict[int, tuple[str, str, int]] = {}
    counts: dict[int, int] = {}
    first: dict[int, bytes] = {}  # channel → its first payload (CDR channels: joint names)
    try:
        with open(path, "rb") as fh:
            summary = None
            try:
                summary = SeekingReader(fh).get_summary()
            except Exception:  # a damaged summary: the sequential pass below  # noqa: BLE001
                summary = None
            if summary is not None and summary.statistics is not None and summary.channels:
                for sc in summary.schemas.values():
                    schemas[sc.id] = (sc.name, sc.encoding, sc.data)
                for ch in summary.channels.values():
                    channels[ch.id] = (ch.topic, ch.message_encoding, ch.schema_id)
                counts = dict(summary.statistics.channel_message_counts)
                first = _first_cdr_payloads(fh, summary.channels, schemas)
            else:
                fh.seek(0)
                try:
                    for rec in StreamReader(fh, skip_magic=False).records:
                        if isinstance(rec, Schema):
                            schemas[rec.id] = (rec.name, rec.encoding, rec.data)
                        elif isinstance(rec, Channel):
                            channels[rec.id] = (rec.topic, rec.message_encoding, rec.schema_id)
                        elif isinstance(rec, Message):
                            counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
                            first.setdefault(rec.channel_id, bytes(rec.data))
                except Exception as exc:  # noqa: BLE001 - a damaged file: what was read is listed
                    if not channels:
                        raise LogError(f"cannot read MCAP file: {exc}", path) from None
    except OSError as exc:
        raise LogError(f"cannot read: {exc.strerror or exc}", path) from None
    streams = []
    for cid in sorted(channels, key=lambda c: (channels[c][0], c)):
        topic, enc, sid = channels[cid]
        name, senc, data = schemas.get(sid, ("", "", b""))
        fields = schema_fields(senc, data)
        if enc == "cdr" and senc == "ros2msg":
            fields = _with_names(fields, _joint_names(name, data, first.get(cid)))
        streams.append(Stream(name=topic, fields=fields,
                              schema=f"{name} ({enc})" if name else enc, count=counts.get(cid, 0)))
    return FileContents(path=path, format="mcap", section="mcap", streams=tuple(streams))


def _first_cdr_payloads(fh: Any, channels: Mapping[int, Any],
                        schemas: Mapping[int, tuple[str, str, bytes]]) -> dict[int, bytes]:
    """The first message of each CDR channel whose definition has ``string[] name``."""
    from mcap.reader import SeekingReader

    wanted = {c.topic: c.id for c in channels.values() if c.message_encoding == "cdr"
              and re.search(rb"^\s*string\[\]\s+name\s*$", schemas.get(c.schema_id, ("", "", b""))[2],
                            flags=re.M)}
    out: dict[int, bytes] = {}
    for topic, cid in sorted(wanted.items()):
        try:
            for _schema, _channel, message in SeekingReader(fh).iter_messages(topics=[topic]):
                out[cid] = bytes(message.data)
                break
        except Exception:  # noqa: BLE001 - a damaged chunk: no names for this topic
            continue
    return out

"""ROS 2 messages and bags made with rosbags (its type system and CDR serializer): the oracle.

Messages are rosbags message objects built from rosbags' own field descriptions
(``typestore.fielddefs``), serialized with ``typestore.serialize_cdr`` and checked against
``typestore.deserialize_cdr``; schemas are ``typestore.generate_msgdef`` (the ``ros2msg`` text
rosbag2 writes). Files are framed by mcap's ``Writer`` (chunk CRCs, indexes, summary) or by
rosbags' rosbag2 ``Writer`` (a bag folder with its ``metadata.yaml``; per-message compression).
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: field types of test_msgs (rosbag2's ``cdr_test`` bag holds these): constants-only and
#: nested arrays of messages, bounded strings and sequences
TEST_MSGS = {
    "test_msgs/msg/Constants": "bool BOOL_CONST=true\nint32 INT32_CONST=-123\nfloat64 FLOAT64_CONST=1.125\n",
    "test_msgs/msg/BasicTypes": (
        "bool bool_value\nbyte byte_value\nchar char_value\nfloat32 float32_value\nfloat64 float64_value\n"
        "int8 int8_value\nuint8 uint8_value\nint16 int16_value\nuint16 uint16_value\nint32 int32_value\n"
        "uint32 uint32_value\nint64 int64_value\nuint64 uint64_value\n"),
    "test_msgs/msg/Arrays": (
        "bool[3] bool_values\nfloat64[3] float64_values\nint16[3] int16_values\nstring[3] string_values\n"
        "BasicTypes[3] basic_types_values\nConstants[3] constants_values\nint32 alignment_check\n"),
    "test_msgs/msg/BoundedSequences": (
        "float32[<=3] float32_values\nstring<=10 bounded_string\nConstants[<=3] constants_values\n"
        "BasicTypes[<=3] basic_types_values\nint64[<=3] int64_values\nint32 alignment_check\n"),
    "test_msgs/msg/Nested": "BasicTypes basic_types_value\n",
    # a custom type holding an empty message, then numbers that must not shift
    "bgfdi_test/msg/WithEmpty": (
        "std_msgs/Empty nothing\nfloat64 after\nstd_msgs/Empty[] nothings\nuint8 small\nfloat64 last\n"
        "std_msgs/Header header\n"),
}


def typestore() -> Any:
    """rosbags' ROS 2 Humble type store with the test types above registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    typs: dict[str, Any] = {}
    for name, text in TEST_MSGS.items():
        typs.update(get_types_from_msg(text, name))
    ts.register(typs)
    return ts


def schema(ts: Any, name: str) -> str:
    """The ``ros2msg`` schema text of ``name`` (its definition, then ``MSG:`` blocks)."""
    return ts.generate_msgdef(name, ros_version=2)[0]


#: ``byte`` is an octet (unsigned) in rosidl and bgfdi, int8 in rosbags: values both read alike
_INT = {"int8": (-(2**7), 2**7 - 1), "uint8": (0, 2**8 - 1), "byte": (0, 127), "char": (0, 255),
        "int16": (-(2**15), 2**15 - 1), "uint16": (0, 2**16 - 1), "int32": (-(2**31), 2**31 - 1),
        "uint32": (0, 2**32 - 1), "int64": (-(2**63), 2**63 - 1), "uint64": (0, 2**64 - 1)}
_NP = {"int8": np.int8, "uint8": np.uint8, "byte": np.int8, "char": np.uint8, "int16": np.int16,
       "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32, "int64": np.int64,
       "uint64": np.uint64, "float32": np.float32, "float64": np.float64, "bool": np.bool_}


def _base(typ: str, rng: np.random.Generator, shape: random.Random) -> Any:
    if typ == "bool":
        return bool(rng.integers(0, 2))
    if typ in _INT:
        lo, hi = _INT[typ]
        r = rng.random()
        return lo if r < 0.05 else hi if r < 0.1 else int(rng.integers(max(lo, -10**6), min(hi, 10**6)))
    if typ == "float32":
        return float(np.float32(rng.normal(0, 100)))
    if typ == "float64":
        r = rng.random()
        return float(rng.choice([np.nan, np.inf, -0.0])) if r < 0.03 else float(rng.normal(0, 100))
    if typ == "string":
        return "".join(shape.choice("abcxyz_/") for _ in range(shape.randrange(0, 12)))
    raise ValueError(typ)


def _value(ts: Any, desc: tuple, rng: np.random.Generator, shape: random.Random) -> Any:
    from rosbags.interfaces import Nodetype

    kind, rest = desc
    if kind == Nodetype.BASE:
        typ, bound = rest
        v = _base(typ, rng, shape)
        return v[:bound] if typ == "string" and bound else v
    if kind == Nodetype.NAME:
        return message(ts, rest, rng, shape)
    sub, n = rest
    if kind == Nodetype.SEQUENCE:
        n = shape.randrange(0, (n or 5) + 1)
    items = [_value(ts, sub, rng, shape) for _ in range(n)]
    if sub[0] == Nodetype.BASE and sub[1][0] != "string":
        return np.array(items, dtype=_NP[sub[1][0]])
    return items


def message(ts: Any, name: str, rng: np.random.Generator, shape: random.Random) -> Any:
    """A rosbags message of type ``name``: numbers from ``rng``; sequence lengths and strings
    (the payload's structure) from ``shape``, so that equal ``shape`` states give one structure."""
    cls = ts.types[name]
    _, fields = ts.fielddefs[name]
    return cls(**{f: _value(ts, d, rng, shape) for f, d in fields})


def plain(ts: Any, msg: Any) -> Any:
    """A rosbags message as bgfdi's decoder gives it: dicts, lists and Python numbers; an empty
    message (``structure_needs_at_least_one_member`` only) is ``{}``."""
    if hasattr(msg, "__msgtype__"):
        names = [f for f, _ in ts.fielddefs[msg.__msgtype__][1]]  # fields, not constants
        if names == ["structure_needs_at_least_one_member"]:
            return {}
        return {f: plain(ts, getattr(msg, f)) for f in names}
    if isinstance(msg, np.ndarray):
        return [bool(v) if msg.dtype == np.bool_ else v.item() for v in msg]
    if isinstance(msg, list):
        return [plain(ts, v) for v in msg]
    return msg


def numeric_leaves(obj: Any, prefix: str = "") -> list[tuple[str, float]]:
    """Signal-map paths of the numbers of a plain message and their float values: ``a.b``,
    ``a.b[2]``, ``a.b[2].c`` (one index per name, as the map's paths allow)."""
    out: list[tuple[str, float]] = []
    for k, v in obj.items():
        p = f"{prefix}{k}"
        if isinstance(v, dict):
            out += numeric_leaves(v, p + ".")
        elif isinstance(v, list):
            for j, item in enumerate(v):
                if isinstance(item, dict):
                    out += numeric_leaves(item, f"{p}[{j}].")
                elif not isinstance(item, str) and not isinstance(item, list):
                    out.append((f"{p}[{j}]", float(item)))
        elif not isinstance(v, str):
            out.append((p, float(v)))
    return out


def write_mcap(path: str | Path, ts: Any, topics: Sequence[tuple[str, str]],
               messages: Iterable[tuple[int, int, bytes]], *, chunk_size: int = 1 << 20,
               compression: str = "zstd", use_chunking: bool = True) -> None:
    """An MCAP file through mcap's ``Writer``: ``topics`` (topic, type) become channels 0..k-1
    with ``ros2msg`` schemas; ``messages`` are ``(channel index, log_time ns, CDR payload)``.
    ``publish_time`` = ``log_time``; chunk CRCs as mcap's Writer computes them."""
    from mcap.writer import CompressionType, Writer

    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
    with open(path, "wb") as fh:
        w = Writer(fh, compression=comp, chunk_size=chunk_size, use_chunking=use_chunking)
        w.start(profile="ros2", library="rosbags-serialized test")
        sids: dict[str, int] = {}
        chans = []
        for topic, typ in topics:
            if typ not in sids:
                sids[typ] = w.register_schema(typ, "ros2msg", schema(ts, typ).encode())
            chans.append(w.register_channel(topic, "cdr", sids[typ]))
        for c, t, data in messages:
            w.add_message(chans[c], t, data, t)
        w.finish()


def write_rosbag2(folder: str | Path, ts: Any, topics: Sequence[tuple[str, str]],
                  messages: Iterable[tuple[int, int, bytes]], *, per_message_zstd: bool = False) -> Path:
    """A rosbag2 bag (MCAP storage) through rosbags' ``Writer``; returns the ``.mcap`` file.
    ``per_message_zstd``: rosbag2's compression mode "message" (each payload a zstd frame)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    folder = Path(folder)
    w = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP)
    if per_message_zstd:
        from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

        w.set_compression(CompressionMode.MESSAGE, CompressionFormat.ZSTD)
    with w:
        conns = [w.add_connection(topic, typ, typestore=ts) for topic, typ in topics]
        for c, t, data in messages:
            w.write(conns[c], t, data)
    return folder / f"{folder.name}.mcap"

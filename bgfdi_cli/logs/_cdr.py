"""ROS 2 messages in MCAP: ``ros2msg`` schemas and CDR payloads (DESIGN §1.2, signal map).

A small, dependency-free decoder for the message definitions ROS 2 writes into MCAP schema
records (``ros2msg`` encoding: the main definition, then ``MSG: pkg/Name`` blocks separated by
``===`` lines) and for plain CDR (XCDR1) payloads, little- or big-endian. Enough for the
messages a drive logger records (``sensor_msgs/msg/JointState``, ``nav_msgs/msg/Odometry``,
``geometry_msgs/msg/TwistStamped``, ``std_msgs/msg/Float64``, …); ``wstring`` is not supported.

Signal-map fields address values in the decoded message: ``twist.twist.linear.x``,
``position[2]``, or ``position[wheel_fl]`` — an index that is not a number is looked up in the
message's ``name`` list (the JointState convention).
"""

from __future__ import annotations

import re
import struct
from collections.abc import Callable
from typing import Any

#: primitive type → (struct code, size)
_PRIMS: dict[str, tuple[str, int]] = {
    "bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1), "octet": ("B", 1),
    "int8": ("b", 1), "uint8": ("B", 1), "int16": ("h", 2), "uint16": ("H", 2),
    "int32": ("i", 4), "uint32": ("I", 4), "int64": ("q", 8), "uint64": ("Q", 8),
    "float32": ("f", 4), "float64": ("d", 8),
}
_TIME = [("int32", "sec", None), ("uint32", "nanosec", None)]
_FIELD = re.compile(r"^\s*([A-Za-z0-9_/]+)(?:<=\d+)?(\[(?:<=)?(\d*)\])?\s+([A-Za-z0-9_]+)\s*(=)?")


class CdrError(ValueError):
    """A schema that cannot be parsed or a payload that does not match it."""


def _norm(name: str) -> str:
    return name.strip().replace("/msg/", "/")


def parse_ros2msg(schema_name: str, text: str) -> dict[str, list[tuple[str, str, int | None]]]:
    """Message definitions: full name → fields ``(type, name, array)``.

    ``array`` is None for a scalar, -1 for a sequence (``T[]``, ``T[<=N]``), N for ``T[N]``.
    """
    defs: dict[str, list[tuple[str, str, int | None]]] = {}
    current = _norm(schema_name)
    fields: list[tuple[str, str, int | None]] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].rstrip()
        if not line.strip():
            continue
        if line.startswith("==="):
            defs[current] = fields
            current, fields = "", []
            continue
        if line.startswith("MSG:"):
            current = _norm(line[4:])
            continue
        m = _FIELD.match(line)
        if m is None:
            raise CdrError(f"cannot parse schema line {raw.strip()!r}")
        if m.group(5):  # a constant, not a field
            continue
        typ, arr, size, name = m.group(1), m.group(2), m.group(3), m.group(4)
        array = None if arr is None else (int(size) if size and "<=" not in arr else -1)
        fields.append((typ, name, array))
    defs[current] = fields
    return defs


def make_decoder(schema_name: str, text: str) -> Callable[[bytes], dict[str, Any]]:
    """A function decoding one CDR payload of ``schema_name`` into nested dicts and lists."""
    defs = parse_ros2msg(schema_name, text)
    root = _norm(schema_name)

    def resolve(typ: str, pkg: str) -> str:
        if typ in ("time", "duration", "builtin_interfaces/Time", "builtin_interfaces/Duration") \
                and _norm(typ) not in defs:
            return "__time__"
        for cand in (_norm(typ), f"{pkg}/{typ}", f"std_msgs/{typ}"):
            if cand in defs:
                return cand
        raise CdrError(f"schema {schema_name}: no definition of type {typ!r}")

    def decode(data: bytes) -> dict[str, Any]:
        if len(data) < 4:
            raise CdrError("payload shorter than the CDR header")
        kind = data[1]
        if kind not in (0, 1):
            raise CdrError(f"unsupported CDR representation 0x{data[0]:02x}{data[1]:02x}")
        end = "<" if kind == 1 else ">"
        buf = memoryview(data)[4:]
        pos = 0

        def align(n: int) -> None:
            nonlocal pos
            pos += (-pos) % n

        def prim(code: str, size: int, count: int | None) -> Any:
            nonlocal pos
            if count == 0:  # no element, no alignment
                return []
            align(size)
            if count is None:
                (v,) = struct.unpack_from(end + code, buf, pos)
                pos += size
                return v
            vals = list(struct.unpack_from(f"{end}{count}{code}", buf, pos))
            pos += size * count
            return vals

        def string() -> str:
            nonlocal pos
            align(4)
            (n,) = struct.unpack_from(end + "I", buf, pos)
            pos += 4
            s = bytes(buf[pos:pos + max(n - 1, 0)]).decode("utf-8", errors="replace")
            pos += n
            return s

        def count() -> int:
            nonlocal pos
            align(4)
            (n,) = struct.unpack_from(end + "I", buf, pos)
            pos += 4
            return n

        def value(typ: str, pkg: str, array: int | None) -> Any:
            n = None if array is None else (count() if array < 0 else array)
            if typ in _PRIMS:
                code, size = _PRIMS[typ]
                return prim(code, size, n)
            if typ == "string":
                return string() if n is None else [string() for _ in range(n)]
            if typ == "wstring":
                raise CdrError("wstring fields are not supported")
            full = resolve(typ, pkg)
            if n is None:
                return message(full)
            return [message(full) for _ in range(n)]

        def message(full: str) -> dict[str, Any]:
            if full == "__time__":
                return {"sec": prim("i", 4, None), "nanosec": prim("I", 4, None)}
            pkg = full.split("/", 1)[0]
            return {name: value(typ, pkg, array) for typ, name, array in defs[full]}

        try:
            return message(root)
        except struct.error as exc:
            raise CdrError(f"payload too short for {schema_name} ({exc})") from None

    return decode


_PART = re.compile(r"^([A-Za-z0-9_]+)(?:\[([^\]]+)\])?$")


def compile_path(field: str) -> list[tuple[str, str | None]] | None:
    """``"a.b[2].c"`` → ``[("a", None), ("b", "2"), ("c", None)]``; None for a plain key."""
    if "." not in field and "[" not in field:
        return None
    parts = []
    for p in field.split("."):
        m = _PART.match(p)
        if m is None:
            raise CdrError(f"bad field path {field!r}")
        parts.append((m.group(1), m.group(2)))
    return parts


def get_path(obj: Any, parts: list[tuple[str, str | None]]) -> Any:
    """The value at a compiled path, or None when it is absent."""
    for key, idx in parts:
        if not isinstance(obj, dict) or key not in obj:
            return None
        parent, obj = obj, obj[key]
        if idx is not None:
            if not isinstance(obj, list):
                return None
            if idx.lstrip("-").isdigit():
                j = int(idx)
            else:
                names = parent.get("name")
                if not isinstance(names, list) or idx not in names:
                    return None
                j = names.index(idx)
            if not -len(obj) <= j < len(obj):
                return None
            obj = obj[j]
    return obj

"""ROS 2 messages in MCAP: ``ros2msg`` schemas and CDR payloads (docs/design.md §1.2, signal map).

A small decoder (pure Python; numpy and two compiled loops for batches) for the message
definitions ROS 2 writes into MCAP schema records (``ros2msg`` encoding: the main definition,
then ``MSG: pkg/Name`` blocks separated by ``===`` lines) and for plain CDR (XCDR1) payloads,
little- or big-endian. Enough for the
messages a drive logger records (``sensor_msgs/msg/JointState``, ``nav_msgs/msg/Odometry``,
``geometry_msgs/msg/TwistStamped``, ``std_msgs/msg/Float64``, …); ``wstring`` is not supported
(:mod:`.mcap.ros2` decodes such types with rosbags). A message without fields (``std_msgs/Empty``,
a type of constants only) is encoded as one placeholder byte, as rosidl does.

Signal-map fields address values in the decoded message: ``twist.twist.linear.x``,
``position[2]``, or ``position[wheel_fl]`` — an index that is not a number is looked up in the
message's ``name`` list (the JointState convention).

Batches: a logger's messages normally differ only in their numbers. :func:`make_tracer` decodes
one payload recording where each primitive value lies (:class:`Leaf`) and which bytes are
structural (CDR header, sequence counts, string lengths and bytes); every payload of the same
length with the same structural bytes (:func:`matching`) decodes to the same structure, so the
mapped values of all of them are read at once with numpy (:func:`extract`). The reader
(:mod:`.mcap.topics`) decodes the payloads that match no template one by one, so results and errors
are those of :func:`make_decoder` in every case.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit

from bgfdi_cli._fieldpath import compile_path as _compile_path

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
    return _build(schema_name, text, trace=False)


class Leaf:
    """Where a primitive value lies in a traced payload: byte ``offset`` and numpy ``dtype``.

    ``dtype`` carries the payload's byte order (``"<f8"``, ``">i4"``, …); ``bool`` leaves have
    dtype ``"u1"`` and ``is_bool`` set (any non-zero byte is True, as ``struct``'s ``?``).
    """

    __slots__ = ("dtype", "is_bool", "offset")

    def __init__(self, offset: int, dtype: str, is_bool: bool) -> None:
        self.offset = offset
        self.dtype = dtype
        self.is_bool = is_bool

    def __repr__(self) -> str:
        return f"Leaf({self.offset}, {self.dtype!r}{', bool' if self.is_bool else ''})"


#: struct code → numpy type (no byte order)
_NP = {"?": "u1", "B": "u1", "b": "i1", "h": "i2", "H": "u2", "i": "i4", "I": "u4",
       "q": "i8", "Q": "u8", "f": "f4", "d": "f8"}


def make_tracer(schema_name: str, text: str) -> Callable[[bytes], tuple[dict[str, Any], list[tuple[int, int]]]]:
    """A function decoding one payload like :func:`make_decoder`, but recording where things are.

    It returns the message with every primitive value replaced by a :class:`Leaf`, and the
    *structural* byte ranges ``[(start, end), ...]`` of the payload: the CDR header, sequence
    counts, string lengths and string bytes. A payload of the same length whose bytes equal the
    template's in every structural range decodes to the same structure (same strings, counts and
    offsets): only the values at the leaves differ. It raises :class:`CdrError` exactly when the
    decoder does.
    """
    return _build(schema_name, text, trace=True)


def _build(schema_name: str, text: str, trace: bool) -> Callable[[bytes], Any]:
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

    def decode(data: bytes) -> Any:
        if len(data) < 4:
            raise CdrError("payload shorter than the CDR header")
        kind = data[1]
        if kind not in (0, 1):
            raise CdrError(f"unsupported CDR representation 0x{data[0]:02x}{data[1]:02x}")
        end = "<" if kind == 1 else ">"
        buf = memoryview(data)[4:]
        pos = 0
        spans: list[tuple[int, int]] = [(0, 4)]  # structural byte ranges (trace only)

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
                if trace:
                    v = Leaf(4 + pos, end + _NP[code], code == "?")
                pos += size
                return v
            vals = list(struct.unpack_from(f"{end}{count}{code}", buf, pos))
            if trace:
                vals = [Leaf(4 + pos + size * j, end + _NP[code], code == "?") for j in range(count)]
            pos += size * count
            return vals

        def string() -> str:
            nonlocal pos
            align(4)
            (n,) = struct.unpack_from(end + "I", buf, pos)
            if trace:
                spans.append((4 + pos, 4 + min(pos + 4 + n, len(buf))))
            pos += 4
            s = bytes(buf[pos:pos + max(n - 1, 0)]).decode("utf-8", errors="replace")
            pos += n
            return s

        def count() -> int:
            nonlocal pos
            align(4)
            (n,) = struct.unpack_from(end + "I", buf, pos)
            if trace:
                spans.append((4 + pos, 8 + pos))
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
            fields = defs[full]
            if not fields:  # an empty struct is one uint8 placeholder (rosidl's
                prim("B", 1, None)  # structure_needs_at_least_one_member), read and dropped
                return {}
            pkg = full.split("/", 1)[0]
            return {name: value(typ, pkg, array) for typ, name, array in fields}

        try:
            msg = message(root)
        except struct.error as exc:
            raise CdrError(f"payload too short for {schema_name} ({exc})") from None
        return (msg, spans) if trace else msg

    return decode


def compile_path(field: str) -> list[tuple[str, str | None]] | None:
    """``"a.b[2].c"`` → ``[("a", None), ("b", "2"), ("c", None)]``; None for a plain key
    (:func:`bgfdi_cli._fieldpath.compile_path`, which the configuration checks with); a bad path
    raises :class:`CdrError`."""
    try:
        return _compile_path(field)
    except ValueError as exc:
        raise CdrError(str(exc)) from None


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


# ----------------------------------------------------------------------------------------------
# batch extraction: payloads of one structure, numeric leaves read with numpy
#
# A batch is one buffer ``buf`` (uint8) and the payloads' start offsets in it; every payload of a
# call has the template's length, so the structural positions and leaf offsets stay inside it.


class Template:
    """The structure of one traced payload, and where each mapped field's value lies in it.

    ``positions`` are the structural byte offsets (int64) and ``expected`` their bytes in the
    traced payload; ``leaves[j]`` is the :class:`Leaf` of field j, or None when field j is absent
    from a message of this structure (:func:`get_path` gives None). ``pick`` lists the bytes of
    all leaves, which :func:`extract` copies out of each payload in one compiled pass. ``prefix``
    and ``mask`` are the payload up to its last structural byte and 0xFF at the structural ones,
    for a vectorized check when the structure sits near the front (None otherwise).
    """

    __slots__ = ("expected", "leaves", "length", "mask", "pick", "positions", "prefix")

    def __init__(self, length: int, positions: np.ndarray, expected: np.ndarray,
                 leaves: list[Leaf | None]) -> None:
        self.length = length
        self.positions = positions
        self.expected = expected
        self.leaves = leaves
        span = int(positions[-1]) + 1  # positions increase; the CDR header is always there
        self.prefix = self.mask = None
        if span <= 8 * positions.size:
            self.prefix = np.zeros(span, dtype=np.uint8)
            self.prefix[positions] = expected
            self.mask = np.zeros(span, dtype=np.uint8)
            self.mask[positions] = 0xFF
        present = [lf for lf in leaves if lf is not None]
        self.pick = np.array([lf.offset + b for lf in present for b in range(np.dtype(lf.dtype).itemsize)],
                             dtype=np.int64)


def make_template(tracer: Callable[[bytes], tuple[dict[str, Any], list[tuple[int, int]]]],
                  payload: bytes, fields: list[str],
                  paths: list[list[tuple[str, str | None]] | None]) -> Template | None:
    """Trace ``payload`` and resolve the fields (plain key or compiled path) on it.

    None when some field resolves to something that is not a primitive number (a string, a list,
    a message): such fields are left to the per-message path and its errors. Raises
    :class:`CdrError` when the payload does not decode.
    """
    msg, spans = tracer(payload)
    leaves: list[Leaf | None] = []
    for f, path in zip(fields, paths, strict=True):
        v = msg.get(f) if path is None else get_path(msg, path)
        if v is not None and not isinstance(v, Leaf):
            return None
        leaves.append(v)
    positions = np.concatenate([np.arange(a, b, dtype=np.int64) for a, b in spans])
    expected = np.frombuffer(payload, dtype=np.uint8)[positions]
    return Template(len(payload), positions, expected, leaves)


@njit(cache=True, nogil=True)
def _match(buf: np.ndarray, starts: np.ndarray, positions: np.ndarray,
           expected: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    m = starts.shape[0]
    out = np.empty(m, np.bool_)
    for i in range(m):
        s = starts[i]
        diff = np.uint8(0)
        for k in range(positions.shape[0]):  # no early exit: payloads normally match
            diff |= buf[s + positions[k]] ^ expected[k]
        out[i] = diff == 0
    return out


@njit(cache=True, nogil=True)
def _match_prefix(buf: np.ndarray, starts: np.ndarray, prefix: np.ndarray,
                  mask: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    m = starts.shape[0]
    n = prefix.shape[0]
    out = np.empty(m, np.bool_)
    for i in range(m):
        row = buf[starts[i]:starts[i] + n]
        diff = 0
        for t in range(n):  # contiguous and branch-free: vectorized
            diff |= (row[t] ^ prefix[t]) & mask[t]
        out[i] = diff == 0
    return out


@njit(cache=True, nogil=True)
def _pick(buf: np.ndarray, starts: np.ndarray, pick: np.ndarray) -> np.ndarray:  # pragma: no cover
    m = starts.shape[0]
    w = pick.shape[0]
    out = np.empty((m, w), np.uint8)
    for i in range(m):
        s = starts[i]
        for k in range(w):
            out[i, k] = buf[s + pick[k]]
    return out


def matching(buf: np.ndarray, starts: np.ndarray, tpl: Template) -> np.ndarray:
    """Which payloads ``buf[s:s + tpl.length]`` (s in ``starts``) share the template's structure.

    The same as ``(rows[:, tpl.positions] == tpl.expected).all(axis=1)`` on the stacked payloads.
    """
    if tpl.prefix is not None:
        return _match_prefix(buf, starts, tpl.prefix, tpl.mask)
    return _match(buf, starts, tpl.positions, tpl.expected)


def extract(buf: np.ndarray, starts: np.ndarray, tpl: Template) -> list[np.ndarray | None]:
    """Per field: its value in each payload (float64, in ``starts`` order), None when absent.

    The same numbers as the decoder's Python values through ``np.array(..., dtype=float)``:
    integers and float32 converted exactly as numpy converts them, booleans 0.0 / 1.0.
    """
    picked = _pick(buf, starts, tpl.pick)  # (m, w): the leaves' bytes, payload by payload
    m, w = picked.shape
    out: list[np.ndarray | None] = []
    col = 0
    for leaf in tpl.leaves:
        if leaf is None:
            out.append(None)
            continue
        raw = np.ndarray(shape=(m,), dtype=leaf.dtype, buffer=picked, offset=col, strides=(w,))
        col += raw.itemsize
        if leaf.is_bool:
            out.append((raw != 0).astype(np.float64))
        else:
            with np.errstate(invalid="ignore"):  # a float32 signalling NaN is quieted, as struct does
                out.append(raw.astype(np.float64))
    return out

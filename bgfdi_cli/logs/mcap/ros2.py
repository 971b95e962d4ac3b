"""What rosbag2 adds to MCAP: per-message compression, its metadata record, rosbags' decoder.

* rosbag2's compression mode "message" stores each payload as a zstd frame (magic ``28 b5 2f
  fd``; a CDR payload starts with ``00``): :func:`decompress_payloads` restores the CDR bytes of
  a batch before decoding.
* rosbag2 writes its ``metadata.yaml`` into a metadata record ``rosbag2`` (key
  ``serialized_metadata``); :func:`rosbag2_summary` keeps a few lines of it.
* :func:`rosbags_decoder` decodes one payload with rosbags' deserializer, for types or payloads
  bgfdi's own decoder (:mod:`bgfdi_cli.logs._cdr`) does not handle.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"


class PayloadError(ValueError):
    """A payload that cannot be restored; ``index`` is its position in the batch."""

    def __init__(self, index: int, why: str) -> None:
        super().__init__(why)
        self.index = index


def decompress_payloads(data: bytes | memoryview, starts: np.ndarray,
                        ends: np.ndarray) -> tuple[bytes | memoryview, np.ndarray, np.ndarray]:
    """The batch with every zstd-framed payload decompressed (the others unchanged).

    Payload i is ``data[starts[i]:ends[i]]``; returns ``(data, starts, ends)`` of the same
    payloads, the input itself when none is compressed. Raises :class:`PayloadError` naming the
    first payload whose frame does not decompress.
    """
    buf = np.frombuffer(data, dtype=np.uint8)
    long = (ends - starts) >= 4
    magic = np.frombuffer(ZSTD_MAGIC, dtype=np.uint8)
    zipped = np.zeros(starts.shape[0], dtype=bool)
    cand = np.flatnonzero(long)
    if cand.size:
        head = buf[starts[cand][:, None] + np.arange(4)]
        zipped[cand] = (head == magic).all(axis=1)
    if not zipped.any():
        return data, starts, ends
    import zstandard

    dctx = zstandard.ZstdDecompressor()
    parts: list[bytes] = []
    sl, el, zl = starts.tolist(), ends.tolist(), zipped.tolist()
    raw = bytes(data)
    for i, (s, e, z) in enumerate(zip(sl, el, zl, strict=True)):
        if not z:
            parts.append(raw[s:e])
            continue
        obj = dctx.decompressobj()
        try:
            parts.append(obj.decompress(raw[s:e]))
        except zstandard.ZstdError as exc:
            raise PayloadError(i, f"zstd-compressed payload does not decompress ({exc})") from None
        if not obj.eof:
            raise PayloadError(i, "zstd-compressed payload does not decompress (frame cut short)")
    sizes = np.fromiter(map(len, parts), dtype=np.int64, count=len(parts))
    new_ends = np.cumsum(sizes)
    return b"".join(parts), new_ends - sizes, new_ends


def rosbag2_summary(serialized: str) -> dict[str, str]:
    """A few lines of rosbag2's serialized ``metadata.yaml``: storage, duration, messages,
    compression, topics (name, type, count). Empty when the text is not rosbag2 metadata."""
    from ruamel.yaml import YAML  # rosbags' own YAML library

    try:
        doc = YAML(typ="safe", pure=True).load(serialized)
    except Exception:  # ruamel raises several kinds on text that is not YAML
        return {}
    # metadata.yaml wraps the fields in rosbag2_bagfile_information; the MCAP record does not
    info = doc.get("rosbag2_bagfile_information", doc) if isinstance(doc, Mapping) else None
    if not isinstance(info, Mapping) or "storage_identifier" not in info:
        return {}
    out: dict[str, str] = {}

    def put(key: str, value: Any) -> None:
        if value not in (None, ""):
            out[key] = str(value)

    put("version", info.get("version"))
    put("ros_distro", info.get("ros_distro"))
    put("storage", info.get("storage_identifier"))
    dur = info.get("duration")
    if isinstance(dur, Mapping) and isinstance(dur.get("nanoseconds"), int):
        put("duration_s", f"{dur['nanoseconds'] / 1e9:.3f}")
    put("messages", info.get("message_count"))
    comp = info.get("compression_format")
    if comp:
        put("compression", f"{comp} per {str(info.get('compression_mode', '')).lower() or '?'}")
    topics = []
    for t in info.get("topics_with_message_count") or []:
        meta = t.get("topic_metadata") if isinstance(t, Mapping) else None
        if isinstance(meta, Mapping):
            topics.append(f"{meta.get('name')} ({meta.get('type')}, {t.get('message_count')})")
    put("topics", ", ".join(topics))
    return out


def _idl_types(text: str) -> dict[str, Any]:
    """rosbags' types of a ``ros2idl`` schema: ``IDL: name`` blocks between ``=`` lines, or one
    IDL. Preprocessor lines (rosidl's ``#include``) are dropped: rosbags' parser refuses them, and
    every included type is a block of the schema."""
    from rosbags.typesys import get_types_from_idl

    def parse(idl: str) -> Any:
        return get_types_from_idl("\n".join(ln for ln in idl.splitlines() if not ln.lstrip().startswith("#")))

    sep = "=" * 80 + "\n"
    if not text.startswith(f"{sep}IDL: "):
        return dict(parse(text))
    typs: dict[str, Any] = {}
    for block in text.split(sep)[1:]:
        _, idl = block.split("\n", 1)
        typs.update(parse(idl))
    return typs


def rosbags_decoder(schema_name: str, text: str, encoding: str = "ros2msg") -> Callable[[bytes], Any]:
    """One payload → nested dicts and lists with rosbags' deserializer (``ros2msg`` or
    ``ros2idl`` schema text).

    Raises ``ValueError`` when rosbags cannot parse the schema; the returned function raises
    ``ValueError`` when a payload does not decode.
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    name = schema_name.strip()
    if "/msg/" not in name and name.count("/") == 1:
        name = name.replace("/", "/msg/")
    try:
        store = get_typestore(Stores.EMPTY)
        store.register(_idl_types(text) if encoding == "ros2idl" else get_types_from_msg(text, name))
        store.get_msgdef(name)
    except Exception as exc:  # rosbags raises several kinds on a schema it cannot read
        raise ValueError(f"rosbags cannot read the schema ({type(exc).__name__}: {exc})") from None

    def plain(obj: Any) -> Any:
        if hasattr(obj, "__msgtype__"):
            names = [f for f, _ in store.fielddefs[obj.__msgtype__][1]]
            if names == ["structure_needs_at_least_one_member"]:
                return {}
            return {f: plain(getattr(obj, f)) for f in names}
        if isinstance(obj, np.ndarray):
            return obj.tolist()
        if isinstance(obj, list):
            return [plain(v) for v in obj]
        return obj

    def decode(data: bytes) -> Any:
        try:
            return plain(store.deserialize_cdr(data, name))
        except Exception as exc:  # struct, index, unicode errors on a payload that does not fit
            raise ValueError(f"{type(exc).__name__}: {exc}") from None

    return decode


class CdrChannel:
    """The decoders of one CDR channel: bgfdi's own (per message, and its tracer for the batch
    path) when it reads the schema, rosbags' deserializer otherwise and for payloads bgfdi's
    decoder refuses (``fallbacks`` counts them).

    Raises ``ValueError`` naming the schema when neither reads it.
    """

    def __init__(self, name: str, encoding: str, text: str) -> None:
        from bgfdi_cli.logs._cdr import CdrError, make_decoder, make_tracer

        self._own: Callable[[bytes], Any] | None = None
        self.tracer: Callable[[bytes], Any] | None = None
        self._rosbags: Callable[[bytes], Any] | None = None
        self._args = (name, text, encoding)
        self.fallbacks = 0
        why = ""
        if encoding == "ros2msg":
            try:
                self._own, self.tracer = make_decoder(name, text), make_tracer(name, text)
                if "wstring" in text:
                    raise CdrError("wstring fields are not supported")
            except CdrError as exc:
                self._own = self.tracer = None
                why = str(exc)
        if self._own is None:
            try:
                self._rosbags = rosbags_decoder(*self._args)
            except ValueError as exc:
                raise ValueError(why or str(exc)) from None

    def decode(self, payload: bytes) -> Any:
        """One payload; raises ``CdrError`` (bgfdi's decoder's, when both refuse it)."""
        from bgfdi_cli.logs._cdr import CdrError

        if self._own is not None:
            try:
                return self._own(payload)
            except CdrError as exc:
                first = exc
            if self._rosbags is None:
                try:
                    self._rosbags = rosbags_decoder(*self._args)
                except ValueError:
                    self._rosbags = _refuse
            try:
                msg = self._rosbags(payload)
            except ValueError:
                raise first from None
            self.fallbacks += 1
            return msg
        try:
            msg = self._rosbags(payload)  # type: ignore[misc]
        except ValueError as exc:
            raise CdrError(f"rosbags cannot decode it ({exc})") from None
        self.fallbacks += 1
        return msg


def _refuse(payload: bytes) -> Any:
    raise ValueError("no rosbags decoder")

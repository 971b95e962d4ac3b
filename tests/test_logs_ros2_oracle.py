"""bgfdi's CDR decoders (per message and batch) against rosbags' serializer and deserializer, and
against mcap-ros2-support's decoder (the one Foxglove's MCAP tools use) on the same payloads.

Every message type of rosbags' ROS 2 Humble store and rosbag2's test_msgs (constants-only types,
arrays of messages, bounded sequences) plus a custom type holding ``std_msgs/Empty``: payloads are
rosbags' ``serialize_cdr`` of random messages, the expected values rosbags' ``deserialize_cdr``.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from _support.ros2 import message, numeric_leaves, plain, schema, typestore, write_mcap

from bgfdi_cli.logs._cdr import make_decoder
from bgfdi_cli.logs.mcap.canonical import T0_NS
from bgfdi_cli.logs.mcap.reader import read_mcap_raw

TS = typestore()
TYPES = sorted(TS.types)


def same(a, b) -> bool:
    """Equal values, NaN equal to NaN, -0.0 distinct from 0.0; bools and ints alike."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        if isinstance(a, str) or isinstance(b, str):
            return False
        fa, fb = float(a), float(b)
        return (math.isnan(fa) and math.isnan(fb)) or (fa == fb and math.copysign(1, fa) == math.copysign(1, fb))
    return a == b


def test_every_type_decodes_as_rosbags_deserializes_it():
    rng = np.random.default_rng(3)
    checked = 0
    for name in TYPES:
        dec = make_decoder(name, schema(TS, name))
        for k in range(4):
            msg = message(TS, name, rng, random.Random(k))
            raw = bytes(TS.serialize_cdr(msg, name, little_endian=k != 2))
            want = plain(TS, TS.deserialize_cdr(raw, name))
            got = dec(raw)
            assert same(got, want), (name, k, got, want)
            checked += 1
    assert checked == 4 * len(TYPES) and len(TYPES) > 150


def test_an_empty_struct_takes_its_placeholder_byte():
    """``std_msgs/Empty`` inside a custom type: the fields after it read their own values."""
    name = "bgfdi_test/msg/WithEmpty"
    cls, empty = TS.types[name], TS.types["std_msgs/msg/Empty"]
    hdr, stamp = TS.types["std_msgs/msg/Header"], TS.types["builtin_interfaces/msg/Time"]
    msg = cls(nothing=empty(), after=2.5, nothings=[empty(), empty()], small=7, last=-1.25,
              header=hdr(stamp=stamp(sec=12, nanosec=345), frame_id="base"))
    raw = bytes(TS.serialize_cdr(msg, name))
    assert make_decoder(name, schema(TS, name))(raw) == {
        "nothing": {}, "after": 2.5, "nothings": [{}, {}], "small": 7, "last": -1.25,
        "header": {"stamp": {"sec": 12, "nanosec": 345}, "frame_id": "base"}}


@pytest.mark.parametrize("chunked", [True, False])
def test_batch_reader_on_every_type_equals_rosbags(tmp_path, chunked):
    """One topic per type, 24 messages of one structure (the batch path) and 3 of others; up to
    12 numeric fields per topic mapped; the reader's columns equal rosbags' decoded values."""
    rng = np.random.default_rng(5)
    topics, messages, expected, mcap_map = [], [], {}, {}
    for c, name in enumerate(TYPES):
        topic = f"/t{c}"
        topics.append((topic, name))
        decoded = []
        for k in range(27):
            msg = message(TS, name, rng, random.Random(c if k < 24 else 1000 + k))
            raw = bytes(TS.serialize_cdr(msg, name, little_endian=k % 9 != 4))
            t = T0_NS + k * 1_000_000 + c
            messages.append((c, t, raw))
            decoded.append(plain(TS, TS.deserialize_cdr(raw, name)))
        leaves = [p for p, _ in numeric_leaves(decoded[0])]
        for p in leaves[:: max(1, len(leaves) // 12)][:12]:
            # a field absent from odd structures: NaN there (no joint names in these paths)
            values = [dict(numeric_leaves(d)).get(p, math.nan) for d in decoded]
            mcap_map[f"{topic} {p}"] = (topic, p)
            expected[f"{topic} {p}"] = np.array(values)
    messages.sort(key=lambda m: m[1])
    path = tmp_path / "types.mcap"
    write_mcap(path, TS, topics, messages, chunk_size=1 << 16, use_chunking=chunked)
    raw = read_mcap_raw(str(path), mcap_map, "")
    got = {sig: v for src in raw.sources for sig, v in src.signals.items()}
    assert len(expected) > 700
    missing = sorted(set(expected) - set(got))
    assert not missing
    for sig, want in expected.items():
        np.testing.assert_array_equal(got[sig], want, err_msg=sig)


def _attrs(o):
    """mcap-ros2-support's decoded message as plain data (its messages are slotted objects)."""
    if isinstance(o, list | tuple):
        return [_attrs(x) for x in o]
    if isinstance(o, bytes | bytearray):
        return list(o)
    if hasattr(o, "__slots__") and not isinstance(o, int | float | str):
        return {k: _attrs(getattr(o, k)) for k in o.__slots__}
    return o


def _same_but_char_sign(a, b) -> bool:
    """:func:`same`, except that mcap-ros2-support reads ROS 2 ``char`` as int8 where rosidl
    defines it as uint8 (bgfdi and rosidl: 211, mcap-ros2-support: -45); any other difference
    fails."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_but_char_sign(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_but_char_sign(x, y) for x, y in zip(a, b, strict=True))
    if type(a) is int and type(b) is int and a != b:
        return 128 <= a <= 255 and b == a - 256
    return same(a, b)


def test_every_type_decodes_as_mcap_ros2_support_decodes_it():
    from mcap_ros2._dynamic import generate_dynamic

    rng = np.random.default_rng(11)
    checked = 0
    for name in TYPES:
        theirs = generate_dynamic(name, schema(TS, name))[name]
        mine = make_decoder(name, schema(TS, name))
        for k in range(3):
            msg = message(TS, name, rng, random.Random(100 + k))
            raw = bytes(TS.serialize_cdr(msg, name, little_endian=k != 1))
            got, want = mine(raw), _attrs(theirs(raw))
            assert _same_but_char_sign(got, want), (name, k, got, want)
            checked += 1
    assert checked == 3 * len(TYPES) and len(TYPES) > 150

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
    # a drive logger's own stamped type (the standard arrays have no header)
    "bgfdi_test/msg/MotorVoltages": "std_msgs/Header header\nfloat64[4] voltage\n",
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
               compression: str = "zstd", use_chunking: bool = True, **writer_options: Any) -> None:
    """An MCAP file through mcap's ``Writer``: ``topics`` (topic, type) become channels 0..k-1
    with ``ros2msg`` schemas; ``messages`` are ``(channel index, log_time ns, CDR payload)``.
    ``publish_time`` = ``log_time``; chunk CRCs as mcap's Writer computes them
    (``writer_options`` go to it: ``enable_crcs``, ``enable_data_crcs``…)."""
    from mcap.writer import CompressionType, Writer

    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
    with open(path, "wb") as fh:
        w = Writer(fh, compression=comp, chunk_size=chunk_size, use_chunking=use_chunking, **writer_options)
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


def drive_messages(ts: Any, log: Any, *, t0_ns: int, jitter_ns: int = 0, seed: int = 0,
                   per_wheel: bool = False, odom_every: int = 20) -> tuple[list[tuple[str, str]],
                                                                       list[tuple[int, int, bytes]]]:
    """A drive logger's ROS 2 topics for ``log`` (a :class:`bgfdi_cli.logs.Log`), rosbags-serialized.

    ``/joint_states`` (sensor_msgs/JointState: ``wheel_<w>`` and ``motor_<w>`` positions, the
    armature currents as the motors' efforts), ``/motor_voltage`` (bgfdi_test/MotorVoltages: a
    header and ``voltage[4]``, fl fr rl rr) and ``/odom`` (nav_msgs/Odometry every ``odom_every`` samples: speed, yaw rate).
    ``header.stamp`` is the sample time ``t0_ns + round(time·1e9)`` exactly; ``log_time`` is that
    plus a seeded receive delay uniform in [0, ``jitter_ns``]. ``per_wheel``: one JointState per
    wheel driver (names ``wheel_<w>``, ``motor_<w>``), all four at the sample's stamp.
    Returns the topics ``(topic, type)`` and the messages ``(channel, log_time, payload)``, in
    log_time order.
    """
    from bgfdi_cli import WHEELS

    rng = np.random.default_rng(seed)
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    JointState, Voltages = T["sensor_msgs/msg/JointState"], T["bgfdi_test/msg/MotorVoltages"]
    G = {k: T[f"geometry_msgs/msg/{k}"] for k in ("Point", "Quaternion", "Pose", "PoseWithCovariance",
                                                    "Vector3", "Twist", "TwistWithCovariance")}
    Odometry = T["nav_msgs/msg/Odometry"]
    topics = [("/joint_states", "sensor_msgs/msg/JointState"),
              ("/motor_voltage", "bgfdi_test/msg/MotorVoltages"), ("/odom", "nav_msgs/msg/Odometry")]
    stamps = t0_ns + np.round(np.asarray(log.time, dtype=float) * 1e9).astype(np.int64)
    out: list[tuple[int, int, bytes]] = []

    def delay() -> int:
        return int(rng.integers(0, jitter_ns + 1)) if jitter_ns else 0

    for k, ns in enumerate(stamps.tolist()):
        hdr = Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="base_link")
        groups = [[j] for j in range(4)] if per_wheel else [list(range(4))]
        for g in groups:
            names = [f"wheel_{WHEELS[j]}" for j in g] + [f"motor_{WHEELS[j]}" for j in g]
            pos = np.array([log.wheel_angle[k, j] for j in g] + [log.motor_angle[k, j] for j in g])
            eff = np.array([0.0] * len(g) + [log.current[k, j] for j in g])
            js = JointState(header=hdr, name=names, position=pos, velocity=np.zeros(0), effort=eff)
            out.append((0, ns + delay(), bytes(ts.serialize_cdr(js, topics[0][1]))))
        mv = Voltages(header=hdr, voltage=np.array(log.voltage[k], dtype=float))
        out.append((1, ns + delay(), bytes(ts.serialize_cdr(mv, topics[1][1]))))
        if k % odom_every == 0 and "speed" in log.vehicle:
            twist = G["Twist"](linear=G["Vector3"](x=float(log.vehicle["speed"][k]), y=0.0, z=0.0),
                               angular=G["Vector3"](x=0.0, y=0.0, z=float(log.vehicle["yaw_rate"][k])))
            pose = G["Pose"](position=G["Point"](x=0.0, y=0.0, z=0.0),
                             orientation=G["Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
            od = Odometry(header=hdr, child_frame_id="base_link",
                          pose=G["PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                          twist=G["TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))
            out.append((2, ns + delay(), bytes(ts.serialize_cdr(od, topics[2][1]))))
    out.sort(key=lambda m: m[1])
    return topics, out


def drive_signal_map(time: str | None = None) -> dict[str, Any]:
    """The ``[signals.mcap]`` table for :func:`drive_messages`' topics (``time``: its time key)."""
    from bgfdi_cli import WHEELS

    m: dict[str, Any] = {}
    for j, w in enumerate(WHEELS):
        m[f"motor_angle_{w}"] = {"topic": "/joint_states", "field": f"position[motor_{w}]"}
        m[f"wheel_angle_{w}"] = {"topic": "/joint_states", "field": f"position[wheel_{w}]"}
        m[f"current_{w}"] = {"topic": "/joint_states", "field": f"effort[motor_{w}]"}
        m[f"voltage_{w}"] = {"topic": "/motor_voltage", "field": f"voltage[{j}]"}
    m["speed"] = {"topic": "/odom", "field": "twist.twist.linear.x"}
    m["yaw_rate"] = {"topic": "/odom", "field": "twist.twist.angular.z"}
    if time is not None:
        m["time"] = time
    return m

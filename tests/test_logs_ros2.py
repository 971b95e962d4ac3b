"""ROS 2 logs (CDR, ros2msg schemas) mapped by the signal map alone (docs/design.md §1.2).

Payloads are rosbags' serialization of the messages (``_writer_types``); the expected values are
the ones written.
"""

from __future__ import annotations

import struct
import tomllib

import numpy as np
import pytest
from _support.logs import synthetic_log
from mcap.writer import Writer
from numpy.testing import assert_allclose

from bgfdi_cli import WHEELS
from bgfdi_cli.config import DEFAULT_CONFIG, parse_config
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import read_log
from bgfdi_cli.logs._cdr import make_decoder, parse_ros2msg
from bgfdi_cli.logs.mcap.canonical import T0_NS

SEP = "\n" + "=" * 80 + "\n"
TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
JOINT_STATE = ("std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
               "float64[] effort\n" + SEP + HEADER + SEP + TIME)
MULTI_ARRAY = ("# an array of doubles\nMultiArrayLayout  layout\nfloat64[]         data\n" + SEP +
               "MSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n" + SEP +
               "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n")
ODOMETRY = ("std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
            "geometry_msgs/TwistWithCovariance twist\n" + SEP + HEADER + SEP + TIME + SEP +
            "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n" + SEP +
            "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n" + SEP +
            "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n" + SEP +
            "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n" + SEP +
            "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n" + SEP +
            "MSG: geometry_msgs/Twist\nVector3  linear\nVector3  angular\n" + SEP +
            "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n")


THING = "int32 A=1\nstring<=8 s\nfloat64[<=3] v\nuint8[4] raw\nfloat32 gain\n"
STATUS = "string text\nfloat64 v\n"


def _writer_types():
    """rosbags' type store of the schemas these tests write: payloads are rosbags' serialization.

    The Mixed type is registered with its ``bool flag`` as a ``uint8``, so that bytes 2 and 255
    can be written (any non-zero byte reads True); every other field is the schema's own.
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.EMPTY)
    typs = {}
    for name, text in [("sensor_msgs/msg/JointState", JOINT_STATE),
                       ("std_msgs/msg/Float64MultiArray", MULTI_ARRAY), ("nav_msgs/msg/Odometry", ODOMETRY),
                       ("test_msgs/msg/Mixed", MIXED.replace("bool flag", "uint8 flag")),
                       ("test_msgs/msg/Flat", FLAT), ("test_msgs/msg/Tail", TAIL), ("pkg/msg/Thing", THING),
                       ("t/msg/S", STATUS)]:
        typs.update(get_types_from_msg(text, name))
    ts.register(typs)
    return ts


def ser(typename: str, little: bool = True, /, **fields) -> bytes:
    """The CDR payload of message ``typename`` with ``fields`` (rosbags' serializer)."""
    return bytes(WTS.serialize_cdr(WTS.types[typename](**fields), typename, little_endian=little))


def _header(ns: int, frame: str = "base_link"):
    T = WTS.types
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                    frame_id=frame)


NAMES = [f"wheel_{w}" for w in WHEELS] + [f"motor_{w}" for w in WHEELS]


def joint_state(log, k: int, ns: int, little: bool = True) -> bytes:
    return ser("sensor_msgs/msg/JointState", little, header=_header(ns), name=NAMES,
               position=np.array([*log.wheel_angle[k], *log.motor_angle[k]], dtype=float),
               velocity=np.zeros(0), effort=np.array([0.0] * 4 + list(log.current[k])))


def multi_array(values) -> bytes:
    T = WTS.types
    layout = T["std_msgs/msg/MultiArrayLayout"](
        dim=[T["std_msgs/msg/MultiArrayDimension"](label="wheel", size=4, stride=4)], data_offset=0)
    return ser("std_msgs/msg/Float64MultiArray", layout=layout, data=np.array(values, dtype=float))


def odometry(ns: int, x: float, speed: float, yaw: float) -> bytes:
    T = {k.rsplit("/", 1)[1]: v for k, v in WTS.types.items() if k.startswith("geometry_msgs/")}
    pose = T["PoseWithCovariance"](pose=T["Pose"](position=T["Point"](x=x, y=0.0, z=0.0),
                                                  orientation=T["Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
                                   covariance=np.zeros(36))
    twist = T["TwistWithCovariance"](twist=T["Twist"](linear=T["Vector3"](x=speed, y=0.0, z=0.0),
                                                      angular=T["Vector3"](x=0.0, y=0.0, z=yaw)),
                                     covariance=np.zeros(36))
    return ser("nav_msgs/msg/Odometry", header=_header(ns), child_frame_id="odom", pose=pose, twist=twist)


def ros2_config():
    doc = tomllib.loads(DEFAULT_CONFIG.read_text())
    m = {}
    for w in WHEELS:
        m[f"motor_angle_{w}"] = {"topic": "/joint_states", "field": f"position[motor_{w}]"}
        m[f"wheel_angle_{w}"] = {"topic": "/joint_states", "field": f"position[wheel_{w}]"}
        m[f"current_{w}"] = {"topic": "/joint_states", "field": f"effort[motor_{w}]"}
    for j, w in enumerate(WHEELS):
        m[f"voltage_{w}"] = {"topic": "/motor_voltage", "field": f"data[{j}]"}
    m["speed"] = {"topic": "/odom", "field": "twist.twist.linear.x"}
    m["yaw_rate"] = {"topic": "/odom", "field": "twist.twist.angular.z"}
    m["x"] = {"topic": "/odom", "field": "pose.pose.position.x"}
    doc["signals"]["mcap"] = m
    return parse_config(doc, "ros2.toml")


def write_ros2(path, log, *, big_endian_every: int = 0, chunked: bool = True) -> None:
    with open(path, "wb") as fh:
        w = Writer(fh, use_chunking=chunked, chunk_size=20_000)
        w.start(profile="ros2", library="test")
        js = w.register_channel("/joint_states", "cdr",
                                w.register_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE.encode()))
        mv = w.register_channel("/motor_voltage", "cdr",
                                w.register_schema("std_msgs/msg/Float64MultiArray", "ros2msg", MULTI_ARRAY.encode()))
        od = w.register_channel("/odom", "cdr",
                                w.register_schema("nav_msgs/msg/Odometry", "ros2msg", ODOMETRY.encode()))
        for k in range(log.n):
            ns = T0_NS + k * 1_000_000
            little = not (big_endian_every and k % big_endian_every == 0)
            w.add_message(js, ns, joint_state(log, k, ns, little), ns)
            w.add_message(mv, ns, multi_array(log.voltage[k]), ns)
            if k % 20 == 0:  # 50 Hz odometry
                w.add_message(od, ns, odometry(ns, 0.01 * k, float(log.speed[k]), float(log.yaw_rate[k])), ns)
        w.finish()


@pytest.mark.parametrize("chunked", [True, False])
def test_ros2_joint_state_and_odometry_through_the_signal_map(tmp_path, chunked):
    log = synthetic_log(n=301, seed=11)
    p = tmp_path / "ros2.mcap"
    write_ros2(p, log, big_endian_every=7, chunked=chunked)
    back = read_log(p, ros2_config())
    assert_allclose(back.time, log.time, atol=1e-12)
    for stem in ("voltage", "current", "motor_angle", "wheel_angle"):
        assert_allclose(getattr(back, stem), getattr(log, stem), rtol=0, atol=0, err_msg=stem)
    t = log.time
    assert_allclose(back.speed[::20], log.speed[::20], atol=0)
    # 50 Hz odometry interpolated linearly: between samples, within the interpolation error
    interp = np.interp(t, t[::20], log.speed[::20])
    assert_allclose(back.speed, interp, atol=1e-12)
    assert_allclose(back.vehicle["x"], 0.01 * np.arange(301), atol=1e-9)
    assert {s.name: s.n_samples for s in back.provenance.sources} == {
        "/joint_states": 301, "/motor_voltage": 301, "/odom": 16}
    assert "heading" not in back.vehicle and "y" not in back.vehicle


def test_ros2msg_parsing_constants_defaults_bounded_arrays():
    defs = parse_ros2msg("pkg/msg/Thing", "int32 A=1\nstring<=8 s\nfloat64[<=3] v\nuint8[4] raw\n"
                         "float32 gain 2.0  # a default\n")
    assert defs == {"pkg/Thing": [("string", "s", None), ("float64", "v", -1), ("uint8", "raw", 4),
                                  ("float32", "gain", None)]}
    dec = make_decoder("pkg/msg/Thing", THING)
    data = ser("pkg/msg/Thing", s="ab", v=np.array([1.5, -2.0]), raw=np.array([1, 2, 3, 4], dtype=np.uint8),
               gain=0.25)
    assert dec(data) == {"s": "ab", "v": [1.5, -2.0], "raw": [1, 2, 3, 4], "gain": 0.25}


def test_ros2_errors_are_log_errors(tmp_path):
    log = synthetic_log(n=80)
    p = tmp_path / "short.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start()
        cid = w.register_channel("/joint_states", "cdr",
                                 w.register_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE.encode()))
        for k in range(80):
            data = joint_state(log, k, T0_NS + k)
            w.add_message(cid, T0_NS + k * 1000, data[:-9] if k == 33 else data, T0_NS + k * 1000)
        w.finish()
    with pytest.raises(LogError, match=rf"/joint_states: message at log_time {T0_NS + 33000} ns: payload too short"):
        read_log(p, ros2_config())
    p2 = tmp_path / "noschema.mcap"
    with open(p2, "wb") as fh:
        w = Writer(fh)
        w.start()
        cid = w.register_channel("/joint_states", "cdr", 0)
        w.add_message(cid, T0_NS, joint_state(log, 0, T0_NS), T0_NS)
        w.finish()
    with pytest.raises(LogError, match="CDR messages need a 'ros2msg' or 'ros2idl' schema"):
        read_log(p2, ros2_config())


# ----------------------------------------------------------------------------------------------
# batch (traced) decoding of CDR channels == message-by-message decoding, bit for bit

INNER = "MSG: test_msgs/Inner\nfloat64 x\nint16 y\n"
MIXED = ("std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat32[] velocity\n"
         "int8 i8\nuint8 u8\nint16 i16\nuint16 u16\nint32 i32\nuint32 u32\nint64 i64\nuint64 u64\n"
         "bool flag\nfloat32 f32\nuint16[3] triple\nInner inner\nInner[] inners\nstring label\n"
         "float64 last\n" + SEP + HEADER + SEP + TIME + SEP + INNER)
FLAT = "float64 a\nint32 b\nbool c\nfloat32 d\n"
TAIL = "float64[40] pad\nstring tail\nfloat64 v\n"  # the structure at the end of the payload
WTS = _writer_types()
INTS = {"i8": ("b", 8, True), "u8": ("B", 8, False), "i16": ("h", 16, True), "u16": ("H", 16, False),
        "i32": ("i", 32, True), "u32": ("I", 32, False), "i64": ("q", 64, True), "u64": ("Q", 64, False)}
MIXED_FIELDS = {
    "pos_fl": "position[wheel_fl]", "pos_rr": "position[wheel_rr]", "pos_2": "position[2]",
    "pos_last": "position[-1]", "vel_0": "velocity[0]", "vel_1": "velocity[1]",
    **{k: k for k in INTS}, "flag": "flag", "f32": "f32", "triple_1": "triple[1]",
    "inner_x": "inner.x", "inner_y": "inner.y", "inners_0_x": "inners[0].x", "inners_1_y": "inners[1].y",
    "sec": "header.stamp.sec", "nanosec": "header.stamp.nanosec", "last": "last",
    "absent": "position[wheel_zz]",
}
NAME_LISTS = [["wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"],
              ["wheel_rr", "wheel_rl", "wheel_fr", "wheel_fl"],  # same lengths, other order
              ["wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr", "wheel_xx"],
              ["wheel_fr", "wheel_rl", "wheel_rr"]]  # no wheel_fl


def f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def random_mixed(rng, k: int, ns: int) -> tuple[dict, bool]:
    """A Mixed message as plain Python values (the oracle) and its byte order: mostly one
    structure per 300-message segment, with a few odd messages (lengths, names, strings, order)."""
    seg = k // 300
    odd = rng.random() < 0.06
    names = list(NAME_LISTS[seg % len(NAME_LISTS)])
    if odd and rng.random() < 0.5:
        names = list(NAME_LISTS[int(rng.integers(len(NAME_LISTS)))])
    npos = len(names) if not (odd and rng.random() < 0.4) else int(rng.integers(0, 7))
    pos = [float(v) for v in rng.normal(0, 100, npos)]
    if npos and rng.random() < 0.05:
        pos[int(rng.integers(npos))] = float(rng.choice([-0.0, np.nan, np.inf]))
    nvel = 2 if not (odd and rng.random() < 0.4) else int(rng.integers(0, 4))
    vel = [f32(float(v)) for v in rng.normal(0, 10, nvel)]
    msg = {"stamp": (ns // 10**9, ns % 10**9), "frame_id": "base_link" if rng.random() > 0.02 else "odom",
           "name": names, "position": pos, "velocity": vel}
    for key, (_, bits, signed) in INTS.items():
        lo, hi = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2**bits - 1)
        extreme = rng.random() < 0.1
        msg[key] = ((lo, hi)[int(rng.integers(2))] if extreme else
                    int(rng.integers(lo, hi, endpoint=True, dtype=np.int64 if signed else np.uint64)))
    msg["flag"] = int(rng.choice([0, 1, 2, 255]))  # any non-zero byte is True
    msg["f32"] = f32(float(rng.choice([rng.normal(), np.nan, -np.inf, -0.0], p=[0.94, 0.02, 0.02, 0.02])))
    msg["triple"] = [int(v) for v in rng.integers(0, 2**16, 3)]
    msg["inner"] = (float(rng.normal()), int(rng.integers(-(2**15), 2**15)))
    ninn = 2 if not (odd and rng.random() < 0.4) else int(rng.integers(0, 4))
    msg["inners"] = [(float(rng.normal()), int(rng.integers(-(2**15), 2**15))) for _ in range(ninn)]
    msg["label"] = "base" if not (odd and rng.random() < 0.3) else "l" * int(rng.integers(0, 12))
    msg["last"] = float(rng.normal())
    little = not (seg % 5 == 3 or rng.random() < 0.03)
    return msg, little


def mixed_payload(msg: dict, little: bool) -> bytes:
    inner = WTS.types["test_msgs/msg/Inner"]
    return ser("test_msgs/msg/Mixed", little, header=_header(msg["stamp"][0] * 10**9 + msg["stamp"][1], msg["frame_id"]),
               name=list(msg["name"]), position=np.array(msg["position"], dtype=np.float64),
               velocity=np.array(msg["velocity"], dtype=np.float32), **{key: msg[key] for key in INTS},
               flag=msg["flag"], f32=msg["f32"], triple=np.array(msg["triple"], dtype=np.uint16),
               inner=inner(x=msg["inner"][0], y=msg["inner"][1]),
               inners=[inner(x=x, y=y) for x, y in msg["inners"]], label=msg["label"], last=msg["last"])


def mixed_oracle(msg: dict, sig: str) -> float:
    """The value the signal map's field gives for ``msg``, None when absent (written out by hand)."""
    def at(seq, j):
        return seq[j] if -len(seq) <= j < len(seq) else None

    names, pos = msg["name"], msg["position"]
    by_name = {"pos_fl": "wheel_fl", "pos_rr": "wheel_rr", "absent": "wheel_zz"}
    if sig in by_name:
        v = at(pos, names.index(by_name[sig])) if by_name[sig] in names else None
    else:
        v = {"pos_2": lambda: at(pos, 2), "pos_last": lambda: at(pos, -1),
             "vel_0": lambda: at(msg["velocity"], 0), "vel_1": lambda: at(msg["velocity"], 1),
             "flag": lambda: float(msg["flag"] != 0), "triple_1": lambda: msg["triple"][1],
             "inner_x": lambda: msg["inner"][0], "inner_y": lambda: msg["inner"][1],
             "inners_0_x": lambda: (at(msg["inners"], 0) or (None,))[0],
             "inners_1_y": lambda: (at(msg["inners"], 1) or (None, None))[1],
             "sec": lambda: msg["stamp"][0], "nanosec": lambda: msg["stamp"][1]}.get(sig, lambda: msg[sig])()
    return None if v is None else float(v)


def write_mixed(path, n: int, seed: int, *, chunked: bool = True):
    """/mixed (every type, changing structures), /plain (flat, plain keys), /odom (nested), interleaved."""
    rng = np.random.default_rng(seed)
    oracle: dict[str, list] = {"/mixed": [], "/plain": [], "/odom": [], "/tail": []}
    with open(path, "wb") as fh:
        w = Writer(fh, use_chunking=chunked, chunk_size=40_000)
        w.start(profile="ros2", library="test")
        mx = w.register_channel("/mixed", "cdr", w.register_schema("test_msgs/msg/Mixed", "ros2msg", MIXED.encode()))
        pl = w.register_channel("/plain", "cdr", w.register_schema("test_msgs/msg/Flat", "ros2msg", FLAT.encode()))
        od = w.register_channel("/odom", "cdr", w.register_schema("nav_msgs/msg/Odometry", "ros2msg", ODOMETRY.encode()))
        tl = w.register_channel("/tail", "cdr", w.register_schema("test_msgs/msg/Tail", "ros2msg", TAIL.encode()))
        for k in range(n):
            ns = T0_NS + k * 1_000_000
            msg, little = random_mixed(rng, k, ns)
            w.add_message(mx, ns, mixed_payload(msg, little), ns)
            oracle["/mixed"].append(msg)
            flat = (float(rng.normal()), int(rng.integers(-(2**31), 2**31)), int(rng.integers(0, 2)),
                    f32(float(rng.normal())))
            data = ser("test_msgs/msg/Flat", k % 400 < 350, a=flat[0], b=flat[1], c=bool(flat[2]), d=flat[3])
            w.add_message(pl, ns + 1, data, ns + 1)
            oracle["/plain"].append(flat)
            if k % 2 == 0:
                tail = ("ok", "no", "okay", "")[int(rng.choice(4, p=[0.9, 0.04, 0.03, 0.03]))]
                pad, v = [float(x) for x in rng.normal(0, 1, 40)], float(rng.normal())
                data = ser("test_msgs/msg/Tail", pad=np.array(pad), tail=tail, v=v)
                w.add_message(tl, ns + 3, data, ns + 3)
                oracle["/tail"].append((pad[3], v))
            if k % 3 == 0:
                odo = (float(rng.normal()), float(rng.normal()), float(rng.normal()))
                w.add_message(od, ns + 2, odometry(ns, *odo), ns + 2)
                oracle["/odom"].append(odo)
        w.finish()
    return oracle


MIXED_MAP = {**{f"m_{s}": ("/mixed", f) for s, f in MIXED_FIELDS.items()},
             "p_a": ("/plain", "a"), "p_b": ("/plain", "b"), "p_c": ("/plain", "c"), "p_d": ("/plain", "d"),
             "o_x": ("/odom", "pose.pose.position.x"), "o_v": ("/odom", "twist.twist.linear.x"),
             "o_w": ("/odom", "twist.twist.angular.z"), "t_p": ("/tail", "pad[3]"), "t_v": ("/tail", "v")}


def read_raw(path, mcap_map, monkeypatch, *, per_message: bool):
    """Sources of ``read_mcap_raw`` (name → (time, signals)) and how many payloads were decoded
    one by one; ``per_message`` disables the batch path."""
    from bgfdi_cli.logs import _cdr
    from bgfdi_cli.logs.mcap import reader, topics

    decoded = [0]
    real = _cdr.make_decoder

    def counting(name, text):
        dec = real(name, text)

        def one(data):
            decoded[0] += 1
            return dec(data)
        return one

    with monkeypatch.context() as mp:
        mp.setattr(_cdr, "make_decoder", counting)
        if per_message:
            mp.setattr(topics, "CDR_BATCH_MIN", 10**12)
        raw = reader.read_mcap_raw(str(path), mcap_map, "")
    return {s.name: (s.time, s.signals) for s in raw.sources}, decoded[0]


def assert_bitwise(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for topic in a:
        (ta, sa), (tb, sb) = a[topic], b[topic]
        assert ta.tobytes() == tb.tobytes(), topic
        assert sa.keys() == sb.keys(), topic
        for sig in sa:
            assert sa[sig].dtype == sb[sig].dtype == np.float64
            assert sa[sig].tobytes() == sb[sig].tobytes(), sig


@pytest.mark.parametrize(("seed", "chunked"), [(1, True), (2, True), (3, False)])
def test_cdr_batch_path_equals_per_message_path_bitwise(tmp_path, monkeypatch, seed, chunked):
    n = 2400
    p = tmp_path / "mixed.mcap"
    oracle = write_mixed(p, n, seed, chunked=chunked)
    fast, fast_decoded = read_raw(p, MIXED_MAP, monkeypatch, per_message=False)
    slow, slow_decoded = read_raw(p, MIXED_MAP, monkeypatch, per_message=True)
    total = sum(len(v) for v in oracle.values())
    assert slow_decoded == total
    assert fast_decoded < 0.2 * total  # the batch path did the work: only odd payloads one by one
    assert_bitwise(fast, slow)
    # and both are the values written (an oracle independent of the decoder)
    # fields addressed by a joint name that some messages lack: a stream of the messages naming
    # the joint; the other fields: every message, NaN where a message lacks the field
    mixed = {k: (t, v) for name, (t, sig) in fast.items() if name.startswith("/mixed")
             for k, v in sig.items()}
    assert sorted(n for n in fast if n.startswith("/mixed")) == ["/mixed", "/mixed [wheel_fl]", "/mixed [wheel_rr]"]
    assert "m_absent" not in mixed  # position[wheel_zz] never resolves: not seen
    n_mixed = len(oracle["/mixed"])
    for s in MIXED_FIELDS:
        if s == "absent":
            continue
        want = [(k, mixed_oracle(m, s)) for k, m in enumerate(oracle["/mixed"])]
        t, got = mixed[f"m_{s}"]
        if s in ("pos_fl", "pos_rr"):
            want = [(k, v) for k, v in want if v is not None]
        np.testing.assert_array_equal(got, [np.nan if v is None else v for _, v in want], err_msg=s)
        assert_allclose(t, [k * 1e-3 for k, _ in want], atol=1e-12, rtol=0)
    assert mixed["m_pos_fl"][0].size < n_mixed - 100 and np.isnan(mixed["m_pos_fl"][1]).any()
    assert mixed["m_inners_1_y"][0].size == n_mixed and np.isnan(mixed["m_inners_1_y"][1]).any()
    _, sig = fast["/plain"]
    for j, s in enumerate("abcd"):
        np.testing.assert_array_equal(sig[f"p_{s}"], [float(v[j]) for v in oracle["/plain"]], err_msg=s)
    _, sig = fast["/odom"]
    for j, s in enumerate("xvw"):
        np.testing.assert_array_equal(sig[f"o_{s}"], [v[j] for v in oracle["/odom"]], err_msg=s)
    _, sig = fast["/tail"]
    for j, s in enumerate("pv"):
        np.testing.assert_array_equal(sig[f"t_{s}"], [v[j] for v in oracle["/tail"]], err_msg=s)


def test_cdr_batch_path_on_the_joint_state_log(tmp_path, monkeypatch):
    """The shipped-style ROS 2 log (JointState by name, Float64MultiArray by number, Odometry
    nested, a big-endian message every 7th): same Log through read_log on both paths."""
    log = synthetic_log(n=1500, seed=5)
    p = tmp_path / "ros2.mcap"
    write_ros2(p, log, big_endian_every=7)
    from bgfdi_cli.logs.mcap import topics

    fast = read_log(p, ros2_config())
    monkeypatch.setattr(topics, "CDR_BATCH_MIN", 10**12)
    slow = read_log(p, ros2_config())
    for stem in ("time", "voltage", "current", "motor_angle", "wheel_angle"):
        assert getattr(fast, stem).tobytes() == getattr(slow, stem).tobytes(), stem
        if stem != "time":
            assert getattr(fast, stem).tobytes() == np.asarray(getattr(log, stem), float).tobytes(), stem
    assert fast.vehicle.keys() == slow.vehicle.keys() == {"speed", "yaw_rate", "x"}
    for k in fast.vehicle:
        assert fast.vehicle[k].tobytes() == slow.vehicle[k].tobytes(), k


def _error_log(path, n: int, damage) -> list[int]:
    log = synthetic_log(n=n, seed=4)
    times = []
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=1 << 20)
        w.start()
        cid = w.register_channel("/joint_states", "cdr",
                                 w.register_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE.encode()))
        for k in range(n):
            ns = T0_NS + k * 1_000_000
            w.add_message(cid, ns, damage(k, joint_state(log, k, ns)), ns)
            times.append(ns)
        w.finish()
    return times


def _frame_len_huge(data: bytes) -> bytes:  # frame_id length 10**6: the same length, another structure
    return data[:12] + struct.pack("<I", 10**6) + data[16:]


@pytest.mark.parametrize(("damage", "first", "why"), [
    # lone short payloads (groups of one): the first in log order is reported
    (lambda k, d: d[:-9] if k == 120 else d[:-3] if k == 150 else d, 120, "payload too short"),
    # a whole group of short payloads (same length, >= CDR_BATCH_MIN), after an odd one
    (lambda k, d: d[:-9] if 100 <= k < 140 else _frame_len_huge(d) if k == 160 else d, 100,
     "payload too short"),
    (lambda k, d: _frame_len_huge(d) if k == 60 else d[:-9] if 100 <= k < 140 else d, 60,
     "payload too short"),
    # a bad CDR header inside the main group (same length), then a short payload
    (lambda k, d: d[:1] + b"\x05" + d[2:] if k == 130 else d[:-1] if k == 131 else d, 130,
     "unsupported CDR representation 0x0005"),
    (lambda k, d: d[:3] if k == 199 else d, 199, "payload shorter than the CDR header"),
])
def test_cdr_errors_identical_on_both_paths(tmp_path, monkeypatch, damage, first, why):
    p = tmp_path / "bad.mcap"
    times = _error_log(p, 200, damage)
    cfg = ros2_config()
    errors = []
    for per_message in (False, True):
        with monkeypatch.context() as mp:
            if per_message:
                from bgfdi_cli.logs.mcap import topics

                mp.setattr(topics, "CDR_BATCH_MIN", 10**12)
            with pytest.raises(LogError, match=rf"/joint_states: message at log_time {times[first]} ns: {why}"):
                read_log(p, cfg)
            try:
                read_log(p, cfg)
            except LogError as exc:
                errors.append(str(exc))
    assert errors[0] == errors[1]


@pytest.mark.parametrize(("field", "why"), [
    ("header.frame_id", "has non-numeric value 'base_link'"),
    ("position", r"has non-numeric value \[-?\d"),
    ("header.stamp", "has non-numeric value {'sec'"),
])
def test_cdr_non_numeric_fields_identical_on_both_paths(tmp_path, monkeypatch, field, why):
    p = tmp_path / "js.mcap"
    times = _error_log(p, 100, lambda k, d: d)
    mcap_map = {"a": ("/joint_states", "position[wheel_fl]"), "b": ("/joint_states", field)}
    from bgfdi_cli.logs.mcap import reader, topics

    errors = []
    for per_message in (False, True):
        with monkeypatch.context() as mp:
            if per_message:
                mp.setattr(topics, "CDR_BATCH_MIN", 10**12)
            with pytest.raises(LogError, match=rf"topic /joint_states, field {field}: message at log_time "
                                               rf"{times[0]} ns {why}") as exc:
                reader.read_mcap_raw(str(p), mcap_map, "")
            errors.append(str(exc.value))
    assert errors[0] == errors[1]


def _skeleton(obj):
    """The decoded message with every number replaced by None: strings, list lengths, keys."""
    if isinstance(obj, dict):
        return {k: _skeleton(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_skeleton(v) for v in obj]
    return obj if isinstance(obj, str) else None


def _leaves(traced, decoded, out):
    if isinstance(traced, dict):
        for k in traced:
            _leaves(traced[k], decoded[k], out)
    elif isinstance(traced, list):
        for a, b in zip(traced, decoded, strict=True):
            _leaves(a, b, out)
    elif not isinstance(traced, str):
        out.append((traced, decoded))


def test_tracer_structure_and_leaves_agree_with_the_decoder():
    """Changing any byte outside the traced structural ranges changes numbers only, and the
    leaves' offsets and dtypes read the decoder's values back."""
    from bgfdi_cli.logs._cdr import Leaf, make_tracer

    dec = make_decoder("test_msgs/msg/Mixed", MIXED)
    tracer = make_tracer("test_msgs/msg/Mixed", MIXED)
    rng = np.random.default_rng(8)
    codes = {"u1": "B", "i1": "b", "i2": "h", "u2": "H", "i4": "i", "u4": "I", "i8": "q", "u8": "Q",
             "f4": "f", "f8": "d"}
    for k in range(200):
        msg, little = random_mixed(rng, int(rng.integers(0, 3000)), T0_NS + k)
        data = mixed_payload(msg, little)
        traced, spans = tracer(data)
        structural = np.zeros(len(data), dtype=bool)
        for a, b in spans:
            structural[a:b] = True
        assert spans[0] == (0, 4) and structural[16:16 + len(msg["frame_id"]) + 1].all()
        free = np.flatnonzero(~structural)
        mutated = bytearray(data)
        for i in rng.choice(free, size=min(25, free.size), replace=False):
            mutated[i] = int(rng.integers(0, 256))
        mutated = bytes(mutated)
        got = dec(mutated)
        assert _skeleton(got) == _skeleton(dec(data)) == _skeleton(traced)
        pairs = []
        _leaves(traced, got, pairs)
        assert pairs and all(isinstance(lf, Leaf) for lf, _ in pairs)
        for lf, v in pairs:
            assert lf.dtype[0] == ("<" if little else ">")
            (raw,) = struct.unpack_from(lf.dtype[0] + codes[lf.dtype[1:]], mutated, lf.offset)
            want = v if not isinstance(v, float) or v == v else None
            if lf.is_bool:
                assert v is (raw != 0)
            elif want is None:
                assert raw != raw
            else:
                assert raw == want and type(raw) is type(v)


@pytest.mark.parametrize("schema", ["mixed", "tail"])
def test_matching_is_the_structural_byte_comparison(schema):
    """Both compiled checks (prefix mask, positions) == numpy's comparison of the structural
    bytes, on payloads with random changes inside and outside the structure."""
    from bgfdi_cli.logs._cdr import compile_path, make_template, make_tracer, matching

    rng = np.random.default_rng(21)
    if schema == "mixed":
        name, text, fields = "test_msgs/msg/Mixed", MIXED, ["position[wheel_fl]", "inner.y"]
        base = mixed_payload(random_mixed(rng, 0, T0_NS)[0], True)
    else:
        name, text, fields = "test_msgs/msg/Tail", TAIL, ["v"]
        base = ser("test_msgs/msg/Tail", pad=np.ones(40), tail="ok", v=2.0)
    tpl = make_template(make_tracer(name, text), base, fields, [compile_path(f) for f in fields])
    assert (tpl.prefix is not None) == (schema == "mixed")  # each check is exercised
    m, n = 400, len(base)
    rows = np.tile(np.frombuffer(base, dtype=np.uint8), (m, 1))
    for i in range(1, m):
        for _ in range(int(rng.integers(0, 3))):  # anywhere, or in the structure
            j = rng.integers(0, n) if rng.random() < 0.5 else rng.choice(tpl.positions)
            rows[i, j] = rng.integers(0, 256)
    gap = 7  # payloads not adjacent in the buffer, at odd offsets
    buf = np.zeros((m, n + gap), dtype=np.uint8)
    buf[:, gap:] = rows
    starts = np.arange(m, dtype=np.int64) * (n + gap) + gap
    want = (rows[:, tpl.positions] == tpl.expected).all(axis=1)
    assert 0.1 < want.mean() < 0.95
    np.testing.assert_array_equal(matching(buf.reshape(-1), starts, tpl), want)


def test_cdr_template_cache_stays_bounded_when_payload_lengths_keep_changing(tmp_path, monkeypatch):
    """A mapped topic with a text field whose length changes (a status line): the structure cache
    keeps at most CDR_KEYS (channel, length) keys, and the values are those of the per-message
    path, bit for bit."""
    from bgfdi_cli.logs.mcap import reader, topics

    path = tmp_path / "status.mcap"
    n_len, per = 3 * topics.CDR_KEYS, 16
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=1 << 16)
        w.start()
        c = w.register_channel("/s", "cdr", w.register_schema("t/msg/S", "ros2msg", STATUS.encode()))
        k = 0
        for L in range(n_len):
            for _ in range(per):
                ns = T0_NS + k * 1000
                # steps of 8 characters: one structure per payload length (padding to the float64)
                w.add_message(c, ns, ser("t/msg/S", text="x" * (20 + 8 * L), v=0.5 * k), ns)
                k += 1
        w.finish()
    made = []

    class Rec(topics.Topics):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            made.append(self)

    monkeypatch.setattr(reader, "Topics", Rec)
    fast, n_fast = read_raw(path, {"v": ("/s", "v")}, monkeypatch, per_message=False)
    assert 0 < len(made[0]._templates) <= topics.CDR_KEYS
    slow, _ = read_raw(path, {"v": ("/s", "v")}, monkeypatch, per_message=True)
    assert_bitwise(fast, slow)
    assert n_fast < 0.2 * n_len * per  # the batch path did the work
    assert_allclose(fast["/s"][1]["v"], 0.5 * np.arange(n_len * per))

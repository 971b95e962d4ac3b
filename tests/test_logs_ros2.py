"""ROS 2 logs (CDR, ros2msg schemas) mapped by the signal map alone (DESIGN §1.2)."""

from __future__ import annotations

import struct
import tomllib

import numpy as np
import pytest
from conftest import synthetic_log
from mcap.writer import Writer
from numpy.testing import assert_allclose

from bgfdi_cli import WHEELS
from bgfdi_cli.config import DEFAULT_CONFIG, parse_config
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import read_log
from bgfdi_cli.logs._cdr import make_decoder, parse_ros2msg
from bgfdi_cli.logs._mcap import T0_NS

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


class Cdr:
    """A CDR (XCDR1) writer written from the spec: alignment relative to the end of the header."""

    def __init__(self, little: bool = True) -> None:
        self.e = "<" if little else ">"
        self.b = bytearray(b"\x00\x01\x00\x00" if little else b"\x00\x00\x00\x00")

    def _align(self, n: int) -> None:
        while (len(self.b) - 4) % n:
            self.b.append(0)

    def put(self, code: str, v) -> Cdr:
        size = struct.calcsize(code)
        self._align(size)
        self.b += struct.pack(self.e + code, v)
        return self

    def string(self, s: str) -> Cdr:
        raw = s.encode() + b"\x00"
        self.put("I", len(raw))
        self.b += raw
        return self

    def doubles(self, xs, fixed: bool = False) -> Cdr:
        if not fixed:
            self.put("I", len(xs))
        if len(xs):
            self._align(8)
            self.b += struct.pack(f"{self.e}{len(xs)}d", *xs)
        return self

    def header(self, ns: int) -> Cdr:
        return self.put("i", ns // 10**9).put("I", ns % 10**9).string("base_link")


NAMES = [f"wheel_{w}" for w in WHEELS] + [f"motor_{w}" for w in WHEELS]


def joint_state(log, k: int, ns: int, little: bool = True) -> bytes:
    c = Cdr(little).header(ns)
    c.put("I", len(NAMES))
    for nm in NAMES:
        c.string(nm)
    c.doubles([*log.wheel_angle[k], *log.motor_angle[k]])
    c.doubles([])
    c.doubles([0.0] * 4 + list(log.current[k]))
    return bytes(c.b)


def multi_array(values) -> bytes:
    c = Cdr()
    c.put("I", 1).string("wheel").put("I", 4).put("I", 4)  # one MultiArrayDimension
    c.put("I", 0)
    return bytes(c.doubles(list(values)).b)


def odometry(ns: int, x: float, speed: float, yaw: float) -> bytes:
    c = Cdr().header(ns).string("odom")
    c.put("d", x).put("d", 0.0).put("d", 0.0)  # position
    c.put("d", 0.0).put("d", 0.0).put("d", 0.0).put("d", 1.0)  # orientation
    c.doubles([0.0] * 36, fixed=True)
    c.put("d", speed).put("d", 0.0).put("d", 0.0).put("d", 0.0).put("d", 0.0).put("d", yaw)
    c.doubles([0.0] * 36, fixed=True)
    return bytes(c.b)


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
    dec = make_decoder("pkg/msg/Thing", "int32 A=1\nstring<=8 s\nfloat64[<=3] v\nuint8[4] raw\nfloat32 gain\n")
    c = Cdr().string("ab").doubles([1.5, -2.0])
    c.b += bytes([1, 2, 3, 4])
    c.put("f", 0.25)
    assert dec(bytes(c.b)) == {"s": "ab", "v": [1.5, -2.0], "raw": [1, 2, 3, 4], "gain": 0.25}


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
    with pytest.raises(LogError, match="CDR messages need a 'ros2msg' schema"):
        read_log(p2, ros2_config())

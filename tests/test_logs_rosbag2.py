"""rosbag2 bags (MCAP storage) as rosbag2 writes them: per-message zstd, metadata, stamps, joints.

Bags are written by rosbags (its rosbag2 ``Writer`` or its CDR serializer framed by mcap's
``Writer``, :mod:`_support.ros2`); the values expected are the log's own.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from _support.logs import log_window, synthetic_log
from _support.ros2 import drive_messages, drive_signal_map, typestore, write_mcap, write_rosbag2
from numpy.testing import assert_allclose

from bgfdi_cli import WHEELS
from bgfdi_cli.config import DEFAULT_CONFIG, load_config, parse_config
from bgfdi_cli.diagnosis import diagnose
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import read_log, write_log
from bgfdi_cli.logs.mcap.canonical import T0_NS
from bgfdi_cli.params import ParameterSet

TS = typestore()


def drive_config(time: str | None = None):
    doc = tomllib.loads(DEFAULT_CONFIG.read_text())
    doc["signals"]["mcap"] = drive_signal_map(time)
    return parse_config(doc, "ros2.toml")


def assert_same_log(back, log) -> None:
    for stem in ("voltage", "current", "motor_angle", "wheel_angle"):
        np.testing.assert_array_equal(getattr(back, stem), getattr(log, stem), err_msg=stem)


def test_per_message_zstd_is_decompressed(tmp_path):
    """rosbag2's compression mode "message": every payload a zstd frame."""
    log = synthetic_log(n=240, seed=2)
    topics, msgs = drive_messages(TS, log, t0_ns=T0_NS)
    path = write_rosbag2(tmp_path / "bag", TS, topics, msgs, per_message_zstd=True)
    assert path.read_bytes().count(b"\x28\xb5\x2f\xfd") >= len(msgs)  # compressed payloads indeed
    back = read_log(path, drive_config())
    assert_same_log(back, log)
    assert_allclose(back.time, log.time, atol=1e-12)


def test_a_damaged_zstd_payload_names_its_message(tmp_path):
    log = synthetic_log(n=40, seed=2)
    topics, msgs = drive_messages(TS, log, t0_ns=T0_NS)
    import zstandard

    bad_at = msgs[30][1]
    msgs = [(c, t, zstandard.ZstdCompressor().compress(d)[:-3] if t == bad_at else d) for c, t, d in msgs]
    path = tmp_path / "bad.mcap"
    write_mcap(path, TS, topics, msgs)
    with pytest.raises(LogError, match=rf"message at log_time {bad_at} ns: zstd-compressed payload does not"):
        read_log(path, drive_config())


SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"




@pytest.mark.parametrize("scenario", ["normal", "current_bias_rl"])
def test_header_stamps_with_receive_jitter_diagnose_as_the_csv(tmp_path, scenario):
    """A 200 Hz bag whose log_time carries up to 1 ms of receive delay and whose header stamps
    are the sample times: with ``time = "header.stamp"`` the diagnosis is the CSV's (verdict,
    residuals and first-alarm times within one sample period). 25 s of a shipped run (its fault,
    if any, from 50 s: 15 s into the window)."""
    cfg = load_config()
    ps = ParameterSet.from_config(cfg)
    log = log_window(read_log(SAMPLES / f"{scenario}.csv.gz", cfg), 35.0, 60.0)
    csv = tmp_path / f"{scenario}.csv"
    write_log(log, csv)
    topics, msgs = drive_messages(TS, log, t0_ns=T0_NS, jitter_ns=1_000_000, seed=9, odom_every=1)
    lt = np.array([t for c, t, _ in msgs if c == 0])
    assert 0.3e6 < np.abs(np.diff(lt) - 5e6).max() <= 1e6  # the receive jitter is there
    path = tmp_path / f"{scenario}.mcap"
    write_mcap(path, TS, topics, msgs)
    back = read_log(path, drive_config("header.stamp"))
    assert_allclose(back.time, log.time, atol=1e-9, rtol=0)
    assert_same_log(back, log)
    want = diagnose(read_log(csv, cfg), ps, None, cfg)
    got = diagnose(back, ps, None, cfg)
    assert got.verdict == want.verdict == ("healthy" if scenario == "normal" else "fault")
    assert [(a.residual, a.wheel) for a in got.alarms] == [(a.residual, a.wheel) for a in want.alarms]
    for a, b in zip(got.alarms, want.alarms, strict=True):
        assert abs(a.start_s - b.start_s) <= log.dt
    if scenario != "normal":
        assert 15.0 <= want.alarms[0].start_s < 15.5


@pytest.mark.parametrize("time", [None, "header.stamp"])
def test_one_joint_state_per_wheel_driver_gathered_per_joint(tmp_path, time):
    """Four drivers publish on /joint_states, each message naming its wheel's two joints: each
    driver's joints are one stream with their own times."""
    log = synthetic_log(n=300, rate=200.0, seed=6)
    topics, msgs = drive_messages(TS, log, t0_ns=T0_NS, per_wheel=True,
                                  jitter_ns=0 if time is None else 900_000, seed=1)
    path = tmp_path / "drivers.mcap"
    write_mcap(path, TS, topics, msgs, chunk_size=1 << 14)
    back = read_log(path, drive_config(time))
    assert_same_log(back, log)
    names = {s.name: s.n_samples for s in back.provenance.sources}
    assert names == {"/motor_voltage": 300, "/odom": 15,
                     **{f"/joint_states [motor_{w}, wheel_{w}]": 300 for w in WHEELS}}


def test_a_topic_without_the_time_field_is_named(tmp_path):
    log = synthetic_log(n=50, rate=200.0, seed=6)
    topics, msgs = drive_messages(TS, log, t0_ns=T0_NS)
    path = tmp_path / "x.mcap"
    write_mcap(path, TS, topics, msgs)
    doc = tomllib.loads(DEFAULT_CONFIG.read_text())
    doc["signals"]["mcap"] = drive_signal_map("header.stamp")
    doc["signals"]["mcap"]["x"] = {"topic": "/odom", "field": "pose.pose.position.x"}
    ok = read_log(path, parse_config(doc, "c.toml"))
    assert ok.n == 50
    doc["signals"]["mcap"]["time"] = "header.stump"
    with pytest.raises(LogError, match=r"topic /joint_states: its messages have no field header.stump"):
        read_log(path, parse_config(doc, "c.toml"))


SEP80 = "=" * 80 + "\n"
WHEELS_IDL = (
    SEP80 + "IDL: bgfdi_test/msg/Wheels\n#include \"std_msgs/msg/Header.idl\"\n"
    "module bgfdi_test { module msg {\n  struct Wheels {\n    std_msgs::msg::Header header;\n"
    "    double speed[4];\n    sequence<float> temps;\n    uint8 mode;\n  };\n}; };\n"
    + SEP80 + "IDL: std_msgs/msg/Header\n#include \"builtin_interfaces/msg/Time.idl\"\n"
    "module std_msgs { module msg {\n  struct Header {\n    builtin_interfaces::msg::Time stamp;\n"
    "    string frame_id;\n  };\n}; };\n"
    + SEP80 + "IDL: builtin_interfaces/msg/Time\nmodule builtin_interfaces { module msg {\n"
    "  struct Time {\n    int32 sec;\n    uint32 nanosec;\n  };\n}; };\n")


def test_a_ros2idl_schema_is_decoded_by_rosbags(tmp_path):
    """rosbag2 records types defined in IDL with a ``ros2idl`` schema: bgfdi's decoder does not
    read IDL, rosbags' deserializer decodes each message (said in a note)."""
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    from bgfdi_cli.logs.mcap.reader import read_mcap_raw
    from bgfdi_cli.logs.mcap.ros2 import _idl_types

    ts = get_typestore(Stores.EMPTY)
    ts.register(_idl_types(WHEELS_IDL))
    W, H, T = (ts.types[n] for n in ("bgfdi_test/msg/Wheels", "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    rng = np.random.default_rng(3)
    speeds = rng.normal(0, 2, (40, 4))
    stamps = T0_NS + np.arange(40) * 5_000_000
    p = tmp_path / "idl.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2")
        cid = w.register_channel("/wheels", "cdr", w.register_schema("bgfdi_test/msg/Wheels", "ros2idl",
                                                                      WHEELS_IDL.encode()))
        for k in range(40):
            ns = int(stamps[k])
            msg = W(header=H(stamp=T(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="b"), speed=speeds[k].copy(),
                    temps=np.zeros(k % 3, dtype=np.float32), mode=k % 7)
            w.add_message(cid, ns + int(rng.integers(0, 900_000)), bytes(ts.serialize_cdr(msg, "bgfdi_test/msg/Wheels")), ns)
        w.finish()
    raw = read_mcap_raw(str(p), {"s2": ("/wheels", "speed[2]"), "m": ("/wheels", "mode")}, "",
                        time_field="header.stamp")
    (src,) = raw.sources
    np.testing.assert_array_equal(src.signals["s2"], speeds[:, 2])
    np.testing.assert_array_equal(src.signals["m"], np.arange(40) % 7)
    assert_allclose(src.time, np.arange(40) * 0.005, atol=1e-12, rtol=0)
    assert raw.notes == ["topic /wheels: 40 messages decoded by rosbags' deserializer (bgfdi's CDR decoder "
                         "does not read them)"]


def test_inspect_shows_rosbag2_metadata_in_a_few_lines(tmp_path):
    """``bgfdi inspect`` on a rosbag2 bag (per-message zstd, header stamps), in a subprocess."""
    import subprocess
    import sys

    import tomli_w

    log = synthetic_log(n=200, rate=200.0, seed=4)
    topics, msgs = drive_messages(TS, log, t0_ns=T0_NS, jitter_ns=800_000, seed=2)
    path = write_rosbag2(tmp_path / "bag", TS, topics, msgs, per_message_zstd=True)
    doc = tomllib.loads(DEFAULT_CONFIG.read_text())
    doc["signals"]["mcap"] = drive_signal_map("header.stamp")
    cfg = tmp_path / "ros2.toml"
    cfg.write_bytes(tomli_w.dumps(doc).encode())
    r = subprocess.run([sys.executable, "-m", "bgfdi_cli", "inspect", str(path), "--config", str(cfg)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    meta = r.stdout.split("  metadata\n", 1)[1].splitlines()
    assert meta == [
        "    rosbag2.compression = zstd per message",
        f"    rosbag2.duration_s = {(msgs[-1][1] - msgs[0][1]) / 1e9:.3f}",  # log_time, jitter and all
        f"    rosbag2.messages = {len(msgs)}",
        "    rosbag2.ros_distro = rosbags",
        "    rosbag2.storage = mcap",
        "    rosbag2.topics = /joint_states (sensor_msgs/msg/JointState, 200), /motor_voltage "
        "(bgfdi_test/msg/MotorVoltages, 200), /odom (nav_msgs/msg/Odometry, 10)",
        "    rosbag2.version = 9",
    ]
    assert "time base 200 Hz" in r.stdout and "jitter 0 µs" in r.stdout  # stamps, not log_time


def test_the_time_key_of_the_signal_map():
    from bgfdi_cli.errors import ConfigError

    assert drive_config("header.stamp").signals.mcap_time == "header.stamp"
    assert drive_config("log_time").signals.mcap_time is None
    assert drive_config().signals.mcap_time is None
    for bad in (3, "header..stamp"):
        with pytest.raises(ConfigError, match=r"signals\.mcap\.time: "):
            drive_config(bad)

"""``bgfdi inject`` on ROS 2 bags: CDR payloads re-encoded in place, the same faulty log as the CSV's.

Bags are written by rosbags (serializer and rosbag2 writer, :mod:`_support.ros2`) from a window of
a shipped run; the same window is written as CSV and injected too: both faulty logs must read
back alike (within the CSV's decimals), and the bag's messages a fault does not reach keep their
bytes.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from _support.logs import log_window
from _support.ros2 import drive_messages, drive_signal_map, typestore, write_mcap, write_rosbag2
from click.testing import CliRunner
from mcap.reader import make_reader

from bgfdi_cli.cli import main
from bgfdi_cli.config import DEFAULT_CONFIG, load_config, parse_config
from bgfdi_cli.logs import DECIMALS, read_log, write_log
from bgfdi_cli.logs.mcap.canonical import T0_NS

TS = typestore()
SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"




@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    d = tmp_path_factory.mktemp("inject_ros2")
    log = log_window(read_log(SAMPLES / "normal.csv.gz"), 30.0, 38.0)
    write_log(log, d / "drive.csv")
    doc = tomllib.loads(DEFAULT_CONFIG.read_text())
    doc["signals"]["mcap"] = drive_signal_map("header.stamp")
    (d / "ros2.toml").write_bytes(tomli_w.dumps(doc).encode())
    topics, msgs = drive_messages(TS, log, t0_ns=T0_NS, jitter_ns=900_000, seed=5, odom_every=1)
    bag = write_rosbag2(d / "bag", TS, topics, msgs, per_message_zstd=True)
    plain = d / "plain.mcap"
    write_mcap(plain, TS, topics, msgs)
    return d, log, bag, plain


def _payloads(path):
    with open(path, "rb") as fh:
        return [(ch.topic, m.log_time, m.data) for _, ch, m in make_reader(fh).iter_messages(log_time_order=False)]


@pytest.mark.parametrize(("which", "fault"), [("bag", "current:rl:bias:start=3,value=4"),
                                              ("plain", "R:fr:ramp:start=2,rate=0.05,max=0.2")])
def test_inject_on_a_ros2_bag_gives_the_csv_result(drive, tmp_path, fault, which):
    """A sensor fault on a rosbag2 bag (per-message zstd), a parameter fault (replayed plant) on
    a bag framed by mcap's Writer; header stamps as the time, 0.9 ms receive jitter."""
    d, log, bag, plain = drive
    src = bag if which == "bag" else plain
    cfg_path = str(d / "ros2.toml")
    r = CliRunner().invoke(main, ["inject", str(src), "--fault", fault, "--config", cfg_path,
                                  "-o", str(tmp_path / "faulty.mcap")], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["inject", str(d / "drive.csv"), "--fault", fault,
                                  "-o", str(tmp_path / "faulty.csv")], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    cfg = parse_config(tomllib.loads((d / "ros2.toml").read_text()), cfg_path)
    got = read_log(tmp_path / "faulty.mcap", cfg)
    want = read_log(tmp_path / "faulty.csv", load_config())
    np.testing.assert_allclose(got.time, want.time, atol=1e-9, rtol=0)
    changed = False
    for stem in ("voltage", "current", "motor_angle", "wheel_angle"):
        tol = 0.5 * 10.0 ** -DECIMALS[stem] + 1e-9
        np.testing.assert_allclose(getattr(got, stem), getattr(want, stem), atol=tol, rtol=0, err_msg=stem)
        changed |= not np.array_equal(getattr(got, stem), getattr(log, stem))
    assert changed
    # messages before the fault keep their bytes (zstd frames included); none is added or lost
    start = 3.0 if "bias" in fault else 2.0
    before, after = _payloads(src), _payloads(tmp_path / "faulty.mcap")
    assert [(t, lt) for t, lt, _ in before] == [(t, lt) for t, lt, _ in after]
    early = [(b[2], a[2]) for b, a in zip(before, after, strict=True) if b[1] < T0_NS + (start - 0.01) * 1e9]
    assert early and all(x == y for x, y in early)
    diff = [(t, a[2]) for (t, _, b), a in zip(before, after, strict=True) if b != a[2]]
    assert diff
    # a patched payload is what rosbags' serializer gives for the message it decodes to
    types = {"/joint_states": "sensor_msgs/msg/JointState", "/odom": "nav_msgs/msg/Odometry",
             "/motor_voltage": "bgfdi_test/msg/MotorVoltages"}
    import zstandard

    for topic, data in diff[:: max(1, len(diff) // 50)]:
        raw = zstandard.ZstdDecompressor().decompressobj().decompress(data) if which == "bag" else data
        assert bytes(TS.serialize_cdr(TS.deserialize_cdr(raw, types[topic]), types[topic])) == raw

"""rosbag2 bags (MCAP storage) as rosbag2 writes them: per-message zstd, metadata, stamps, joints.

Bags are written by rosbags (its rosbag2 ``Writer`` or its CDR serializer framed by mcap's
``Writer``, :mod:`_support.ros2`); the values expected are the log's own.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from _support.logs import synthetic_log
from _support.ros2 import drive_messages, drive_signal_map, typestore, write_mcap, write_rosbag2
from numpy.testing import assert_allclose

from bgfdi_cli.config import DEFAULT_CONFIG, parse_config
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import read_log
from bgfdi_cli.logs.mcap.canonical import T0_NS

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

"""The batch CDR decoder against rosbags' per-message deserializer (the fallback), processor time.

One topic of 100,000 ``sensor_msgs/JointState`` messages (8 joints: positions, efforts; header
stamps), serialized by rosbags and framed by mcap's Writer (1 MiB zstd chunks). Three reads of
the 8 position and 8 effort fields and ``header.stamp`` through ``read_mcap_raw``:

* batch: bgfdi's traced templates, values read with numpy (the default path);
* per message, bgfdi's decoder: the batch path disabled;
* per message, rosbags: bgfdi's decoder disabled, so that every message goes through rosbags'
  ``deserialize_cdr`` (what a type bgfdi does not read, e.g. a ``ros2idl`` schema, costs).

Processor time (``time.process_time``), best of 5 (3 for the slow paths): the shared machine's
load makes wall times swing. Measured here: batch 0.085 s, bgfdi per message 6.92 s (81x),
rosbags per message 5.67 s (67x): rosbags' generated deserializers beat bgfdi's Python decoder
one message at a time, and the batch path beats both by ~70x. bgfdi's own decoder stays the
first per-message choice because its values are the batch path's bit for bit (rosbags reads
``byte`` as int8, rosidl and bgfdi as an octet).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

N = 100_000
JOINTS = [f"{k}_{w}" for k in ("wheel", "motor") for w in ("fl", "fr", "rl", "rr")]


def _cpu_best(fn: Callable[[], object], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def write_bag(path: Path) -> None:
    import numpy as np
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    name = "sensor_msgs/msg/JointState"
    JointState, Header, Time = (ts.types[n] for n in (name, "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    rng = np.random.default_rng(1)
    pos, eff = rng.normal(0, 10, (N, 8)), rng.normal(0, 3, (N, 8))
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2")
        cid = w.register_channel("/joint_states", "cdr", w.register_schema(
            name, "ros2msg", ts.generate_msgdef(name, ros_version=2)[0].encode()))
        t0 = 1_767_225_600_000_000_000
        for k in range(N):
            ns = t0 + k * 1_000_000
            msg = JointState(header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="base"),
                             name=JOINTS, position=pos[k].copy(), velocity=np.zeros(0), effort=eff[k].copy())
            w.add_message(cid, ns, bytes(ts.serialize_cdr(msg, name)), ns)
        w.finish()


def run(workdir: Path) -> list[tuple[str, float, str]]:
    from bgfdi_cli.logs import _cdr
    from bgfdi_cli.logs.mcap import topics
    from bgfdi_cli.logs.mcap.reader import read_mcap_raw

    path = workdir / "joints.mcap"
    write_bag(path)
    mcap_map = {f"{f}_{j}": ("/joint_states", f"{f}[{j}]") for f in ("position", "effort") for j in JOINTS}

    def read() -> object:
        return read_mcap_raw(str(path), mcap_map, "", time_field="header.stamp")

    read()  # compiled kernels loaded, file in the page cache
    t_batch = _cpu_best(read, 5)
    old_min, old_dec = topics.CDR_BATCH_MIN, _cdr.make_decoder
    try:
        topics.CDR_BATCH_MIN = 1 << 62
        t_own = _cpu_best(read, 3)

        def refuse(name: str, text: str) -> object:
            raise _cdr.CdrError("disabled for the benchmark")

        _cdr.make_decoder = refuse  # type: ignore[assignment]
        t_rosbags = _cpu_best(read, 3)
        raw = read()
        assert any("100000 messages decoded by rosbags" in n for n in raw.notes), raw.notes  # type: ignore[attr-defined]
    finally:
        topics.CDR_BATCH_MIN, _cdr.make_decoder = old_min, old_dec
    return [
        ("ros2 fallback: batch decode of 100k JointState [s cpu]", t_batch, "best of 5"),
        ("ros2 fallback: bgfdi per-message / batch", t_own / t_batch, f"{t_own:.2f} s cpu"),
        ("ros2 fallback: rosbags per-message / batch", t_rosbags / t_batch, f"{t_rosbags:.2f} s cpu"),
    ]


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory(prefix="bgfdi-bench-") as tmp:
        for row in run(Path(tmp)):
            print(f"{row[0]:<58s} {row[1]:>10.3f}   {row[2]}")

"""``inspect`` on a log the signal map does not fit: what the file holds (columns; topics with
schema, message count and fields) and which canonical signals the map found; the "no time
column" error lists the header and says how to map it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pytest
from click.testing import CliRunner
from mcap.writer import Writer

from bgfdi_cli import WHEELS
from bgfdi_cli.cli import main
from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import describe_file, read_log

REPO = Path(__file__).resolve().parents[1]
NORMAL = REPO / "sample_logs" / "normal.csv.gz"

JOINT_STATE = b"""# joint states
std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def _csv(tmp_path: Path, rename: dict[str, str], rows: int = 200) -> Path:
    table = pacsv.read_csv(NORMAL).slice(0, rows)
    p = tmp_path / "run.csv"
    pacsv.write_csv(table.rename_columns([rename.get(c, c) for c in table.column_names]), p)
    return p


def _mcap(tmp_path: Path) -> Path:
    p = tmp_path / "bench.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start()
        js = w.register_schema("inv.Status", "jsonschema",
                               b'{"type":"object","properties":{"u":{"type":"number"},'
                               b'"pose":{"type":"object","properties":{"x":{"type":"number"}}},'
                               b'"tag":{"type":"string"}}}')
        ros = w.register_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE)
        inv = w.register_channel("/inverter/fl", "json", js)
        joints = w.register_channel("/joint_states", "cdr", ros)
        for k in range(5):
            w.add_message(inv, log_time=k * 10**6, publish_time=k * 10**6, data=b'{"u":1,"pose":{"x":2}}')
        for k in range(2):
            w.add_message(joints, log_time=k * 10**6, publish_time=k * 10**6, data=b"\x00\x01\x00\x00")
        w.finish()
    return p


def test_no_time_column_lists_the_header_and_the_fix(tmp_path):
    p = _csv(tmp_path, {"time": "Zeit"})
    with pytest.raises(LogError) as err:
        read_log(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: no time column 'time' in the header, which has 22 columns: 'Zeit', 'voltage_fl'")
    assert "'motor_angle_rl', …;" in msg and "motor_angle_rr" not in msg  # the first 12 names
    assert "[signals.csv] time" in msg and "--config" in msg and "config init" in msg


def test_inspect_lists_the_columns_and_what_the_map_found(tmp_path):
    p = _csv(tmp_path, {"current_fl": "I_FL", "wheel_angle_rr": "enc_rr"})
    r = CliRunner().invoke(main, ["inspect", str(p)])
    assert r.exit_code == 2
    assert r.stderr.splitlines() == [f"bgfdi: error: {p}: missing required signals: current_fl, wheel_angle_rr"]
    out = r.stdout
    assert "columns (22)" in out and "I_FL" in out and "enc_rr" in out
    assert "map finds  20 signals" in out
    assert "not found  2: current_fl, wheel_angle_rr" in out
    r = CliRunner().invoke(main, ["inspect", "--json", str(p)])
    doc = json.loads(r.stdout)
    err = doc["errors"][0]
    assert err["log"] == str(p) and "missing required" in err["error"]
    assert err["map"]["not_found"] == ["current_fl", "wheel_angle_rr"]
    assert "time" in err["map"]["found"] and len(err["map"]["found"]) == 20
    assert err["contents"]["streams"][0]["fields"][:2] == ["time", "voltage_fl"]
    assert doc["logs"] == []


def test_inspect_mcap_with_other_topics_lists_topics_schemas_counts(tmp_path):
    p = _mcap(tmp_path)
    r = CliRunner().invoke(main, ["inspect", str(p)])
    assert r.exit_code == 2
    assert len(r.stderr.splitlines()) == 1
    assert "/inverter/fl   inv.Status (json), 5 messages" in r.stdout
    assert "/joint_states   sensor_msgs/msg/JointState (cdr), 2 messages" in r.stdout
    assert "map finds  0 signals" in r.stdout and "voltage_fl (topic /traction/fl field voltage)" in r.stdout
    doc = json.loads(CliRunner().invoke(main, ["inspect", "--json", str(p)]).stdout)
    streams = {s["name"]: s for s in doc["errors"][0]["contents"]["streams"]}
    assert streams["/inverter/fl"]["fields"] == ["u", "pose.x"]
    assert streams["/joint_states"]["count"] == 2


def test_ros2_message_definitions_give_their_numeric_fields(tmp_path):
    c = describe_file(str(_mcap(tmp_path)))
    joints = next(s for s in c.streams if s.name == "/joint_states")
    assert joints.fields == ("header.stamp.sec", "header.stamp.nanosec", "position[]", "velocity[]", "effort[]")
    assert ("/joint_states position[]", {"topic": "/joint_states", "field": "position[]"}) not in c.candidates()


def test_a_map_of_joint_names_counts_as_found(tmp_path):
    p = _mcap(tmp_path)
    cfg = tmp_path / "ros.toml"
    lines = ['extend = "builtin:robucar"', "[signals.mcap]"]
    lines += [f'motor_angle_{w} = {{ topic = "/joint_states", field = "position[motor_{w}]" }}' for w in WHEELS]
    cfg.write_text("\n".join(lines) + "\n", encoding="utf-8")
    r = CliRunner().invoke(main, ["inspect", "--json", "--config", str(cfg), str(p)])
    found = json.loads(r.stdout)["errors"][0]["map"]["found"]
    assert {f"motor_angle_{w}" for w in WHEELS} <= set(found)


def test_a_fitting_map_adds_nothing(tmp_path):
    p = _csv(tmp_path, {}, rows=400)
    r = CliRunner().invoke(main, ["inspect", "--json", str(p)])
    assert r.exit_code == 0, r.output
    assert "errors" not in json.loads(r.stdout)


def test_damaged_file_is_just_its_error(tmp_path):
    p = tmp_path / "cut.mcap"
    p.write_bytes(b"\x89MCAP0\r\n garbage")
    r = CliRunner().invoke(main, ["inspect", "--json", str(p)])
    assert r.exit_code == 2
    err = json.loads(r.stdout)["errors"][0]
    assert set(err) == {"log", "error"}


def _joint_state_bag(tmp_path: Path) -> Path:
    """A ROS 2 MCAP: one JointState per message (rosbags' own serializer), joints named per wheel."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    js, header, stamp = (store.types[t] for t in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                                  "builtin_interfaces/msg/Time"))
    text, _ = store.generate_msgdef("sensor_msgs/msg/JointState", ros_version=2)
    names = [f"{kind}_{w}_joint" for kind in ("motor", "wheel") for w in WHEELS]
    p = tmp_path / "robot.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("sensor_msgs/msg/JointState", "ros2msg", text.encode())
        cid = w.register_channel("/joint_states", "cdr", sid)
        for k in range(3):
            msg = js(header=header(stamp=stamp(sec=k, nanosec=0), frame_id=""), name=names,
                     position=np.arange(8.0) + k, velocity=np.zeros(8), effort=np.zeros(8))
            data = bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
            w.add_message(cid, log_time=k * 10**6, publish_time=k * 10**6, data=data)
        w.finish()
    return p


def test_joint_names_are_listed_and_drafted(tmp_path):
    p = _joint_state_bag(tmp_path)
    c = describe_file(str(p))
    fields = c.streams[0].fields
    assert "position[motor_fl_joint]" in fields and "effort[wheel_rr_joint]" in fields
    assert "position[]" not in fields
    out = tmp_path / "robot.toml"
    r = CliRunner().invoke(main, ["config", "init", str(p), "-o", str(out)])
    assert r.exit_code == 0, r.output
    from bgfdi_cli.config import load_config

    m = load_config(out).signals.mcap
    for w in WHEELS:
        assert m[f"motor_angle_{w}"] == ("/joint_states", f"position[motor_{w}_joint]")
        assert m[f"wheel_angle_{w}"] == ("/joint_states", f"position[wheel_{w}_joint]")


@pytest.mark.parametrize("cut", [False, True])
def test_mcap_without_statistics_or_cut_short_is_read_through(tmp_path, cut):
    p = tmp_path / "plain.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh, use_statistics=False, use_chunking=False)
        w.start()
        sid = w.register_schema("v.S", "jsonschema", b'{"type":"object","properties":{"speed":{"type":"number"}}}')
        cid = w.register_channel("/vehicle/state", "json", sid)
        for k in range(7):
            w.add_message(cid, log_time=k, publish_time=k, data=b'{"speed":1}')
        w.finish()
    if cut:  # a logger that died: no summary, no footer, the last message incomplete
        data = p.read_bytes()
        p.write_bytes(data[: data.rfind(b'{"speed":1}') + 4])
    c = describe_file(str(p))
    assert [(s.name, s.schema, s.fields) for s in c.streams] == [("/vehicle/state", "v.S (json)", ("speed",))]
    assert c.streams[0].count == (6 if cut else 7)


def test_contents_flag_lists_the_contents_of_a_log_that_loads(tmp_path):
    p = _csv(tmp_path, {"x": "pose_x"}, rows=400)
    plain = CliRunner().invoke(main, ["inspect", str(p)])
    r = CliRunner().invoke(main, ["inspect", "--contents", str(p)])
    assert r.exit_code == 0 == plain.exit_code
    assert r.stdout.startswith(plain.stdout.rstrip("\n"))  # the description, then the contents
    assert "columns (22)" in r.stdout and "not found  1: x" in r.stdout
    doc = json.loads(CliRunner().invoke(main, ["inspect", "--contents", "--json", str(p)]).stdout)
    d = doc["logs"][0]
    assert d["map"]["not_found"] == ["x"] and "pose_x" in d["contents"]["streams"][0]["fields"]
    assert "text" not in d

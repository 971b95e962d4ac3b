"""What an MDF file or a CAN log holds, listed by ``bgfdi inspect`` when the signal map does not
fit: channel groups and channels with units and rates, CAN messages (named by a DBC when one is
configured) with frame counts and rates, and which canonical signals the map found."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from _support.field_logs import DEFAULT_CONFIG, can_map, mdf_map, scenario_window, write_blf, write_mdf
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.logs import describe_file


@pytest.fixture(scope="module")
def window():
    return scenario_window("puncture_rl", 46.0, 47.0)  # 200 samples at 200 Hz


def _config(tmp_path, lines):
    cfg = tmp_path / "vehicle.toml"
    cfg.write_text(DEFAULT_CONFIG.read_text(encoding="utf-8") + "\n" + "\n".join(lines) + "\n",
                   encoding="utf-8")
    return cfg


def test_mdf_contents_groups_channels_units_rates(tmp_path, window):
    p = write_mdf(window, tmp_path / "run.mf4")
    c = describe_file(str(p))
    assert (c.format, c.section) == ("mf4", "mdf")
    assert [(s.name, s.schema, s.count, s.rate_hz) for s in c.streams] == [
        ("group 0", "traction", 200, 200.0), ("group 1", "vehicle", 50, 50.0)]
    g0, g1 = c.streams
    assert set(g0.fields) == set(mdf_map().values()) - {"VEH_SPEED", "VEH_YAW_RATE"}
    assert dict(zip(g0.fields, g0.units, strict=True))["INV_RL_IDC"] == "mA"
    assert dict(zip(g1.fields, g1.units, strict=True)) == {"VEH_SPEED": "km/h", "VEH_YAW_RATE": "deg/s"}


def test_inspect_mdf_without_a_fitting_map_lists_the_channels(tmp_path, window):
    p = write_mdf(window, tmp_path / "run.mf4")
    res = CliRunner().invoke(main, ["inspect", str(p)])
    assert res.exit_code == 2
    assert "group 0   traction, 200 samples, 200 Hz" in res.output
    assert "INV_FL_IDC [mA]" in res.output and "VEH_SPEED [km/h]" in res.output
    assert "map finds  0 signals" in res.output
    # a partial map: the mapped channels found, the rest named as missing
    half = {k: v for k, v in mdf_map().items() if k.endswith(("_fl", "_fr"))}
    cfg = _config(tmp_path, ["[signals.mdf]"] + [f'{k} = "{v}"' for k, v in half.items()])
    res = CliRunner().invoke(main, ["inspect", "--json", "--config", str(cfg), str(p)])
    assert res.exit_code == 2
    err = json.loads(res.stdout)["errors"][0]
    assert set(err["map"]["found"]) == set(half)
    assert "voltage_rl" in err["map"]["not_found"]
    groups = err["contents"]["streams"]
    assert [(g["name"], g["count"], g["rate_hz"]) for g in groups] == [("group 0", 200, 200.0),
                                                                       ("group 1", 50, 50.0)]
    assert groups[1]["units"] == ["km/h", "deg/s"]


def test_can_contents_with_and_without_a_dbc(tmp_path, window):
    p = write_blf(window, tmp_path / "run.blf", tmp_path / "vehicle.dbc")
    bare = describe_file(str(p))
    assert "a DBC is needed" in bare.note
    assert [(s.name, s.fields, s.count, s.rate_hz) for s in bare.streams][0] == ("0x100", (), 200, 200.0)
    assert [s.name for s in bare.streams][-1] == "0x200" and bare.streams[-1].count == 100
    named = describe_file(str(p), dbc=str(tmp_path / "vehicle.dbc"))
    assert named.note == ""
    by_name = {s.name: s for s in named.streams}
    assert len(by_name) == 9
    dyn = by_name["VEH_DYN"]
    assert (dyn.fields, dyn.units, dyn.count, dyn.rate_hz) == (("SPEED", "YAW_RATE"), ("km/h", "deg/s"),
                                                               100, 100.0)
    assert by_name["INV_FL_STATUS"].schema == "id 0x100"


def test_inspect_can_lists_ids_without_a_dbc_and_names_with_one(tmp_path, window):
    p = write_blf(window, tmp_path / "run.blf", tmp_path / "vehicle.dbc")
    res = CliRunner().invoke(main, ["inspect", str(p)])
    assert res.exit_code == 2
    assert "0x113   no DBC, 200 frames, 200 Hz" in res.output
    assert "a DBC is needed to name them" in res.output
    # a DBC and a map of the front wheels only: the messages named, the rear wheels not found
    m = can_map()
    lines = ["[signals.can]", 'dbc = "vehicle.dbc"'] + [
        f'{k} = {{ message = "{v["message"]}", signal = "{v["signal"]}" }}'
        for k, v in m.items() if k.endswith(("_fl", "_fr"))]
    cfg = _config(tmp_path, lines)
    res = CliRunner().invoke(main, ["inspect", "--config", str(cfg), str(p)])
    assert res.exit_code == 2
    assert "INV_RR_STATUS   id 0x103, 200 frames, 200 Hz" in res.output
    assert "DC_VOLTAGE [V], DC_CURRENT [mA]" in res.output
    assert "map finds  8 signals" in res.output
    res = CliRunner().invoke(main, ["inspect", "--json", "--config", str(cfg), str(p)])
    err = json.loads(res.stdout)["errors"][0]
    assert "voltage_rl" in err["map"]["not_found"] and "current_fl" in err["map"]["found"]
    veh = [s for s in err["contents"]["streams"] if s["name"] == "VEH_DYN"][0]
    assert (veh["fields"], veh["units"], veh["count"]) == (["SPEED", "YAW_RATE"], ["km/h", "deg/s"], 100)


def test_inspect_mdf_contents_in_a_fresh_process(tmp_path, window):
    p = write_mdf(window, tmp_path / "run.mf4")
    r = subprocess.run([sys.executable, "-m", "bgfdi_cli", "inspect", str(p)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2
    assert "group 1   vehicle, 50 samples, 50 Hz" in r.stdout
    assert "missing required signals" in r.stderr and "Traceback" not in r.stderr


def test_config_init_drafts_the_mdf_map_from_channel_names(tmp_path, window):
    p = write_mdf(window, tmp_path / "run.mf4")
    out = tmp_path / "drafted.toml"
    res = CliRunner().invoke(main, ["config", "init", str(p), "-o", str(out)])
    assert res.exit_code == 0, res.output
    text = out.read_text(encoding="utf-8")
    assert "[signals.mdf]" in text
    assert 'current_rl = "INV_RL_IDC"' in text and 'speed = "VEH_SPEED"' in text
    assert 'motor_angle_fl = "MOT_FL_ANGLE"' in text and 'wheel_angle_rr = "WHL_RR_ANGLE"' in text
    # the draft reads back: inspect with it finds every drafted signal
    res = CliRunner().invoke(main, ["inspect", "--json", "--config", str(out), str(p)])
    assert res.exit_code == 0, res.output
    assert {"current_rl", "motor_angle_fl", "speed"} <= set(json.loads(res.stdout)["logs"][0]["signals"]["present"])


def test_config_init_drafts_the_can_map_from_dbc_signal_names(tmp_path, window):
    p = write_blf(window, tmp_path / "run.blf", tmp_path / "vehicle.dbc")
    out = tmp_path / "drafted.toml"
    res = CliRunner().invoke(main, ["config", "init", str(p), "-o", str(out)])
    assert res.exit_code == 2 and "--dbc" in res.output and not out.exists()
    res = CliRunner().invoke(main, ["config", "init", str(p), "--dbc", str(tmp_path / "vehicle.dbc"),
                                    "-o", str(out)])
    assert res.exit_code == 0, res.output
    text = out.read_text(encoding="utf-8")
    assert 'dbc = "vehicle.dbc"' in text
    assert 'wheel_angle_rr = { message = "MOT_RR_POS", signal = "WHEEL_ANGLE" }' in text
    # the drafted configuration loads the log: every required signal and the vehicle's
    res = CliRunner().invoke(main, ["inspect", "--json", "--config", str(out), str(p)])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)["logs"][0]
    assert d["n_samples"] == 200 and {"speed", "yaw_rate"} <= set(d["signals"]["present"])

"""``bgfdi config show`` (the resolved configuration, read back equal) and ``bgfdi config init``
(a template whose map is drafted from a log's names, accepted by ``diagnose`` once completed)."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from bgfdi_cli import WHEELS
from bgfdi_cli.cli import main
from bgfdi_cli.config import CANONICAL_SIGNALS, load_config, parse_config

REPO = Path(__file__).resolve().parents[1]
PUNCTURE = REPO / "sample_logs" / "puncture_rl.csv.gz"
NORMAL_MCAP = REPO / "sample_logs" / "normal.mcap"

#: the renamed columns a logger of another vehicle might write
WHEEL_WORD = {"fl": "FrontLeft", "fr": "FrontRight", "rl": "RearLeft", "rr": "RearRight"}
RENAMED = {"time": "Time_s", "speed": "VehSpeed", "yaw_rate": "GyroZ", "x": "pos_x", "y": "pos_y",
           "heading": "psi"}
for _w in WHEELS:
    RENAMED |= {f"voltage_{_w}": f"U_{WHEEL_WORD[_w]}", f"current_{_w}": f"I{_w.upper()}",
                f"motor_angle_{_w}": f"MotorPos_{WHEEL_WORD[_w]}",
                f"wheel_angle_{_w}": f"enc_{_w}"}  # "enc" alone: motor or wheel? left to the user


def _run(*args: str):
    return CliRunner().invoke(main, list(args))


def _renamed_csv(tmp_path: Path) -> Path:
    table = pacsv.read_csv(PUNCTURE)
    out = tmp_path / "renamed.csv"
    pacsv.write_csv(table.rename_columns([RENAMED[c] for c in table.column_names]), out)
    return out


def test_show_reference_reads_back_equal(tmp_path):
    r = _run("config", "show")
    assert r.exit_code == 0, r.output
    assert r.stdout.startswith("# resolved vehicle configuration \"robucar\", from builtin:robucar\n")
    p = tmp_path / "shown.toml"
    p.write_text(r.stdout, encoding="utf-8")
    back, ref = load_config(p), load_config()
    assert (back.vehicle, back.chain, back.tire, back.sensors, back.processing, back.signals) == \
           (ref.vehicle, ref.chain, ref.tire, ref.sensors, ref.processing, ref.signals)
    assert back.uncertainty == ref.uncertainty and back.name == "robucar"
    assert _run("config", "show").stdout == r.stdout  # deterministic


def test_show_layered_config(tmp_path):
    base = tmp_path / "base.toml"
    base.write_text('extend = "builtin:robucar"\n[chain]\nR = 0.4\n', encoding="utf-8")
    top = tmp_path / "car.toml"
    top.write_text('extend = "base.toml"\n[vehicle]\nmass = 410.0\n[signals.csv]\ncurrent_fl = "I FL"\n'
                   '[signals.mcap]\nspeed = { topic = "/odom", field = "twist.twist.linear.x" }\n',
                   encoding="utf-8")
    r = _run("config", "show", "--config", str(top))
    assert r.exit_code == 0, r.output
    assert f"from {top} → {base} → builtin:robucar" in r.stdout.splitlines()[0]
    doc = tomllib.loads(r.stdout)
    assert "extend" not in doc and doc["name"] == "car"
    assert doc["chain"]["R"] == 0.4 and doc["vehicle"]["mass"] == 410.0 and doc["chain"]["L"] == 0.075
    assert doc["signals"]["csv"]["current_fl"] == "I FL"
    assert 'speed = { topic = "/odom", field = "twist.twist.linear.x" }' in r.stdout
    assert parse_config(doc, str(tmp_path / "x.toml")).signals == load_config(top).signals


def test_show_bad_config_is_exit_2(tmp_path):
    p = tmp_path / "car.toml"
    p.write_text('extend = "builtin:robucar"\n[chain]\nR = 0\n', encoding="utf-8")
    r = _run("config", "show", "--config", str(p))
    assert r.exit_code == 2 and r.stdout == ""
    assert r.stderr == f"bgfdi: error: {p}: chain.R must be > 0, got 0\n"


def _edit_map(text: str, fill: dict[str, str]) -> str:
    def repl(m: re.Match) -> str:
        return f'{m.group(1)} = "{fill[m.group(1)]}"' if m.group(1) in fill else m.group(0)

    return re.sub(r'^# (\w+) = ""[^\n]*$', repl, text, flags=re.M)


def test_init_from_renamed_csv_then_diagnose_gives_the_same_alarms(tmp_path):
    log = _renamed_csv(tmp_path)
    cfg_path = tmp_path / "my_vehicle.toml"
    r = _run("config", "init", str(log), "-o", str(cfg_path))
    assert r.exit_code == 0, r.output
    assert "4 required signals not found: wheel_angle_fl" in r.stderr
    text = cfg_path.read_text(encoding="utf-8")
    doc = tomllib.loads(text)
    assert doc["extend"] == "builtin:robucar" and doc["name"] == "my_vehicle"
    assert set(doc) >= {"vehicle", "chain", "sensors", "signals"}
    drafted = doc["signals"]["csv"]
    # exact-up-to-case-and-separators and alias matches are filled, the ambiguous ones are not
    for canonical, column in RENAMED.items():
        if canonical.startswith("wheel_angle"):
            assert canonical not in drafted
            assert re.search(rf'^# {canonical} = ""', text, flags=re.M)
        else:
            assert drafted[canonical] == column, canonical
    assert "# names in the log not mapped (4): enc_fl, enc_fr, enc_rl, enc_rr" in text
    # the template as written is a valid configuration; diagnose refuses the log until completed
    load_config(cfg_path)
    r = _run("diagnose", "--no-report", "--config", str(cfg_path), str(log), "-o", str(tmp_path / "x"))
    assert r.exit_code == 2 and "wheel_angle_fl" in r.stderr
    cfg_path.write_text(_edit_map(text, {f"wheel_angle_{w}": f"enc_{w}" for w in WHEELS}), encoding="utf-8")
    r = _run("diagnose", "--no-report", "--config", str(cfg_path), str(log), "-o", str(tmp_path / "mine"))
    assert r.exit_code == 1, r.output
    r = _run("diagnose", "--no-report", str(PUNCTURE), "-o", str(tmp_path / "ref"))
    assert r.exit_code == 1, r.output
    mine = (tmp_path / "mine" / "alarms.csv").read_text()
    assert mine == (tmp_path / "ref" / "alarms.csv").read_text()
    assert "r3" in mine


def test_init_refuses_to_overwrite(tmp_path):
    out = tmp_path / "my.toml"
    out.write_text("keep me", encoding="utf-8")
    r = _run("config", "init", "-o", str(out))
    assert r.exit_code == 2 and r.stderr == f"bgfdi: error: {out}: exists; give --force to overwrite it\n"
    assert out.read_text(encoding="utf-8") == "keep me"
    r = _run("config", "init", "-o", str(out), "--force", "--name", 'van "7"')
    assert r.exit_code == 0, r.output
    assert load_config(out).name == 'van "7"'


def test_init_from_parquet_and_mcap(tmp_path):
    table = pacsv.read_csv(PUNCTURE).slice(0, 100)
    pq.write_table(table.rename_columns([c.upper() for c in table.column_names]), tmp_path / "run.parquet")
    r = _run("config", "init", str(tmp_path / "run.parquet"), "-o", str(tmp_path / "pq.toml"))
    assert r.exit_code == 0, r.output
    csv_map = load_config(tmp_path / "pq.toml").signals.csv
    assert all(csv_map[s] == s.upper() for s in ("time", *CANONICAL_SIGNALS))
    r = _run("config", "init", str(NORMAL_MCAP), "-o", str(tmp_path / "mcap.toml"))
    assert r.exit_code == 0, r.output
    assert load_config(tmp_path / "mcap.toml").signals.mcap == load_config().signals.mcap


def test_init_from_mcap_with_other_topic_names(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "bench.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        schema = w.register_schema(
            "inv.Status", "jsonschema",
            b'{"type":"object","properties":{"u_dc":{"type":"number"},"i_dc":{"type":"number"},'
            b'"rotor_angle":{"type":"number"},"wheel_pos":{"type":"number"},"label":{"type":"string"}}}')
        chans = {wh: w.register_channel(f"/inverter/{WHEEL_WORD[wh]}", "json", schema) for wh in WHEELS}
        for k in range(3):
            for c in chans.values():
                w.add_message(c, log_time=k * 1_000_000, publish_time=k * 1_000_000,
                              data=b'{"u_dc":1,"i_dc":2,"rotor_angle":3,"wheel_pos":4,"label":"x"}')
        w.finish()
    r = _run("config", "init", str(path), "-o", str(tmp_path / "inv.toml"))
    assert r.exit_code == 0, r.output
    m = load_config(tmp_path / "inv.toml").signals.mcap
    assert m["voltage_rl"] == ("/inverter/RearLeft", "u_dc")
    assert m["current_fr"] == ("/inverter/FrontRight", "i_dc")
    assert m["motor_angle_fl"] == ("/inverter/FrontLeft", "rotor_angle")
    assert m["wheel_angle_rr"] == ("/inverter/RearRight", "wheel_pos")


def test_init_without_log_and_subprocess(tmp_path):
    out = tmp_path / "blank.toml"
    r = subprocess.run([sys.executable, "-m", "bgfdi_cli", "config", "init", "-o", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert load_config(out).chain == load_config().chain
    r = subprocess.run([sys.executable, "-m", "bgfdi_cli", "config", "show", "--config", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and '"blank"' in r.stdout.splitlines()[0]


@pytest.mark.parametrize("bad", ["nope.csv", "run.txt"])
def test_init_bad_log_is_exit_2(tmp_path, bad):
    if bad == "run.txt":
        (tmp_path / bad).write_text("x")
    r = _run("config", "init", str(tmp_path / bad), "-o", str(tmp_path / "o.toml"))
    assert r.exit_code == 2 and len(r.stderr.splitlines()) == 1
    assert not (tmp_path / "o.toml").exists()




def test_init_drafts_the_whole_map_of_a_field_mdf4(tmp_path):
    """The README's MDF4 example (INV_FL_UDC, INV_FL_IDC, MOT_FL_ANGLE, WHL_FL_ANGLE per wheel,
    VEH_SPEED and VEH_YAW_RATE in a slower group), written by asammdf: every signal drafted."""
    from tests._support.field_logs import mdf_map, scenario_window, write_mdf

    mf4 = write_mdf(scenario_window("normal", 30.0, 31.0), tmp_path / "run.mf4")
    r = _run("config", "init", str(mf4), "-o", str(tmp_path / "v.toml"))
    assert r.exit_code == 0, r.output
    drafted = tomllib.loads((tmp_path / "v.toml").read_text(encoding="utf-8"))["signals"]["mdf"]
    assert {k: v for k, v in drafted.items() if k != "time"} == mdf_map()

"""Layered configurations: ``extend`` of a file or of ``builtin:robucar``, deep merge, chains,
cycles, and errors that name the file of the chain holding the bad value."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from bgfdi_cli.config import load_config, parse_config
from bgfdi_cli.errors import ConfigError


def _w(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def test_extend_builtin_only_what_differs(tmp_path):
    p = _w(tmp_path / "van.toml", 'extend = "builtin:robucar"\n\n[vehicle]\nmass = 420.0\n\n'
                                  '[signals.csv]\ncurrent_fl = "I_FL"\n')
    cfg = load_config(p)
    ref = load_config()
    assert cfg.vehicle.mass == 420.0
    assert cfg.vehicle.rho == ref.vehicle.rho and cfg.chain == ref.chain and cfg.tire == ref.tire
    assert cfg.signals.csv["current_fl"] == "I_FL"
    assert cfg.signals.csv["current_fr"] == "current_fr"  # the base's entries stay
    assert cfg.signals.mcap == ref.signals.mcap
    assert cfg.name == "van"  # name is not inherited: the file's stem
    assert cfg.path == str(p)


def test_chain_of_extends_relative_to_each_file(tmp_path):
    _w(tmp_path / "fleet" / "base.toml", 'extend = "builtin:robucar"\n[chain]\nR = 0.4\nL = 0.08\n')
    _w(tmp_path / "fleet" / "cars" / "car7.toml",
       'extend = "../base.toml"\nname = "car 7"\n[chain]\nR = 0.5\n[uncertainty.delta]\nfe = 0.2\n')
    cfg = load_config(tmp_path / "fleet" / "cars" / "car7.toml")
    assert cfg.name == "car 7"
    assert (cfg.chain.R, cfg.chain.L) == (0.5, 0.08)  # the file's own keys win, the base's fill in
    assert cfg.uncertainty.delta["fe"] == 0.2 and cfg.uncertainty.delta["R"] == 0.05


def test_cycle_is_refused_naming_the_files(tmp_path):
    _w(tmp_path / "a.toml", 'extend = "b.toml"\n')
    _w(tmp_path / "b.toml", 'extend = "c.toml"\n')
    _w(tmp_path / "c.toml", 'extend = "a.toml"\n')
    with pytest.raises(ConfigError) as err:
        load_config(tmp_path / "a.toml")
    msg = str(err.value)
    assert "cycle" in msg
    for name in ("a.toml", "b.toml", "c.toml"):
        assert name in msg
    with pytest.raises(ConfigError, match="cycle"):
        load_config(_w(tmp_path / "self.toml", 'extend = "self.toml"\n'))


def test_error_names_the_file_holding_the_bad_key(tmp_path):
    base = _w(tmp_path / "base.toml", 'extend = "builtin:robucar"\n[chain]\nR = -1.0\n')
    top = _w(tmp_path / "top.toml", 'extend = "base.toml"\n[vehicle]\nmass = 400.0\n')
    with pytest.raises(ConfigError) as err:
        load_config(top)
    assert str(err.value).startswith(f"{base}: chain.R must be > 0")
    _w(tmp_path / "base.toml", 'extend = "builtin:robucar"\n[vehicle]\nmass_kg = 1.0\n')
    with pytest.raises(ConfigError) as err:
        load_config(top)
    assert str(err.value) == f"{base}: unknown key vehicle.mass_kg"
    # the top file's own mistake is the top file's
    _w(tmp_path / "base.toml", 'extend = "builtin:robucar"\n')
    _w(tmp_path / "top.toml", 'extend = "base.toml"\n[signals.csv]\ntorque_fl = "T"\n')
    with pytest.raises(ConfigError) as err:
        load_config(top)
    assert str(err.value).startswith(f"{top}: unknown canonical signal signals.csv.torque_fl")


def test_map_only_config_says_how_to_fix_it(tmp_path):
    p = _w(tmp_path / "map.toml", '[signals.csv]\ntime = "t"\n')
    with pytest.raises(ConfigError) as err:
        load_config(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: missing section [vehicle]")
    assert 'extend = "builtin:robucar"' in msg


def test_chain_without_builtin_names_its_base(tmp_path):
    base = _w(tmp_path / "base.toml", '[chain]\nR = 0.4\n')
    top = _w(tmp_path / "top.toml", 'extend = "base.toml"\n')
    with pytest.raises(ConfigError) as err:
        load_config(top)
    assert str(err.value).startswith(f"{base}: missing section")
    assert "builtin:robucar" in str(err.value)


@pytest.mark.parametrize(("value", "pattern"), [
    ('"builtin:nope"', r"no built-in configuration 'nope' \(built-in: builtin:robucar"),
    ('"missing.toml"', r"extend: no such configuration: .*missing\.toml"),
    ("3", r'extend must be a file name or "builtin:NAME", got 3'),
    ('""', r"extend must be a file name"),
    ('"builtin:../robucar"', r"no built-in configuration"),
])
def test_bad_extend_values(tmp_path, value, pattern):
    p = _w(tmp_path / "car.toml", f"extend = {value}\n")
    with pytest.raises(ConfigError, match=pattern) as err:
        load_config(p)
    assert str(err.value).startswith(f"{p}: ")


def test_unreadable_base_names_the_base(tmp_path):
    _w(tmp_path / "base.toml", "[vehicle\n")
    with pytest.raises(ConfigError, match=r"base\.toml: not valid TOML"):
        load_config(_w(tmp_path / "top.toml", 'extend = "base.toml"\n'))


def test_parse_config_resolves_extend_from_the_path(tmp_path):
    _w(tmp_path / "base.toml", 'extend = "builtin:robucar"\n[vehicle]\nmass = 500.0\n')
    cfg = parse_config({"extend": "base.toml", "chain": {"R": 0.6}}, str(tmp_path / "x.toml"))
    assert (cfg.vehicle.mass, cfg.chain.R) == (500.0, 0.6)


def test_arrays_and_values_replace_tables_merge(tmp_path):
    # a value where the base has a table is the value (and then an error of the extending file)
    p = _w(tmp_path / "car.toml", 'extend = "builtin:robucar"\nchain = 3.0\n')
    with pytest.raises(ConfigError, match=r"car\.toml: \[chain\] must be a table"):
        load_config(p)


def test_diagnose_with_a_layered_config_in_a_subprocess(tmp_path):
    repo = Path(__file__).resolve().parents[1]
    p = _w(tmp_path / "same.toml", 'extend = "builtin:robucar"\n[signals.csv]\ntime = "time"\n')
    r = subprocess.run([sys.executable, "-m", "bgfdi_cli", "inspect", "--json", "--config", str(p),
                        str(repo / "sample_logs" / "normal.csv.gz")], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert '"n_samples"' in r.stdout
    bad = _w(tmp_path / "bad.toml", '[signals.csv]\ntime = "t"\n')
    r = subprocess.run([sys.executable, "-m", "bgfdi_cli", "inspect", "--config", str(bad),
                        str(repo / "sample_logs" / "normal.csv.gz")], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "builtin:robucar" in r.stderr and "Traceback" not in r.stderr


def test_path_values_of_a_base_stay_relative_to_the_base(tmp_path):
    from bgfdi_cli._config_layers import layers, merged
    from bgfdi_cli._files import read_toml

    _w(tmp_path / "fleet" / "base.toml", 'extend = "builtin:robucar"\n[signals.can]\ndbc = "bus/vehicle.dbc"\n')
    top = _w(tmp_path / "cars" / "car.toml", 'extend = "../fleet/base.toml"\n')
    doc = merged(layers(read_toml(top, ConfigError), str(top), lambda q: read_toml(q, ConfigError)))
    assert (top.parent / doc["signals"]["can"]["dbc"]).resolve() == (tmp_path / "fleet" / "bus" / "vehicle.dbc")


def test_show_text_of_arrays_and_odd_keys_reads_back():
    import tomllib

    from bgfdi_cli._config_show import dump_toml

    doc = {"name": "a\nb", "t": {"x y": [1, {"k": "v"}], "sub": {"deep": {"z": 1.5}}}}
    assert tomllib.loads(dump_toml(doc)) == doc


def test_map_entries_replace_whole_tables_merge():
    from bgfdi_cli._config_layers import merge

    base = {"signals": {"mdf": {"speed": {"channel": "V", "group": 2}, "x": "X"}}, "vehicle": {"a": 1, "b": 2}}
    top = {"signals": {"mdf": {"speed": {"channel": "W"}}}, "vehicle": {"b": 3}}
    assert merge(base, top) == {"signals": {"mdf": {"speed": {"channel": "W"}, "x": "X"}},
                                "vehicle": {"a": 1, "b": 3}}


def test_show_origins_names_the_file_of_each_value(tmp_path):
    from click.testing import CliRunner

    from bgfdi_cli.cli import main

    _w(tmp_path / "base.toml", 'extend = "builtin:robucar"\n[chain]\nR = 0.4\n'
                               '[signals.mcap]\nspeed = { topic = "/odom", field = "twist.x" }\n')
    top = _w(tmp_path / "top.toml", 'extend = "base.toml"\n[signals.mcap]\nspeed = { topic = "/o2", field = "v" }\n')
    r = CliRunner().invoke(main, ["config", "show", "--origins", "--config", str(top)])
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert f"R = 0.4   # {tmp_path / 'base.toml'}" in lines
    assert f'speed = {{ topic = "/o2", field = "v" }}   # {top}' in lines
    assert "L = 0.075   # builtin:robucar" in lines
    assert load_config(_w(tmp_path / "shown.toml", r.stdout)).signals == load_config(top).signals

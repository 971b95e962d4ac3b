"""Files given to the wrong option are named as what they are: one line, exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.config import load_config
from bgfdi_cli.errors import ConfigError, ParamsError
from bgfdi_cli.params import ParameterSet, load_params, write_params

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "bgfdi_cli" / "data" / "robucar.toml"
SCENARIO = REPO / "configs" / "scenarios" / "puncture-rl.toml"
LOG = REPO / "sample_logs" / "normal.csv.gz"


@pytest.fixture
def params_file(tmp_path: Path) -> Path:
    p = tmp_path / "car.params.toml"
    write_params(ParameterSet.from_config(load_config()), p)
    return p


def test_config_given_as_params():
    with pytest.raises(ParamsError) as err:
        load_params(CONFIG)
    assert str(err.value) == f"{CONFIG}: this is a vehicle configuration, not a parameter file: give it with --config"


def test_params_given_as_config(params_file):
    with pytest.raises(ConfigError) as err:
        load_config(params_file)
    assert str(err.value).startswith(f"{params_file}: this is a parameter file, not a vehicle configuration: "
                                     "give it with -p/--params")
    assert load_params(params_file).vehicle == load_config().vehicle  # and as -p it is fine


def test_scenario_given_as_either():
    with pytest.raises(ConfigError, match=r"this is a fault scenario, not a vehicle configuration: give it "
                                          r"with -s/--scenario"):
        load_config(SCENARIO)
    with pytest.raises(ParamsError, match=r"this is a fault scenario, not a parameter file"):
        load_params(SCENARIO)


def test_base_of_a_chain_of_the_wrong_kind(tmp_path, params_file):
    top = tmp_path / "top.toml"
    top.write_text(f'extend = "{params_file.name}"\n', encoding="utf-8")
    with pytest.raises(ConfigError, match=rf"{params_file.name}: this is a parameter file"):
        load_config(top)


def test_log_given_as_config_or_params():
    with pytest.raises(ConfigError, match=r"normal\.csv\.gz: this is a log, not a vehicle configuration"):
        load_config(LOG)
    with pytest.raises(ParamsError, match=r"this is a log, not a parameter file"):
        load_params(LOG)


@pytest.mark.parametrize("option", ["-p", "--config"])
def test_cli_one_line_exit_2(tmp_path, option, params_file):
    wrong = {"-p": CONFIG, "--config": params_file}[option]
    r = CliRunner().invoke(main, ["inspect" if option == "--config" else "diagnose", option, str(wrong),
                                  str(LOG), *(["-o", str(tmp_path / "out")] if option == "-p" else [])])
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bgfdi: error: ") and "this is a" in lines[0]
    assert not (tmp_path / "out").exists()


def test_subprocess_config_as_params(tmp_path):
    r = subprocess.run([sys.executable, "-m", "bgfdi_cli", "diagnose", "-p", str(CONFIG), str(LOG),
                        "-o", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr == f"bgfdi: error: {CONFIG}: this is a vehicle configuration, not a parameter file: " \
                       "give it with --config\n"


def test_config_or_params_given_as_scenario(params_file):
    from bgfdi_cli.errors import ScenarioError
    from bgfdi_cli.scenario import load_scenario

    with pytest.raises(ScenarioError, match=r"this is a vehicle configuration, not a fault scenario: give it "
                                            r"with --config"):
        load_scenario(CONFIG)
    with pytest.raises(ScenarioError, match=r"this is a parameter file, not a fault scenario"):
        load_scenario(params_file)
    with pytest.raises(ScenarioError, match=r"this is a log, not a fault scenario"):
        load_scenario(LOG)
    assert load_scenario(SCENARIO).faults  # and a scenario is one


def test_inspect_unmapped_log_in_a_subprocess(tmp_path):
    p = tmp_path / "bench.csv"
    p.write_text("t,U1,U2\n" + "".join(f"{k * 0.001},1,2\n" for k in range(60)), encoding="utf-8")
    r = subprocess.run([sys.executable, "-m", "bgfdi_cli", "inspect", str(p)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    assert r.stderr.startswith(f"bgfdi: error: {p}: no time column 'time' in the header, which has 3 "
                               "columns: 't', 'U1', 'U2'; ") and r.stderr.count("\n") == 1
    assert "columns (3)\n    t, U1, U2\n  map finds  0 signals: none" in r.stdout

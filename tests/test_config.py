"""Vehicle configuration: the reference values, and validation errors that name key and file."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
import tomli_w

from bgfdi_cli.config import (
    CANONICAL_SIGNALS,
    CHAIN_KEYS,
    DEFAULT_CONFIG,
    ChainParams,
    load_config,
    parse_config,
)
from bgfdi_cli.errors import ConfigError

REPO_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "robucar.toml"


def _doc() -> dict:
    return tomllib.loads(DEFAULT_CONFIG.read_text(encoding="utf-8"))


def _write(tmp_path: Path, doc: dict) -> Path:
    p = tmp_path / "car.toml"
    p.write_text(tomli_w.dumps(doc), encoding="utf-8")
    return p


def test_reference_vehicle_matches_design_table():
    cfg = load_config()
    assert cfg.name == "robucar"
    assert (cfg.chain.L, cfg.chain.R, cfg.chain.ke, cfg.chain.Je, cfg.chain.fe) == (0.075, 0.32, 0.10, 2.0e-3, 1.0e-3)
    assert (cfg.chain.K, cfg.chain.Js, cfg.chain.fs) == (20.0, 0.25, 0.05)
    v = cfg.vehicle
    assert (v.N, v.rho, v.rho_min, v.mass, v.track, v.wheelbase, v.Iz) == (10.0, 0.28, 0.27, 350.0, 0.90, 1.20, 156.0)
    assert (v.length, v.width, v.Crr, v.CdA, v.c_yaw) == (1.836, 1.306, 0.015, 0.6, 2000.0)
    assert v.Fz == pytest.approx(350.0 * 9.81 / 4)
    assert (cfg.tire.c1, cfg.tire.c2, cfg.tire.c3, cfg.tire.v_eps) == (1.2801, 23.99, 0.52, 0.5)
    assert (cfg.sensors.motor_counts_per_rev, cfg.sensors.wheel_counts_per_rev) == (16384, 65536)
    assert cfg.processing.min_samples == 50 and isinstance(cfg.processing.min_samples, int)
    assert set(cfg.signals.csv) == {"time", *CANONICAL_SIGNALS}
    assert cfg.signals.mcap["current_rl"] == ("/traction/rl", "current")
    assert cfg.signals.mcap_topics() == ("/traction/fl", "/traction/fr", "/traction/rl", "/traction/rr",
                                         "/vehicle/state")
    assert ChainParams.from_array(cfg.chain.as_array()) == cfg.chain
    assert list(cfg.chain.as_array()) == [getattr(cfg.chain, k) for k in CHAIN_KEYS]


def test_repo_config_is_the_packaged_one():
    if not REPO_CONFIG.exists():
        pytest.skip("no configs/robucar.toml in this checkout")
    assert REPO_CONFIG.read_bytes() == DEFAULT_CONFIG.read_bytes()


def _set(doc: dict, dotted: str, value) -> None:
    *parents, last = dotted.split(".")
    d = doc
    for k in parents:
        d = d[k]
    if value is _DELETE:
        del d[last]
    else:
        d[last] = value


_DELETE = object()

BAD = [
    ("unknown top-level key", "colour", "red", r"unknown key colour"),
    ("unknown key in a section", "vehicle.mass_kg", 350.0, r"unknown key vehicle\.mass_kg"),
    ("unknown key in chain", "chain.Lm", 1.0, r"unknown key chain\.Lm"),
    ("unknown key in sensors", "sensors.lidar", 1.0, r"unknown key sensors\.lidar"),
    ("unknown delta key", "uncertainty.delta.Q", 0.1, r"unknown key uncertainty\.delta\.Q"),
    ("unknown uncertainty table", "uncertainty.extra", {}, r"unknown key uncertainty\.extra"),
    ("missing section", "tire", _DELETE, r"missing section \[tire\]"),
    ("missing key", "vehicle.mass", _DELETE, r"missing key vehicle\.mass"),
    ("missing chain key", "chain.K", _DELETE, r"missing key chain\.K"),
    ("missing processing key", "processing.gap_periods", _DELETE, r"missing key processing\.gap_periods"),
    ("missing w3", "uncertainty.unstructured.w3", _DELETE, r"missing key uncertainty\.unstructured\.w3"),
    ("zero mass", "vehicle.mass", 0.0, r"vehicle\.mass must be > 0, got 0\.0"),
    ("negative R", "chain.R", -0.32, r"chain\.R must be > 0"),
    ("negative rate", "sensors.rate", -1000.0, r"sensors\.rate must be > 0"),
    ("zero gap_periods", "processing.gap_periods", 0, r"processing\.gap_periods must be > 0"),
    ("negative delta", "uncertainty.delta.R", -0.1, r"uncertainty\.delta\.R must be ≥ 0"),
    ("negative w1", "uncertainty.unstructured.w1", -1.0, r"uncertainty\.unstructured\.w1 must be ≥ 0"),
    ("negative min_speed", "processing.min_speed", -0.1, r"processing\.min_speed must be ≥ 0"),
    ("string value", "chain.L", "0.075", r"chain\.L must be a finite number, got '0\.075'"),
    ("boolean value", "tire.c1", True, r"tire\.c1 must be a finite number"),
    ("nan value", "tire.c2", float("nan"), r"tire\.c2 must be a finite number"),
    ("inf value", "vehicle.Iz", float("inf"), r"vehicle\.Iz must be a finite number"),
    ("rho_min above rho", "vehicle.rho_min", 0.30, r"rho_min must not exceed vehicle\.rho"),
    ("fractional counts", "sensors.motor_counts_per_rev", 1000.5, r"sensors\.motor_counts_per_rev must be an integer"),
    ("fractional min_samples", "processing.min_samples", 50.5, r"processing\.min_samples must be an integer"),
    ("mostly_missing above 1", "processing.mostly_missing", 1.5, r"processing\.mostly_missing must be ≤ 1"),
    ("saturation margin 1", "processing.saturation_margin", 1.0, r"processing\.saturation_margin must be < 1"),
    ("section not a table", "chain", 3.0, r"\[chain\] must be a table"),
    ("unknown signal", "signals.csv.torque_fl", "T", r"unknown canonical signal signals\.csv\.torque_fl"),
    ("empty column", "signals.csv.current_fl", "", r"signals\.csv\.current_fl must be a column name"),
    ("bad mcap entry", "signals.mcap.speed", {"topic": "/v"}, r"signals\.mcap\.speed must be"),
    ("unknown signals table", "signals.ros", {}, r"unknown key signals\.ros"),
    ("bad mcap field path", "signals.mcap.speed", {"topic": "/v", "field": "position["},
     r"signals\.mcap\.speed: bad field path 'position\['"),
    ("bad nested field path", "signals.mcap.speed", {"topic": "/v", "field": "a[1][2].b[x]"},
     r"signals\.mcap\.speed: bad field path"),
    ("numeric mcap field", "signals.mcap.speed", {"topic": "/v", "field": 3},
     r"signals\.mcap\.speed: topic and field must be non-empty strings"),
    ("empty mcap topic", "signals.mcap.speed", {"topic": "", "field": "v"},
     r"signals\.mcap\.speed: topic and field must be non-empty strings"),
    ("huge min_samples", "processing.min_samples", 10**20, r"processing\.min_samples must be an integer of at most"),
    ("beyond float range", "processing.min_samples", 10**400, r"processing\.min_samples must be a finite number"),
]


@pytest.mark.parametrize(("what", "key", "value", "pattern"), BAD, ids=[b[0] for b in BAD])
def test_invalid_config_names_key_and_file(tmp_path, what, key, value, pattern):
    doc = _doc()
    _set(doc, key, value)
    p = _write(tmp_path, doc)
    with pytest.raises(ConfigError) as err:
        load_config(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: "), msg
    assert re.search(pattern, msg), msg


def test_valid_edge_values_accepted(tmp_path):
    doc = _doc()
    _set(doc, "uncertainty.delta.fe", 0.0)  # zero bounds and zero w̄ are allowed
    _set(doc, "uncertainty.unstructured.w2", 0)
    _set(doc, "processing.min_speed", 0.0)
    _set(doc, "vehicle.rho_min", 0.28)  # = rho
    _set(doc, "vehicle.mass", 400)  # an integer is a number
    cfg = load_config(_write(tmp_path, doc))
    assert cfg.uncertainty.delta["fe"] == 0.0 and cfg.uncertainty.unstructured[1] == 0.0
    assert cfg.vehicle.mass == 400.0 and isinstance(cfg.vehicle.mass, float)
    assert cfg.name == "robucar"


def test_missing_name_defaults_to_file_stem(tmp_path):
    doc = _doc()
    del doc["name"]
    assert load_config(_write(tmp_path, doc)).name == "car"


def test_unreadable_files(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle\nmass = 3")
    with pytest.raises(ConfigError, match=r"bad\.toml: not valid TOML"):
        load_config(bad)


def test_parse_config_is_frozen():
    cfg = parse_config(_doc(), "x.toml")
    with pytest.raises(AttributeError):
        cfg.vehicle.mass = 1.0  # type: ignore[misc]

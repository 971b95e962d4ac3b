"""Parameter file: round trip, defaults from the configuration, validation errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bgfdi_cli import WHEELS
from bgfdi_cli.config import CHAIN_KEYS, load_config
from bgfdi_cli.errors import ParamsError
from bgfdi_cli.params import ParameterSet, WheelModel, load_params, params_to_doc, write_params


@pytest.fixture(scope="module")
def cfg():
    return load_config()


def test_reference_vehicle_from_config(cfg):
    ps = load_params(None, cfg)
    assert np.allclose(ps.nominal("R"), 0.32)
    assert np.allclose(ps.nominal("K"), 20.0)
    assert np.isclose(ps.delta_rho, (0.28 - 0.27) / 0.28)
    assert np.allclose(ps.rho(), 0.28)
    assert np.allclose(ps.rho_bound(), ps.delta_rho)
    assert ps.unstructured().shape == (4, 3)


def test_round_trip_with_per_wheel_radius(cfg, tmp_path):
    ps = load_params(None, cfg)
    m = ps.wheels["rl"]
    rl = WheelModel(params=m.params.replace(R=0.35), delta=m.delta, unstructured=(0.1, 0.02, 3.0),
                    rho=0.2791, delta_rho=0.002)
    ps2 = dataclasses.replace(ps.with_wheel("rl", rl), meta={"method": "ls", "tool": "bgfdi"})
    p = tmp_path / "params.toml"
    write_params(ps2, p)
    back = load_params(p, cfg)
    assert back == ps2
    assert back.rho()[WHEELS.index("rl")] == 0.2791
    assert back.rho_bound()[WHEELS.index("rl")] == 0.002
    assert back.rho()[WHEELS.index("fl")] == 0.28
    # deterministic bytes
    p2 = tmp_path / "again.toml"
    write_params(ps2, p2)
    assert p.read_bytes() == p2.read_bytes()


def test_doc_layout_matches_design(cfg):
    doc = params_to_doc(ParameterSet.from_config(cfg))
    assert set(doc) == {"meta", "vehicle", "wheel"}
    assert set(doc["wheel"]) == set(WHEELS)
    for w in WHEELS:
        assert set(CHAIN_KEYS) <= set(doc["wheel"][w])
        assert set(doc["wheel"][w]["delta"]) == set(CHAIN_KEYS)
        assert set(doc["wheel"][w]["unstructured"]) == {"w1", "w2", "w3"}
    assert {"Fx", "rho"} <= set(doc["vehicle"]["delta"])


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[wheel.fl]\nL = 1\n", "missing key wheel.fl.R"),
        ("[bogus]\n", "unknown key .bogus"),
        ("not toml = = 1", "not valid TOML"),
    ],
)
def test_errors_name_file_and_key(cfg, tmp_path, text, needle):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ParamsError) as ei:
        load_params(p, cfg)
    assert str(p) in str(ei.value)
    assert needle in str(ei.value)


def test_missing_wheel_and_negative_value(cfg, tmp_path):
    ps = load_params(None, cfg)
    doc = params_to_doc(ps)
    import tomli_w

    del doc["wheel"]["rr"]
    p = tmp_path / "p.toml"
    p.write_text(tomli_w.dumps(doc))
    with pytest.raises(ParamsError, match=r"missing table \[wheel.rr\]"):
        load_params(p, cfg)
    doc = params_to_doc(ps)
    doc["wheel"]["fl"]["Je"] = -1.0
    p.write_text(tomli_w.dumps(doc))
    with pytest.raises(ParamsError, match=r"wheel.fl.Je must be > 0"):
        load_params(p, cfg)


def test_missing_file(cfg, tmp_path):
    with pytest.raises(ParamsError, match="no such file"):
        load_params(tmp_path / "nope.toml", cfg)

"""Property-based tests of the small-file parsers (hypothesis, derandomized, few examples):
configurations (with ``extend``), parameter files, scenarios and the ``--fault`` grammar. Any
input either parses or raises the project's own error type; what bgfdi writes reads back equal
(parameter files, ``config show``, ``Scenario.to_doc``, a fault written in the ``--fault`` grammar).
"""

from __future__ import annotations

import copy
import json
import math
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bgfdi_cli import WHEELS
from bgfdi_cli._config_show import dump_toml
from bgfdi_cli.config import CHAIN_KEYS, DEFAULT_CONFIG, ChainParams, load_config, parse_config
from bgfdi_cli.errors import ConfigError, ParamsError, ScenarioError
from bgfdi_cli.params import ParameterSet, WheelModel, load_params, params_to_doc, parse_params, write_params
from bgfdi_cli.scenario import (
    PARAMETER_TARGETS,
    PROFILES,
    SENSOR_KINDS,
    SENSOR_TARGETS,
    VEHICLE_TARGETS,
    parse_fault_option,
    parse_scenario,
)

FUZZ = settings(derandomize=True, database=None, deadline=None, max_examples=120,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
FEW = settings(FUZZ, max_examples=40)

REFERENCE: dict[str, Any] = tomllib.loads(DEFAULT_CONFIG.read_text(encoding="utf-8"))
CFG = load_config()
PARAMS_DOC = params_to_doc(ParameterSet.from_config(CFG))
SCENARIO_DOC = {"name": "s", "description": "d", "fault": [
    {"target": "R", "wheel": "rl", "profile": "ramp", "start": 5.0, "rate": 0.01, "max": 0.2},
    {"target": "current", "wheel": "fr", "kind": "bias", "start": 1.0, "end": 3.0, "value": 2.0},
    {"target": "speed", "kind": "noise", "profile": "intermittent", "start": 0.0, "sigma": 0.1,
     "period": 2.0, "duty": 0.5},
]}

# ---- TOML-like values: what tomllib may hand a parser (no None), with awkward numbers

_numbers = st.one_of(
    st.integers(), st.integers(min_value=10**300, max_value=10**400), st.just(-(10**400)),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0, -1, 0.0, -0.0, 1e-300, 1e308]),
)
_scalars = st.one_of(st.booleans(), _numbers, st.text(max_size=12))
VALUES = st.recursive(_scalars, lambda kids: st.lists(kids, max_size=3)
                      | st.dictionaries(st.text(max_size=8), kids, max_size=3), max_leaves=6)


def _paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append((*prefix, k))
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.append((*prefix, i))
            out += _paths(v, (*prefix, i))
    return out


def mutated(base: dict[str, Any]) -> st.SearchStrategy[dict[str, Any]]:
    """Documents made from ``base`` by a few replacements, deletions and additions of keys."""
    paths = _paths(base)

    @st.composite
    def build(draw: st.DrawFn) -> dict[str, Any]:
        doc = copy.deepcopy(base)
        for _ in range(draw(st.integers(1, 4))):
            path = draw(st.sampled_from(paths))
            parent: Any = doc
            try:
                for k in path[:-1]:
                    parent = parent[k]
                if not isinstance(parent, dict | list):
                    continue
                action = draw(st.sampled_from(["set", "delete", "add"]))
                if action == "delete" and isinstance(parent, dict):
                    parent.pop(path[-1], None)
                elif action == "add" and isinstance(parent, dict):
                    parent[draw(st.text(min_size=1, max_size=8))] = draw(VALUES)
                else:  # numbers most often: most slots are numbers
                    parent[path[-1]] = draw(st.one_of(_numbers, _numbers, VALUES))
            except (KeyError, IndexError, TypeError):
                continue
        return doc

    return build()


def _parses_or(error: type[Exception], fn: Any, *args: Any) -> Any:
    try:
        return fn(*args)
    except error:
        return None


# ---- configurations


@FUZZ
@given(mutated(REFERENCE))
def test_config_parses_or_raises_config_error(doc):
    cfg = _parses_or(ConfigError, parse_config, doc, "car.toml")
    if cfg is not None:  # and what config show prints of it reads back to the same configuration
        back = parse_config(tomllib.loads(dump_toml({**doc, "name": cfg.name})), "car.toml")
        assert back == cfg


@FEW
@given(extend=st.one_of(VALUES, st.text(max_size=30), st.sampled_from(
    ["builtin:", "builtin:robucar", "builtin:\x00", "a\x00b.toml", "x" * 5000 + ".toml", ".", "/", "b.toml"])),
    rest=mutated({"vehicle": {"mass": 400.0}, "chain": {"R": 0.5}}))
def test_layered_config_parses_or_raises_config_error(extend, rest):
    with tempfile.TemporaryDirectory() as d:
        Path(d, "b.toml").write_text('extend = "builtin:robucar"\n[tire]\nc1 = 1.1\n', encoding="utf-8")
        p = Path(d, "car.toml")
        p.write_text(tomli_w.dumps({"extend": extend, **rest}) if _toml_able({"extend": extend, **rest})
                     else 'extend = "b.toml"\n', encoding="utf-8")
        cfg = _parses_or(ConfigError, load_config, p)
        assert cfg is None or cfg.name == "car"


def _toml_able(doc: dict[str, Any]) -> bool:
    try:
        tomllib.loads(tomli_w.dumps(doc))
    except (TypeError, ValueError, OverflowError):
        return False
    return True


@FEW
@given(st.text(max_size=200))
def test_config_text_parses_or_raises_config_error(text):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d, "car.toml")
        p.write_text(text, encoding="utf-8")
        _parses_or(ConfigError, load_config, p)


# ---- parameter files


@FUZZ
@given(mutated(PARAMS_DOC))
def test_params_parse_or_raise_params_error(doc):
    _parses_or(ParamsError, parse_params, doc, CFG, "car.params.toml")


_pos = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False)
_nonneg = st.floats(min_value=0.0, max_value=10.0, allow_nan=False)


@st.composite
def parameter_sets(draw: st.DrawFn) -> ParameterSet:
    base = ParameterSet.from_config(CFG)
    wheels = {}
    for w in WHEELS:
        wheels[w] = WheelModel(
            params=ChainParams(*(draw(_pos) for _ in CHAIN_KEYS)),
            delta=ChainParams(*(draw(_nonneg) for _ in CHAIN_KEYS)),
            unstructured=(draw(_nonneg), draw(_nonneg), draw(_nonneg)),
            rho=draw(st.none() | _pos), delta_rho=draw(st.none() | _nonneg))
    meta = draw(st.dictionaries(st.text(st.characters(codec="utf-8"), min_size=1, max_size=6),
                                st.text(max_size=10) | st.integers(-10**6, 10**6), max_size=3))
    return ParameterSet(vehicle=base.vehicle, tire=base.tire, wheels=wheels, delta_rho=draw(_nonneg),
                        delta_Fx=draw(_nonneg), speed_uncertainty=draw(_nonneg), meta=meta)


@FEW
@given(parameter_sets())
def test_parameter_files_written_by_bgfdi_read_back_equal(ps):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d, "p.toml")
        write_params(ps, p)
        assert load_params(p, CFG) == ps


# ---- scenarios and --fault


@FUZZ
@given(mutated(SCENARIO_DOC))
def test_scenario_parses_or_raises_scenario_error(doc):
    sc = _parses_or(ScenarioError, parse_scenario, doc, "s.toml")
    if sc is not None:
        assert parse_scenario(sc.to_doc(), "s.toml") == sc


_TOKENS = st.sampled_from([*PARAMETER_TARGETS, *SENSOR_TARGETS, "Fx", *WHEELS, *PROFILES, *SENSOR_KINDS,
                           "start=1", "start=-1", "value=2", "rate=0.1", "max=1", "period=2", "duty=0.5",
                           "gain=1.1", "sigma=0.2", "end=5", "start=nan", "value=1e999", "x=1", "=", ",",
                           "wheel=rl", "kind=bias", "profile=ramp", "start=1,value=2", ""])


@FUZZ
@given(st.one_of(st.lists(_TOKENS, min_size=1, max_size=5).map(":".join), st.text(max_size=40)))
def test_fault_option_parses_or_raises_scenario_error(text):
    _parses_or(ScenarioError, parse_fault_option, text)


def _as_option(fault: Any) -> str:
    """A fault written in the --fault grammar (every field as KEY=VALUE)."""
    d = fault.describe()
    pairs = [f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}" for k, v in d.items()
             if k != "target" and v is not None]
    return f"{fault.target}:{','.join(pairs)}"


@FUZZ
@given(st.sampled_from(SCENARIO_DOC["fault"]), st.floats(0, 1e6), st.floats(-1e3, 1e3).filter(math.isfinite))
def test_fault_option_round_trip(sec, start, amount):
    doc = {**sec, "start": start}
    for key in ("value", "rate", "sigma"):
        if key in doc and not (sec.get("kind") == "noise"):
            doc[key] = amount
    if "end" in doc:
        doc["end"] = start + 1.0
    if "max" in doc:
        doc["max"] = math.copysign(doc["max"], amount)
    fault = parse_scenario({"fault": [doc]}).faults[0]
    assert parse_fault_option(_as_option(fault)) == fault


def test_vehicle_targets_take_no_wheel():  # the grammar's own rule, as a plain example
    assert VEHICLE_TARGETS and parse_fault_option("speed:bias:start=1,value=0.1").wheel is None


# ---- crashes found by the properties above, kept as plain examples


def test_regression_huge_integers_are_errors_not_crashes():
    huge = 10**400
    doc = copy.deepcopy(SCENARIO_DOC)
    doc["fault"][0]["start"] = huge
    assert _parses_or(ScenarioError, parse_scenario, doc, "s.toml") is None
    pdoc = copy.deepcopy(PARAMS_DOC)
    pdoc["wheel"]["rl"]["R"] = huge
    assert _parses_or(ParamsError, parse_params, pdoc, CFG, "p.toml") is None


def test_regression_params_tables_of_the_wrong_type():
    for key, value in (("meta", False), ("vehicle", 3), ("wheel", "x")):
        assert _parses_or(ParamsError, parse_params, {**PARAMS_DOC, key: value}, CFG, "p.toml") is None
    pdoc = copy.deepcopy(PARAMS_DOC)
    pdoc["wheel"]["fl"]["delta"] = [1]
    assert _parses_or(ParamsError, parse_params, pdoc, CFG, "p.toml") is None


def test_regression_extend_with_a_nul_byte():
    with tempfile.TemporaryDirectory() as d:
        p = Path(d, "car.toml")
        p.write_text('extend = "a\\u0000b.toml"\n', encoding="utf-8")
        assert _parses_or(ConfigError, load_config, p) is None


# ---- schemas of MCAP topics (what inspect and config init list)

_JSON = st.recursive(st.none() | st.booleans() | st.floats(allow_nan=False) | st.text(max_size=6)
                     | st.sampled_from(["number", "object", "array", "integer", "properties", "type"]),
                     lambda kids: st.lists(kids, max_size=3) | st.dictionaries(
                         st.sampled_from(["type", "properties", "x", "y", "items"]), kids, max_size=3),
                     max_leaves=12)


_SCHEMA = st.recursive(
    st.fixed_dictionaries({"type": _JSON}),
    lambda kids: st.fixed_dictionaries({"type": _JSON | st.just("object"), "properties": st.dictionaries(
        st.text(max_size=3), kids | _JSON, max_size=3)}), max_leaves=8)


@FUZZ
@given(st.one_of(_SCHEMA.map(lambda v: json.dumps(v).encode()), _JSON.map(lambda v: json.dumps(v).encode()),
                 st.binary(max_size=64)),
       st.lists(st.sampled_from(["float64", "MSG: a/B", "MSG:", "====", "int32[3]", "string", "B", "a/B",
                                 "x", "=", "\n", "#", "[]", "<=3", "v.w"]), max_size=14).map(" ".join))
def test_schema_fields_never_raise(json_bytes, msg_text):
    from bgfdi_cli.logs._contents import schema_fields

    for fields in (schema_fields("jsonschema", json_bytes), schema_fields("ros2msg", msg_text.encode()),
                   schema_fields("protobuf", json_bytes)):
        assert isinstance(fields, tuple) and all(isinstance(f, str) for f in fields)


_TOML_SCALARS = st.one_of(st.booleans(), st.integers(-(2**63), 2**63 - 1), st.floats(allow_nan=False),
                          st.text(max_size=8))
_TOML_DOCS = st.recursive(
    st.dictionaries(st.text(max_size=6), _TOML_SCALARS, max_size=3),
    lambda kids: st.dictionaries(st.text(max_size=6), kids | _TOML_SCALARS | st.lists(_TOML_SCALARS, max_size=3)
                                 | st.lists(kids, max_size=2), max_size=3),
    max_leaves=12)


@FUZZ
@given(_TOML_DOCS)
def test_config_show_writer_reads_back_any_document(doc):
    assert tomllib.loads(dump_toml(doc)) == doc

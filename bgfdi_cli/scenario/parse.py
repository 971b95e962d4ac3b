"""Validation of scenario documents (TOML files, ``--fault`` options): every error names the file
and the field, faults counted from 1 in file order (``scenario.toml: fault[2].wheel: unknown
wheel 'rx'``)."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bgfdi_cli import WHEELS
from bgfdi_cli.errors import ScenarioError
from bgfdi_cli.scenario.model import (
    AMPLITUDE_KEY,
    FORCE_TARGETS,
    PARAMETER_TARGETS,
    PROFILES,
    SENSOR_KINDS,
    SENSOR_TARGETS,
    VEHICLE_TARGETS,
    Fault,
    Scenario,
)

_COMMON_KEYS = frozenset({"target", "wheel", "profile", "start", "end", "kind"})
_PROFILE_KEYS: Mapping[str, frozenset[str]] = {
    "step": frozenset({"value"}),
    "ramp": frozenset({"rate", "max"}),
    "intermittent": frozenset({"value", "period", "duty"}),
}
_ALL_KEYS = _COMMON_KEYS | {"value", "rate", "max", "period", "duty", "gain", "sigma"}


def _number(sec: Mapping[str, Any], key: str, where: str, path: str, *, required: bool = True) -> float | None:
    if key not in sec:
        if required:
            raise ScenarioError(f"{where}.{key}: missing", path)
        return None
    v = sec[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(f"{where}.{key}: must be a number, got {v!r}", path)
    try:
        finite = math.isfinite(v)
    except OverflowError:  # an integer beyond float range
        finite = False
    if not finite:
        raise ScenarioError(f"{where}.{key}: must be finite, got {v!r}", path)
    return float(v)


def _string(sec: Mapping[str, Any], key: str, where: str, path: str) -> str | None:
    if key not in sec:
        return None
    v = sec[key]
    if not isinstance(v, str):
        raise ScenarioError(f"{where}.{key}: must be a string, got {v!r}", path)
    return v


def parse_fault(sec: Mapping[str, Any], where: str = "fault", path: str = "<scenario>") -> Fault:
    """Validate one fault table (``where`` names it in messages, e.g. ``fault[2]``)."""
    if not isinstance(sec, Mapping):
        raise ScenarioError(f"{where}: must be a table", path)
    unknown = sorted(set(sec) - _ALL_KEYS)
    if unknown:
        raise ScenarioError(f"{where}.{unknown[0]}: unknown key", path)
    target = _string(sec, "target", where, path)
    if target is None:
        raise ScenarioError(f"{where}.target: missing", path)
    known = (*PARAMETER_TARGETS, *FORCE_TARGETS, *SENSOR_TARGETS)
    if target not in known:
        raise ScenarioError(f"{where}.target: unknown target {target!r} (one of {' '.join(known)})", path)
    sensor = target in SENSOR_TARGETS

    wheel = _string(sec, "wheel", where, path)
    if target in VEHICLE_TARGETS:
        if wheel is not None:
            raise ScenarioError(f"{where}.wheel: not allowed for the vehicle-level target {target!r}", path)
    elif wheel is None:
        raise ScenarioError(f"{where}.wheel: missing (target {target!r} is per wheel: "
                            f"{' '.join(WHEELS)})", path)
    elif wheel not in WHEELS:
        raise ScenarioError(f"{where}.wheel: unknown wheel {wheel!r} (one of {' '.join(WHEELS)})", path)

    kind = _string(sec, "kind", where, path)
    if sensor:
        if kind is None:
            raise ScenarioError(f"{where}.kind: missing (sensor target {target!r} needs one of "
                                f"{' '.join(SENSOR_KINDS)})", path)
        if kind not in SENSOR_KINDS:
            raise ScenarioError(f"{where}.kind: unknown kind {kind!r} (one of {' '.join(SENSOR_KINDS)})", path)
    elif kind is not None:
        raise ScenarioError(f"{where}.kind: only sensor faults have a kind (target {target!r})", path)

    profile = _string(sec, "profile", where, path)
    if profile is None:
        profile = "ramp" if kind == "drift" else "step"
    if profile not in PROFILES:
        raise ScenarioError(f"{where}.profile: unknown profile {profile!r} (one of {' '.join(PROFILES)})", path)
    if kind == "drift" and profile != "ramp":
        raise ScenarioError(f"{where}.profile: a drift is a ramp, got {profile!r}", path)
    if kind in ("stuck", "dropout") and profile == "ramp":
        raise ScenarioError(f"{where}.profile: a {kind} fault has no ramp (step or intermittent)", path)

    # which keys this fault may carry
    amp_key = AMPLITUDE_KEY[kind]
    allowed = set(_COMMON_KEYS)
    if profile == "ramp":
        allowed |= {"rate", "max"}
    else:
        if amp_key is not None:
            allowed.add(amp_key)
        if profile == "intermittent":
            allowed |= {"period", "duty"}
    extra = sorted(set(sec) - allowed)
    if extra:
        what = f"{profile} {kind} fault" if kind else f"{profile} fault"
        raise ScenarioError(f"{where}.{extra[0]}: not a field of a {what}", path)

    start = _number(sec, "start", where, path)
    assert start is not None
    if start < 0:
        raise ScenarioError(f"{where}.start: must be ≥ 0 s, got {start!r}", path)
    end = _number(sec, "end", where, path, required=False)
    if end is not None and end <= start:
        raise ScenarioError(f"{where}.end: must be after start ({start!r} s), got {end!r}", path)

    value = rate = cap = period = duty = None
    if profile == "ramp":
        rate = _number(sec, "rate", where, path)
        cap = _number(sec, "max", where, path, required=False)
        assert rate is not None
        if cap is not None and cap * rate < 0:
            raise ScenarioError(f"{where}.max: must have the sign of rate ({rate!r}), got {cap!r}", path)
        if kind == "noise" and rate < 0:
            raise ScenarioError(f"{where}.rate: σ cannot decrease, got {rate!r}", path)
    elif amp_key is not None:
        value = _number(sec, amp_key, where, path)
        assert value is not None
        if kind == "noise" and value < 0:
            raise ScenarioError(f"{where}.sigma: must be ≥ 0, got {value!r}", path)
    if profile == "intermittent":
        period = _number(sec, "period", where, path)
        duty = _number(sec, "duty", where, path)
        assert period is not None and duty is not None
        if period <= 0:
            raise ScenarioError(f"{where}.period: must be > 0 s, got {period!r}", path)
        if not 0 < duty <= 1:
            raise ScenarioError(f"{where}.duty: must be in (0, 1], got {duty!r}", path)
    return Fault(target=target, wheel=wheel, profile=profile, start=start, end=end, kind=kind,
                 value=value, rate=rate, max=cap, period=period, duty=duty)


def parse_scenario(doc: Mapping[str, Any], path: str = "<scenario>", *,
                   extra_keys: tuple[str, ...] = ()) -> Scenario:
    """Validate a parsed scenario document (see the module docstring) and build a :class:`Scenario`.

    ``extra_keys``: further top-level keys the caller handles itself (ignored here), so that a
    command may keep its own settings in the same file.
    """
    allowed = {"name", "description", "fault", "road", "speed_source", *extra_keys}
    unknown = sorted(set(doc) - allowed)
    if unknown:
        raise ScenarioError(f"{unknown[0]}: unknown key", path)
    name = doc.get("name", Path(path).stem if path and not path.startswith("<") else "scenario")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"name: must be a non-empty string, got {name!r}", path)
    desc = doc.get("description", "")
    if not isinstance(desc, str):
        raise ScenarioError(f"description: must be a string, got {desc!r}", path)
    raw = doc.get("fault", [])
    if isinstance(raw, Mapping):
        raise ScenarioError("fault: must be an array of tables, written [[fault]]", path)
    if not isinstance(raw, list | tuple):
        raise ScenarioError(f"fault: must be an array of tables, got {raw!r}", path)
    faults = tuple(parse_fault(sec, f"fault[{i}]", path) for i, sec in enumerate(raw, start=1))
    from bgfdi_cli.scenario.road import parse_road, parse_speed_source

    road_raw = doc.get("road", [])
    if not isinstance(road_raw, list | tuple):
        raise ScenarioError("road: must be an array of tables, written [[road]]", path)
    road = tuple(parse_road(sec, f"road[{i}]", path) for i, sec in enumerate(road_raw, start=1))
    source = parse_speed_source(doc["speed_source"], path) if "speed_source" in doc else None
    return Scenario(name=name, faults=faults, path=None if path.startswith("<") else path,
                    description=desc, road=road, speed_source=source)


def load_scenario(path: str | Path, *, extra_keys: tuple[str, ...] = ()) -> Scenario:
    """Read and validate a scenario TOML file."""
    from bgfdi_cli._filekinds import check_kind, refuse_log
    from bgfdi_cli._files import read_toml

    refuse_log(path, "scenario", ScenarioError)
    doc = read_toml(path, ScenarioError)
    check_kind(doc, "scenario", path, ScenarioError)  # a configuration or parameter file given as -s
    return parse_scenario(doc, str(Path(path)), extra_keys=extra_keys)


def scenario_from_options(path: str | os.PathLike[str] | None, fault_specs: Sequence[str]) -> Scenario | None:
    """The scenario of a command line: ``-s FILE`` plus any ``--fault SPEC`` (appended), a
    scenario of the ``--fault`` faults alone, or None when neither is given."""
    from bgfdi_cli.scenario.option import parse_fault_option

    extra = tuple(parse_fault_option(f) for f in fault_specs)
    if path is not None:
        scenario = load_scenario(path)
        return dataclasses.replace(scenario, faults=scenario.faults + extra)
    if not extra:
        return None
    return Scenario(name="+".join(f.name for f in extra), faults=extra, path="--fault")

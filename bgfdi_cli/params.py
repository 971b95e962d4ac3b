"""Parameter file (identification output, docs/design.md §5.8): nominal values and uncertainty bounds per wheel.

``diagnose`` and ``inject`` read it; without one they use the reference vehicle's configuration.
Layout (TOML)::

    [meta]                   tool version, method, source logs and their sha256, created_utc
    [vehicle]                N, rho, rho_min, mass, track, ... (SI)
    [vehicle.delta]          Fx, rho — relative bounds; speed_uncertainty δv [m/s]
    [wheel.<w>]              L, R, ke, Je, fe, K, Js, fs — nominal, SI; optional rho [m]
                             (effective rolling radius from a road calibration)
    [wheel.<w>.delta]        relative structured bounds δ̄, same keys (+ optional rho)
    [wheel.<w>.unstructured] w1 [V], w2 [N·m], w3 [N·m]
    [speed_source]           latency_s [s] — the vehicle-speed source's latency, estimated from
                             the road drives (optional; diagnose reads speed and yaw rate that
                             much later)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from bgfdi_cli import WHEELS
from bgfdi_cli._atomic import atomic_open, sha256_file
from bgfdi_cli._files import read_toml
from bgfdi_cli.config import (
    CHAIN_KEYS,
    ChainParams,
    TireParams,
    VehicleConfig,
    VehicleParams,
    load_config,
)
from bgfdi_cli.errors import ParamsError


@dataclass(frozen=True)
class WheelModel:
    """One wheel's identified chain: nominal parameters, relative bounds δ̄, and w̄1..w̄3.

    ``rho`` is this wheel's effective rolling radius [m] when a road calibration identified it
    (``None``: the vehicle's ``rho``); ``delta_rho`` its relative bound (``None``: the vehicle's).
    """

    params: ChainParams
    delta: ChainParams
    unstructured: tuple[float, float, float]
    rho: float | None = None
    delta_rho: float | None = None


@dataclass(frozen=True)
class ParameterSet:
    """Everything the residuals and thresholds need (docs/design.md §3, §5).

    Attributes
    ----------
    vehicle : VehicleParams
    tire : TireParams
    wheels : Mapping[str, WheelModel]   — keyed by wheel name, all four present
    delta_rho : float                   — δ̄ρ = (ρn − ρmin)/ρn unless identified
    delta_Fx : float                    — δ̄Fx, relative tire-force model bound
    speed_uncertainty : float           — δv [m/s], bound on the speed measurement error
    meta : Mapping[str, Any]            — provenance (the parameter file's [meta])
    origin : Mapping[str, str]          — where the values come from: ``source`` "reference" (the
                                          configuration's nominal values, no parameter file) with
                                          ``configuration``, or "file" with ``path`` and ``sha256``
    speed_latency : float or None       — latency of the speed source [s] (None: not estimated)
    """

    vehicle: VehicleParams
    tire: TireParams
    wheels: Mapping[str, WheelModel]
    delta_rho: float
    delta_Fx: float
    speed_uncertainty: float
    meta: Mapping[str, Any] = field(default_factory=dict)
    speed_latency: float | None = None
    origin: Mapping[str, str] = field(default_factory=dict, compare=False)  # not part of the values

    def nominal(self, key: str) -> np.ndarray:
        """Nominal value of chain parameter ``key`` for each wheel, shape (4,), order fl fr rl rr."""
        return np.array([getattr(self.wheels[w].params, key) for w in WHEELS])

    def bound(self, key: str) -> np.ndarray:
        """Relative structured bound δ̄ of ``key`` for each wheel, shape (4,)."""
        return np.array([getattr(self.wheels[w].delta, key) for w in WHEELS])

    def rho(self) -> np.ndarray:
        """Effective rolling radius ρn of each wheel [m], shape (4,)."""
        return np.array([self.wheels[w].rho if self.wheels[w].rho is not None else self.vehicle.rho
                         for w in WHEELS])

    def rho_bound(self) -> np.ndarray:
        """Relative bound δ̄ρ of each wheel's radius, shape (4,)."""
        return np.array([self.wheels[w].delta_rho if self.wheels[w].delta_rho is not None
                         else self.delta_rho for w in WHEELS])

    def unstructured(self) -> np.ndarray:
        """w̄1..w̄3 for each wheel, shape (4, 3) [V, N·m, N·m]."""
        return np.array([self.wheels[w].unstructured for w in WHEELS], dtype=float)

    def with_wheel(self, wheel: str, model: WheelModel) -> ParameterSet:
        """A copy with one wheel's model replaced."""
        return dataclasses.replace(self, wheels={**self.wheels, wheel: model})

    @classmethod
    def from_config(cls, cfg: VehicleConfig) -> ParameterSet:
        """The reference vehicle: configured chain on every wheel, default bounds."""
        d = cfg.uncertainty.delta
        delta = ChainParams(**{k: d[k] for k in CHAIN_KEYS})
        wm = WheelModel(params=cfg.chain, delta=delta, unstructured=cfg.uncertainty.unstructured)
        v = cfg.vehicle
        return cls(
            vehicle=v,
            tire=cfg.tire,
            wheels={w: wm for w in WHEELS},
            delta_rho=(v.rho - v.rho_min) / v.rho,
            delta_Fx=d["Fx"],
            speed_uncertainty=cfg.sensors.speed_uncertainty,
            meta={"source": f"configuration {cfg.name}"},
            origin={"source": "reference", "configuration": cfg.name},
        )


def _finite(v: float) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond float range
        return False


def _table(v: Any, where: str, path: str) -> Mapping[str, Any]:
    if not isinstance(v, Mapping):
        raise ParamsError(f"[{where}] must be a table, got {v!r}", path)
    return v


def _num(tbl: Mapping[str, Any], key: str, where: str, path: str, *, positive: bool) -> float:
    if key not in tbl:
        raise ParamsError(f"missing key {where}.{key}", path)
    v = tbl[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not _finite(v):
        raise ParamsError(f"{where}.{key} must be a finite number, got {v!r}", path)
    if positive and v <= 0:
        raise ParamsError(f"{where}.{key} must be > 0, got {v!r}", path)
    if not positive and v < 0:
        raise ParamsError(f"{where}.{key} must be ≥ 0, got {v!r}", path)
    return float(v)


def _check_keys(tbl: Mapping[str, Any], allowed: set[str], where: str, path: str) -> None:
    unknown = sorted(set(tbl) - allowed)
    if unknown:
        raise ParamsError(f"unknown key {where}.{unknown[0]}", path)


def parse_params(doc: Mapping[str, Any], cfg: VehicleConfig, path: str = "<params>") -> ParameterSet:
    """Build a :class:`ParameterSet` from a parsed parameter file; missing [vehicle] keys fall back
    to the configuration, missing wheels are errors."""
    _check_keys(doc, {"meta", "vehicle", "wheel", "speed_source"}, "", path)
    src = doc.get("speed_source")
    latency = None
    if src is not None:
        if not isinstance(src, Mapping):
            raise ParamsError("[speed_source] must be a table", path)
        _check_keys(src, {"latency_s"}, "speed_source", path)
        v = src.get("latency_s")
        if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or abs(v) > 1.0:
            raise ParamsError(f"speed_source.latency_s must be a number of seconds within ±1, got {v!r}", path)
        latency = float(v)
    vdoc = dict(_table(doc.get("vehicle", {}), "vehicle", path))
    vdelta = _table(vdoc.pop("delta", {}), "vehicle.delta", path)
    vnames = {f.name for f in fields(VehicleParams)}
    _check_keys(vdoc, vnames, "vehicle", path)
    vehicle = dataclasses.replace(
        cfg.vehicle, **{k: _num(vdoc, k, "vehicle", path, positive=True) for k in vdoc}
    )
    _check_keys(vdelta, {"Fx", "rho", "speed_uncertainty"}, "vehicle.delta", path)
    delta_rho = (
        _num(vdelta, "rho", "vehicle.delta", path, positive=False)
        if "rho" in vdelta
        else (vehicle.rho - vehicle.rho_min) / vehicle.rho
    )
    delta_fx = (
        _num(vdelta, "Fx", "vehicle.delta", path, positive=False)
        if "Fx" in vdelta
        else cfg.uncertainty.delta["Fx"]
    )
    dv = (
        _num(vdelta, "speed_uncertainty", "vehicle.delta", path, positive=False)
        if "speed_uncertainty" in vdelta
        else cfg.sensors.speed_uncertainty
    )
    wdoc = _table(doc.get("wheel", {}), "wheel", path)
    _check_keys(wdoc, set(WHEELS), "wheel", path)
    wheels: dict[str, WheelModel] = {}
    for w in WHEELS:
        if w not in wdoc:
            raise ParamsError(f"missing table [wheel.{w}]", path)
        t = dict(_table(wdoc[w], f"wheel.{w}", path))
        dt = t.pop("delta", None)
        ut = t.pop("unstructured", None)
        w_rho = _num(t, "rho", f"wheel.{w}", path, positive=True) if "rho" in t else None
        t.pop("rho", None)
        _check_keys(t, set(CHAIN_KEYS), f"wheel.{w}", path)
        params = ChainParams(**{k: _num(t, k, f"wheel.{w}", path, positive=True) for k in CHAIN_KEYS})
        w_drho = None
        if dt is None:
            delta = ChainParams(**{k: cfg.uncertainty.delta[k] for k in CHAIN_KEYS})
        else:
            dt = dict(_table(dt, f"wheel.{w}.delta", path))
            w_drho = _num(dt, "rho", f"wheel.{w}.delta", path, positive=False) if "rho" in dt else None
            dt.pop("rho", None)
            _check_keys(dt, set(CHAIN_KEYS), f"wheel.{w}.delta", path)
            delta = ChainParams(
                **{k: _num(dt, k, f"wheel.{w}.delta", path, positive=False) for k in CHAIN_KEYS}
            )
        if ut is None:
            unstructured = cfg.uncertainty.unstructured
        else:
            _check_keys(_table(ut, f"wheel.{w}.unstructured", path), {"w1", "w2", "w3"}, f"wheel.{w}.unstructured", path)
            unstructured = tuple(
                _num(ut, k, f"wheel.{w}.unstructured", path, positive=False)
                for k in ("w1", "w2", "w3")
            )
        wheels[w] = WheelModel(params=params, delta=delta, unstructured=unstructured,  # type: ignore[arg-type]
                               rho=w_rho, delta_rho=w_drho)
    return ParameterSet(
        vehicle=vehicle,
        tire=cfg.tire,
        wheels=wheels,
        delta_rho=delta_rho,
        delta_Fx=delta_fx,
        speed_uncertainty=dv,
        meta=dict(_table(doc.get("meta", {}), "meta", path)),
        speed_latency=latency,
    )


def load_params(path: str | Path | None, cfg: VehicleConfig | None = None) -> ParameterSet:
    """Read a parameter file; ``None`` gives the reference vehicle of ``cfg`` (default config)."""
    cfg = cfg if cfg is not None else load_config()
    if path is None:
        return ParameterSet.from_config(cfg)
    p = Path(path)
    from bgfdi_cli._filekinds import check_kind, refuse_log

    refuse_log(p, "params", ParamsError)
    doc = read_toml(p, ParamsError)
    check_kind(doc, "params", p, ParamsError)  # a configuration or a scenario given as -p: say so
    ps = parse_params(doc, cfg, str(p))
    return dataclasses.replace(ps, origin={"source": "file", "path": str(p), "sha256": sha256_file(p)})


def params_to_doc(ps: ParameterSet) -> dict[str, Any]:
    """The TOML document of a :class:`ParameterSet` (deterministic key order)."""
    vehicle = {f.name: float(getattr(ps.vehicle, f.name)) for f in fields(VehicleParams)}
    vehicle["delta"] = {
        "Fx": float(ps.delta_Fx),
        "rho": float(ps.delta_rho),
        "speed_uncertainty": float(ps.speed_uncertainty),
    }
    wheel: dict[str, Any] = {}
    for w in WHEELS:
        m = ps.wheels[w]
        wheel[w] = {k: float(getattr(m.params, k)) for k in CHAIN_KEYS}
        if m.rho is not None:
            wheel[w]["rho"] = float(m.rho)
        wheel[w]["delta"] = {k: float(getattr(m.delta, k)) for k in CHAIN_KEYS}
        if m.delta_rho is not None:
            wheel[w]["delta"]["rho"] = float(m.delta_rho)
        wheel[w]["unstructured"] = {
            k: float(v) for k, v in zip(("w1", "w2", "w3"), m.unstructured, strict=True)
        }
    doc = {"meta": dict(ps.meta), "vehicle": vehicle, "wheel": wheel}
    if ps.speed_latency is not None:
        doc["speed_source"] = {"latency_s": float(ps.speed_latency)}
    return doc


def write_params(ps: ParameterSet, path: str | Path) -> None:
    """Write a parameter file atomically."""
    doc = params_to_doc(ps)
    header = "# bgfdi parameter file (docs/design.md §5.8). SI units; delta = relative bounds; w1 [V], w2, w3 [N·m].\n"
    with atomic_open(path, "w", encoding="utf-8") as fh:
        fh.write(header)
        fh.write(tomli_w.dumps(doc))

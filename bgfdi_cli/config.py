"""Vehicle configuration (``configs/robucar.toml``), loaded once into frozen dataclasses.

The configuration holds the reference vehicle (docs/design.md §2.1), the tire model, the default traction
chain parameters, sensor specifications, default uncertainty bounds and the signal map (docs/design.md §1.3).
Validation is strict: unknown keys, missing keys and non-positive physical values are errors that
name the key and the file.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.errors import ConfigError
from bgfdi_cli.model.arrs import WHEEL_SENSORS
from bgfdi_cli.model.chain import CHAIN_KEYS
from bgfdi_cli.signal_map import CanMap, CanSignal, MdfChannel, Scaling, TimeSpec  # noqa: F401 - re-exported

#: Canonical per-wheel signal stems; the canonical name is ``f"{stem}_{wheel}"``.
WHEEL_SIGNALS: tuple[str, ...] = WHEEL_SENSORS
#: Canonical vehicle-level signals, all optional (``speed`` is needed for r3).
VEHICLE_SIGNALS: tuple[str, ...] = ("speed", "yaw_rate", "x", "y", "heading")
#: Every canonical signal except ``time``.
CANONICAL_SIGNALS: tuple[str, ...] = tuple(
    f"{s}_{w}" for s in WHEEL_SIGNALS for w in WHEELS
) + VEHICLE_SIGNALS

DEFAULT_CONFIG = Path(__file__).resolve().parent / "data" / "robucar.toml"


@dataclass(frozen=True)
class ChainParams:
    """Parameters of one wheel's traction chain (SI).

    L [H], R [Ω], ke [V·s/rad = N·m/A], Je [kg·m²], fe [N·m·s/rad], K [N·m/rad],
    Js [kg·m²], fs [N·m·s/rad].
    """

    L: float
    R: float
    ke: float
    Je: float
    fe: float
    K: float
    Js: float
    fs: float

    def as_array(self) -> np.ndarray:
        """Θ = [L, R, ke, Je, fe, K, Js, fs], shape (8,)."""
        return np.array([getattr(self, k) for k in CHAIN_KEYS], dtype=float)

    @classmethod
    def from_array(cls, theta: np.ndarray) -> ChainParams:
        """Inverse of :meth:`as_array`."""
        return cls(*(float(v) for v in np.asarray(theta, dtype=float).reshape(8)))

    def replace(self, **changes: float) -> ChainParams:
        """A copy with some parameters changed."""
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class VehicleParams:
    """Vehicle-level parameters (SI): gear ratio, wheel radius, mass, geometry, resistances."""

    N: float
    rho: float
    rho_min: float
    mass: float
    length: float
    width: float
    track: float
    wheelbase: float
    Iz: float
    Crr: float
    CdA: float
    c_yaw: float
    rho_air: float
    g: float
    supply_voltage: float
    motor_power: float
    max_speed: float

    @property
    def Fz(self) -> float:
        """Static normal load per wheel, m·g/4 [N] (docs/design.md §2)."""
        return self.mass * self.g / 4.0


@dataclass(frozen=True)
class TireParams:
    """Burckhardt tire–road friction coefficients and the slip-denominator floor ``v_eps`` [m/s]."""

    c1: float
    c2: float
    c3: float
    v_eps: float


@dataclass(frozen=True)
class SensorSpec:
    """Sensor specification: rates [Hz], encoder resolution [counts/rev], noise 1σ, speed bound δv."""

    rate: float
    motor_counts_per_rev: int
    wheel_counts_per_rev: int
    current_sigma: float
    voltage_sigma: float
    speed_rate: float
    speed_sigma: float
    speed_uncertainty: float
    yaw_rate_sigma: float


@dataclass(frozen=True)
class UncertaintyDefaults:
    """Default relative structured bounds δ̄ (chain keys and ``Fx``), their floors, and w̄1..w̄3;
    ``road``: the road surfaces the r3 threshold holds on (names of ``model.tire.SURFACES``; the
    bound covers every surface whose μ(λ) lies between them, docs/design.md §3.4)."""

    delta: Mapping[str, float]
    floor: Mapping[str, float]
    unstructured: tuple[float, float, float]
    road: tuple[str, ...] = ("dry", "snow")


@dataclass(frozen=True)
class ProcessingConfig:
    """Loader and masking settings."""

    gap_periods: float
    min_speed: float
    saturation_margin: float
    mostly_missing: float
    min_samples: int


@dataclass(frozen=True)
class SignalMap:
    """Where each canonical signal comes from.

    ``csv[name]`` is the CSV (and Parquet) column; ``mcap[name]`` is ``(topic, field)``;
    ``mdf[name]`` an MDF channel; ``can`` the DBC and its signals. ``scaling[section][name]`` is the
    unit and scaling of an entry that gives one, ``time[section]`` the time entry's unit and epoch.
    """

    csv: Mapping[str, str]
    mcap: Mapping[str, tuple[str, str]]
    mdf: Mapping[str, MdfChannel] = dataclasses.field(default_factory=dict)
    can: CanMap | None = None
    scaling: Mapping[str, Mapping[str, Scaling]] = dataclasses.field(default_factory=dict)
    time: Mapping[str, TimeSpec] = dataclasses.field(default_factory=dict)
    #: ``[signals.mcap] time``: the message field holding the sample time (a
    #: ``builtin_interfaces/Time``, e.g. ``"header.stamp"``); None for the record's ``log_time``
    mcap_time: str | None = None

    def mcap_topics(self) -> tuple[str, ...]:
        """The distinct MCAP topics the map reads, sorted."""
        return tuple(sorted({t for t, _ in self.mcap.values()}))


@dataclass(frozen=True)
class VehicleConfig:
    """The whole vehicle configuration."""

    name: str
    path: str
    vehicle: VehicleParams
    tire: TireParams
    chain: ChainParams
    sensors: SensorSpec
    uncertainty: UncertaintyDefaults
    processing: ProcessingConfig
    signals: SignalMap


# ----------------------------------------------------------------------------------------------
# loading and validation


def _section(doc: Mapping[str, Any], key: str, path: str) -> Mapping[str, Any]:
    if key not in doc:
        raise ConfigError(f"missing section [{key}]", path)
    sec = doc[key]
    if not isinstance(sec, Mapping):
        raise ConfigError(f"[{key}] must be a table", path)
    return sec


def _finite(v: float) -> bool:
    """Whether a TOML number is finite (an integer beyond float range is not)."""
    try:
        return bool(np.isfinite(float(v)))
    except OverflowError:
        return False


def _numbers(
    sec: Mapping[str, Any],
    keys: tuple[str, ...],
    where: str,
    path: str,
    *,
    positive: bool = True,
    nonneg: tuple[str, ...] = (),
) -> dict[str, float]:
    unknown = sorted(set(sec) - set(keys))
    if unknown:
        raise ConfigError(f"unknown key {where}.{unknown[0]}", path)
    out: dict[str, float] = {}
    for k in keys:
        if k not in sec:
            raise ConfigError(f"missing key {where}.{k}", path)
        v = sec[k]
        if isinstance(v, bool) or not isinstance(v, int | float) or not _finite(v):
            raise ConfigError(f"{where}.{k} must be a finite number, got {v!r}", path)
        if k in nonneg:
            if v < 0:
                raise ConfigError(f"{where}.{k} must be ≥ 0, got {v!r}", path)
        elif positive and v <= 0:
            raise ConfigError(f"{where}.{k} must be > 0, got {v!r}", path)
        out[k] = float(v)
    return out


def _names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls))


def _signal_map(sec: Mapping[str, Any], path: str) -> SignalMap:
    from bgfdi_cli import signal_map as sm

    allowed = {"csv", "mcap", "mdf", "can"}
    unknown = sorted(set(sec) - allowed)
    if unknown:
        raise ConfigError(f"unknown key signals.{unknown[0]}", path)
    csv_sec = _section(sec, "csv", path)
    mcap_sec = _section(sec, "mcap", path)
    csv, csv_scaling, csv_time = sm.parse_csv_map(csv_sec, path)
    mcap: dict[str, tuple[str, str]] = {}
    mcap_scaling: dict[str, Scaling] = {}
    mcap_time = None
    for k, v in mcap_sec.items():
        if k == "time":
            from bgfdi_cli._fieldpath import compile_path

            try:
                if not isinstance(v, str):
                    raise ValueError("must be a message field such as \"header.stamp\", or \"log_time\"")
                compile_path(v)
            except ValueError as exc:
                raise ConfigError(f"signals.mcap.time: {exc}", path) from None
            mcap_time = None if v == "log_time" else v
            continue
        if k not in CANONICAL_SIGNALS:
            raise ConfigError(f"unknown canonical signal signals.mcap.{k}", path)
        if not isinstance(v, Mapping) or not {"topic", "field"} <= set(v) <= {"topic", "field", *sm.SCALING_KEYS}:
            raise ConfigError(f"signals.mcap.{k} must be {{ topic = ..., field = ... }}", path)
        if not all(isinstance(v[x], str) and v[x] for x in ("topic", "field")):
            raise ConfigError(f"signals.mcap.{k}: topic and field must be non-empty strings", path)
        from bgfdi_cli._fieldpath import compile_path

        try:
            compile_path(v["field"])
        except ValueError as exc:
            raise ConfigError(f"signals.mcap.{k}: {exc} (names joined by '.', each with at most one "
                              "[index])", path) from None
        mcap[k] = (v["topic"], v["field"])
        sc = sm.entry_scaling(k, v, f"signals.mcap.{k}", path)  # unit, scale, offset
        if sc is not None:
            mcap_scaling[k] = sc
    mdf, mdf_scaling, mdf_time = sm.parse_mdf_map(sec.get("mdf", {}), path)
    can, can_scaling = sm.parse_can_map(sec.get("can"), path)
    scaling = {s: m for s, m in (("csv", csv_scaling), ("mcap", mcap_scaling), ("mdf", mdf_scaling),
                                 ("can", can_scaling)) if m}
    times = {s: t for s, t in (("csv", csv_time), ("mdf", mdf_time)) if t is not None}
    return SignalMap(csv=csv, mcap=mcap, mdf=mdf, can=can, scaling=scaling, time=times, mcap_time=mcap_time)


def parse_config(doc: Mapping[str, Any], path: str = "<config>") -> VehicleConfig:
    """Validate a parsed TOML document and build a :class:`VehicleConfig`.

    A document with ``extend`` is resolved first (:mod:`bgfdi_cli._config_layers`; a relative
    ``extend`` is taken from ``path``'s folder).
    """
    if "extend" in doc:
        from bgfdi_cli._config_layers import layers, parse_layered
        from bgfdi_cli._files import read_toml

        return parse_layered(layers(doc, path, lambda p: read_toml(p, ConfigError)), parse_config)
    top = {"name", "vehicle", "tire", "chain", "sensors", "uncertainty", "processing", "signals"}
    unknown = sorted(set(doc) - top)
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]}", path)
    name = doc.get("name", Path(path).stem)
    veh = VehicleParams(**_numbers(_section(doc, "vehicle", path), _names(VehicleParams), "vehicle", path))
    if veh.rho_min > veh.rho:
        raise ConfigError("vehicle.rho_min must not exceed vehicle.rho", path)
    tire = TireParams(**_numbers(_section(doc, "tire", path), _names(TireParams), "tire", path))
    chain = ChainParams(**_numbers(_section(doc, "chain", path), CHAIN_KEYS, "chain", path))
    s = _numbers(_section(doc, "sensors", path), _names(SensorSpec), "sensors", path)
    for k in ("motor_counts_per_rev", "wheel_counts_per_rev"):
        if s[k] != int(s[k]):
            raise ConfigError(f"sensors.{k} must be an integer", path)
    sensors = SensorSpec(
        **{k: (int(v) if k.endswith("counts_per_rev") else v) for k, v in s.items()}
    )
    unc = _section(doc, "uncertainty", path)
    unknown = sorted(set(unc) - {"delta", "floor", "unstructured", "road"})
    if unknown:
        raise ConfigError(f"unknown key uncertainty.{unknown[0]}", path)
    delta = _numbers(_section(unc, "delta", path), (*CHAIN_KEYS, "Fx"), "uncertainty.delta", path,
                     nonneg=(*CHAIN_KEYS, "Fx"))
    floor = _numbers(_section(unc, "floor", path), CHAIN_KEYS, "uncertainty.floor", path,
                     nonneg=CHAIN_KEYS)
    w = _numbers(_section(unc, "unstructured", path), ("w1", "w2", "w3"),
                 "uncertainty.unstructured", path, nonneg=("w1", "w2", "w3"))
    proc = _numbers(_section(doc, "processing", path), _names(ProcessingConfig), "processing", path,
                    nonneg=("saturation_margin", "min_speed"))
    if proc["min_samples"] != int(proc["min_samples"]) or proc["min_samples"] > 10**9:
        raise ConfigError(f"processing.min_samples must be an integer of at most 10⁹, got "
                          f"{proc['min_samples']:.15g}", path)
    if proc["mostly_missing"] > 1:
        raise ConfigError(f"processing.mostly_missing must be ≤ 1 (a fraction), got {proc['mostly_missing']!r}",
                          path)
    if proc["saturation_margin"] >= 1:
        raise ConfigError("processing.saturation_margin must be < 1 (a fraction of the supply), got "
                          f"{proc['saturation_margin']!r}", path)
    processing = ProcessingConfig(**{**proc, "min_samples": int(proc["min_samples"])})
    signals = _signal_map(_section(doc, "signals", path), path)
    return VehicleConfig(
        name=str(name),
        path=str(path),
        vehicle=veh,
        tire=tire,
        chain=chain,
        sensors=sensors,
        uncertainty=UncertaintyDefaults(delta=delta, floor=floor,
                                        unstructured=(w["w1"], w["w2"], w["w3"]),
                                        road=_road_range(unc.get("road", ["dry", "snow"]), path)),
        processing=processing,
        signals=signals,
    )


def _road_range(v: Any, path: str) -> tuple[str, ...]:
    """``uncertainty.road``: a non-empty list of known surface names."""
    from bgfdi_cli.model.tire import SURFACES

    if not isinstance(v, list) or not v or not all(isinstance(x, str) for x in v):
        raise ConfigError(f"uncertainty.road must be a non-empty list of surface names, got {v!r}", path)
    for x in v:
        if x not in SURFACES:
            raise ConfigError(f"uncertainty.road: unknown road surface {x!r} (known: {', '.join(SURFACES)})", path)
    return tuple(v)


def load_config(path: str | Path | None = None) -> VehicleConfig:
    """Load and validate a vehicle configuration; ``None`` loads the reference vehicle."""
    p = Path(path) if path is not None else DEFAULT_CONFIG
    from bgfdi_cli._config_layers import layers, parse_layered
    from bgfdi_cli._filekinds import check_kind, refuse_log
    from bgfdi_cli._files import read_toml

    refuse_log(p, "config", ConfigError)
    chain = layers(read_toml(p, ConfigError), str(p), lambda q: read_toml(q, ConfigError))
    for layer in chain:  # a parameter file or a scenario given as a configuration: say so
        check_kind(layer.doc, "config", layer.label, ConfigError)
    return parse_layered(chain, parse_config)

"""The signal map of a vehicle configuration (``[signals]``, docs/design.md §1.3): which column,
topic field, MDF channel or CAN signal feeds each canonical signal, in which unit and scaling.

Every entry is a name or a table: ``current_fl = "I_FL"`` or
``current_fl = { column = "I_FL", unit = "mA", scale = -1, offset = 0 }``. The logged values are
first converted from ``unit`` to the canonical SI unit (pint), then ``SI = converted·scale +
offset``. The time entry takes ``unit`` (``s``, ``ms``, ``us``, ``ns``) and ``epoch``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bgfdi_cli.errors import ConfigError


@dataclass(frozen=True)
class Scaling:
    """How logged values become the canonical SI signal (docs/design.md §1.9): first the pint
    ``unit`` of the logged values is converted to the signal's SI unit, then
    ``SI = converted·scale + offset`` (``offset`` in the SI unit). ``unit`` None: already SI (or,
    for MDF and CAN, the unit the file or DBC gives)."""

    unit: str | None = None
    scale: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class TimeSpec:
    """The time entry: ``unit`` of the stamps (``s``, ``ms``, ``us``, ``ns``; ISO-8601 text and
    timestamp columns need none) and whether they are an epoch (None: decided by magnitude)."""

    unit: str = "s"
    epoch: bool | None = None


@dataclass(frozen=True)
class MdfChannel:
    """An MDF channel by name, with its channel group when the name repeats."""

    channel: str
    group: int | None = None


@dataclass(frozen=True)
class CanSignal:
    """A DBC signal of a CAN message, optionally on one bus channel only."""

    message: str
    signal: str
    channel: str | None = None


@dataclass(frozen=True)
class CanMap:
    """``[signals.can]``: the DBC file (absolute path, resolved against the configuration's folder)
    and canonical signal → DBC signal."""

    dbc: str
    signals: Mapping[str, CanSignal]


SCALING_KEYS = ("unit", "scale", "offset")


def entry_scaling(k: str, v: Mapping[str, Any], where: str, path: str) -> Scaling | None:
    """The unit/scale/offset of a map entry (None when it gives none), checked against the
    canonical signal's SI unit."""
    from bgfdi_cli.config import _finite

    if not any(x in v for x in SCALING_KEYS):
        return None
    unit = v.get("unit")
    if unit is not None and (not isinstance(unit, str) or not unit.strip()):
        raise ConfigError(f"{where}.unit must be a unit name such as \"deg\" or \"mA\"", path)
    num = {}
    for x in ("scale", "offset"):
        val = v.get(x, 1.0 if x == "scale" else 0.0)
        if isinstance(val, bool) or not isinstance(val, int | float) or not _finite(val):
            raise ConfigError(f"{where}.{x} must be a finite number, got {val!r}", path)
        num[x] = float(val)
    if num["scale"] == 0:
        raise ConfigError(f"{where}.scale must not be 0", path)
    if unit is not None:
        from bgfdi_cli.units import check_unit

        try:
            check_unit(unit, k)
        except ValueError as exc:
            raise ConfigError(f"{where}: {exc}", path) from None
    return Scaling(unit=unit, scale=num["scale"], offset=num["offset"])


def _time_spec(v: Mapping[str, Any], where: str, path: str) -> TimeSpec:
    unit = v.get("unit", "s")
    if unit not in ("s", "ms", "us", "µs", "ns"):
        raise ConfigError(f"{where}.unit must be \"s\", \"ms\", \"us\" or \"ns\", got {unit!r}", path)
    epoch = v.get("epoch")
    if epoch is not None and not isinstance(epoch, bool):
        raise ConfigError(f"{where}.epoch must be true or false", path)
    return TimeSpec(unit="us" if unit == "µs" else unit, epoch=epoch)


def _entry(sec_name: str, k: str, v: Any, name_key: str, extra: tuple[str, ...], path: str,
           scaling: dict[str, Scaling]) -> Mapping[str, Any]:
    """A map entry as a table: a string is ``{ <name_key> = v }``; unknown keys are errors."""
    where = f"signals.{sec_name}.{k}"
    if isinstance(v, str):
        v = {name_key: v}
    if not isinstance(v, Mapping):
        raise ConfigError(f"{where} must be a name or a table {{ {name_key} = ... }}", path)
    allowed = {name_key, *extra, *(() if k == "time" else SCALING_KEYS)}
    unknown = sorted(set(v) - allowed)
    if unknown:
        raise ConfigError(f"unknown key {where}.{unknown[0]}", path)
    sc = None if k == "time" else entry_scaling(k, v, where, path)
    if sc is not None:
        scaling[k] = sc
    return v


def parse_csv_map(csv_sec: Mapping[str, Any], path: str) -> tuple[dict[str, str], dict[str, Scaling],
                                                                   TimeSpec | None]:
    """``[signals.csv]``: canonical name → column, the entries' scaling, the time entry's spec."""
    from bgfdi_cli.config import CANONICAL_SIGNALS

    scaling: dict[str, Scaling] = {}
    spec = None
    csv: dict[str, str] = {}
    for k, v in csv_sec.items():
        if k != "time" and k not in CANONICAL_SIGNALS:
            raise ConfigError(f"unknown canonical signal signals.csv.{k}", path)
        if isinstance(v, Mapping):
            v = _entry("csv", k, v, "column", ("unit", "epoch") if k == "time" else (), path, scaling)
            if k == "time":
                spec = _time_spec(v, "signals.csv.time", path)
            v = v.get("column", "time" if k == "time" else k)
        if not isinstance(v, str) or not v:
            raise ConfigError(f"signals.csv.{k} must be a column name", path)
        csv[k] = v
    csv.setdefault("time", "time")
    return csv, scaling, spec


def parse_mdf_map(mdf_sec: Any, path: str) -> tuple[dict[str, MdfChannel], dict[str, Scaling], TimeSpec | None]:
    """``[signals.mdf]`` (optional): canonical name → channel, the entries' scaling, ``time``'s epoch."""
    from bgfdi_cli.config import CANONICAL_SIGNALS

    if not isinstance(mdf_sec, Mapping):
        raise ConfigError("[signals.mdf] must be a table", path)
    scaling: dict[str, Scaling] = {}
    spec = None
    mdf: dict[str, MdfChannel] = {}
    for k, v in mdf_sec.items():
        if k == "time":
            if not isinstance(v, Mapping) or set(v) - {"epoch"}:
                raise ConfigError("signals.mdf.time must be { epoch = true | false } (MDF channels "
                                  "carry their own master time)", path)
            spec = _time_spec(v, "signals.mdf.time", path)
            continue
        if k not in CANONICAL_SIGNALS:
            raise ConfigError(f"unknown canonical signal signals.mdf.{k}", path)
        v = _entry("mdf", k, v, "channel", ("group",), path, scaling)
        ch, grp = v.get("channel"), v.get("group")
        if not isinstance(ch, str) or not ch:
            raise ConfigError(f"signals.mdf.{k}.channel must be a channel name", path)
        if grp is not None and (isinstance(grp, bool) or not isinstance(grp, int) or grp < 0):
            raise ConfigError(f"signals.mdf.{k}.group must be a channel group index ≥ 0", path)
        mdf[k] = MdfChannel(ch, grp)
    return mdf, scaling, spec


def parse_can_map(sec: Any, path: str) -> tuple[CanMap | None, dict[str, Scaling]]:
    """``[signals.can]`` (optional): the DBC and its signals, the entries' scaling."""
    scaling: dict[str, Scaling] = {}
    return _can_map(sec, path, scaling), scaling


def _can_map(sec: Any, path: str, scaling: dict[str, Scaling]) -> CanMap | None:
    from bgfdi_cli.config import CANONICAL_SIGNALS

    if sec is None:
        return None
    if not isinstance(sec, Mapping):
        raise ConfigError("[signals.can] must be a table", path)
    dbc = sec.get("dbc")
    if not isinstance(dbc, str) or not dbc:
        raise ConfigError("signals.can.dbc must name the DBC file (relative to the configuration)", path)
    base = Path(path).parent if path and not path.startswith("<") else Path.cwd()
    signals: dict[str, CanSignal] = {}
    for k, v in sec.items():
        if k == "dbc":
            continue
        if k not in CANONICAL_SIGNALS:
            raise ConfigError(f"unknown canonical signal signals.can.{k}", path)
        if not isinstance(v, Mapping):
            raise ConfigError(f"signals.can.{k} must be {{ message = ..., signal = ... }}", path)
        v = _entry("can", k, v, "message", ("signal", "channel"), path, scaling)
        msg, sig, chan = v.get("message"), v.get("signal"), v.get("channel")
        if not all(isinstance(x, str) and x for x in (msg, sig)):
            raise ConfigError(f"signals.can.{k}: message and signal must be non-empty strings", path)
        if chan is not None and (isinstance(chan, bool) or not isinstance(chan, str | int)):
            raise ConfigError(f"signals.can.{k}.channel must be a bus channel (a number or a name)", path)
        signals[k] = CanSignal(msg, sig, None if chan is None else str(chan))
    return CanMap(dbc=str((base / dbc).resolve()), signals=signals)

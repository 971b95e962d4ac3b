"""The field conditions of a scenario: road segments and the vehicle-speed source.

Road segments (``[[road]]``, docs/design.md §6.4) set the tire–road surface and the grade over a
stretch of the drive, given in time or in travelled distance::

    [[road]]
    from_s = 20.0          # s from the log's start (or from_m / to_m: m of travelled distance)
    to_s = 35.0            # optional: to the end of the drive
    surface = "wet"        # a named Burckhardt set (model.tire.SURFACES) ...
    # c1 = 0.857           # ... or the three coefficients given
    # c2 = 33.822
    # c3 = 0.347
    grade = 0.05           # optional: rise/run [1], positive uphill ahead of the vehicle (the way it faces)

Outside every segment the vehicle configuration's tire (``[tire]``) holds, on level ground; where
segments overlap, the later one wins. An unknown surface name is an error listing the known ones.

The speed source (``[speed_source]``) is the sensor of the vehicle topic (speed and yaw rate)::

    [speed_source]
    latency_s = 0.02       # s ≥ 0: the logged value at t is the true one at t − latency
    rate_hz = 25.0         # Hz > 0: its own sample rate (default: the configuration's speed_rate)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bgfdi_cli.errors import ScenarioError
from bgfdi_cli.model.tire import SURFACES, surface

_ROAD_KEYS = frozenset({"from_s", "to_s", "from_m", "to_m", "surface", "c1", "c2", "c3", "grade"})
_SOURCE_KEYS = frozenset({"latency_s", "rate_hz"})

#: column layout of :func:`road_table` rows
ROAD_COLUMNS: tuple[str, ...] = ("by_distance", "start", "end", "c1", "c2", "c3", "grade")


@dataclass(frozen=True)
class RoadSegment:
    """One stretch of road: its extent (time [s] or travelled distance [m]), surface and grade.

    by_distance : extent in metres of travelled distance (True) or seconds from the start (False);
    start, end : the extent, ``end`` None to the end of the drive (active on start ≤ x < end);
    surface : the surface's name, or None when ``c1..c3`` were given; c1, c2, c3 : Burckhardt set;
    grade : rise/run [1], positive uphill ahead of the vehicle (the way it faces).
    """

    by_distance: bool
    start: float
    end: float | None
    surface: str | None
    c1: float
    c2: float
    c3: float
    grade: float = 0.0

    def describe(self) -> dict[str, Any]:
        """The segment as in the scenario file (JSON/TOML-able)."""
        unit = "m" if self.by_distance else "s"
        d: dict[str, Any] = {f"from_{unit}": self.start}
        if self.end is not None:
            d[f"to_{unit}"] = self.end
        if self.surface is not None:
            d["surface"] = self.surface
        else:
            d.update(c1=self.c1, c2=self.c2, c3=self.c3)
        if self.grade:
            d["grade"] = self.grade
        return d


@dataclass(frozen=True)
class SpeedSource:
    """The vehicle-speed sensor: latency [s] and its own sample rate [Hz] (None: the config's)."""

    latency_s: float = 0.0
    rate_hz: float | None = None

    def describe(self) -> dict[str, Any]:
        d: dict[str, Any] = {"latency_s": self.latency_s}
        if self.rate_hz is not None:
            d["rate_hz"] = self.rate_hz
        return d


def _num(sec: Mapping[str, Any], key: str, where: str, path: str) -> float | None:
    if key not in sec:
        return None
    v = sec[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ScenarioError(f"{where}.{key}: must be a finite number, got {v!r}", path)
    return float(v)


def parse_road(sec: Any, where: str, path: str) -> RoadSegment:
    """Validate one ``[[road]]`` table (``where`` names it: ``road[2]``)."""
    if not isinstance(sec, Mapping):
        raise ScenarioError(f"{where}: must be a table", path)
    unknown = sorted(set(sec) - _ROAD_KEYS)
    if unknown:
        raise ScenarioError(f"{where}.{unknown[0]}: unknown key (expected from_s/to_s or from_m/to_m, "
                            "surface or c1, c2, c3, grade)", path)
    has_s = bool({"from_s", "to_s"} & set(sec))
    has_m = bool({"from_m", "to_m"} & set(sec))
    if has_s == has_m:
        raise ScenarioError(f"{where}: give the extent in time (from_s, to_s) or in distance (from_m, to_m), "
                            "one of the two", path)
    unit = "m" if has_m else "s"
    start = _num(sec, f"from_{unit}", where, path)
    if start is None:
        raise ScenarioError(f"{where}.from_{unit}: missing", path)
    end = _num(sec, f"to_{unit}", where, path)
    if start < 0:
        raise ScenarioError(f"{where}.from_{unit}: must be ≥ 0, got {start!r}", path)
    if end is not None and end <= start:
        raise ScenarioError(f"{where}.to_{unit}: must be > from_{unit} ({start:g}), got {end!r}", path)
    coeffs = [_num(sec, k, where, path) for k in ("c1", "c2", "c3")]
    name = sec.get("surface")
    if name is not None:
        if any(c is not None for c in coeffs):
            raise ScenarioError(f"{where}: give surface or c1, c2, c3, not both", path)
        if not isinstance(name, str):
            raise ScenarioError(f"{where}.surface: must be a string, got {name!r}", path)
        try:
            c1, c2, c3 = surface(name)
        except ValueError as exc:
            raise ScenarioError(f"{where}.surface: {exc}", path) from None
    else:
        if any(c is None for c in coeffs):
            raise ScenarioError(f"{where}: give surface (one of {', '.join(SURFACES)}) or all of c1, c2, c3",
                                path)
        c1, c2, c3 = (float(c) for c in coeffs)  # type: ignore[arg-type]
        if not (c1 > 0 and c2 > 0 and c3 >= 0):
            raise ScenarioError(f"{where}: c1, c2 must be > 0 and c3 ≥ 0, got {c1!r}, {c2!r}, {c3!r}", path)
    grade = _num(sec, "grade", where, path) or 0.0
    if abs(grade) > 0.5:
        raise ScenarioError(f"{where}.grade: rise/run must be within ±0.5, got {grade!r}", path)
    return RoadSegment(by_distance=has_m, start=start, end=end, surface=name, c1=c1, c2=c2, c3=c3,
                       grade=grade)


def parse_speed_source(sec: Any, path: str) -> SpeedSource:
    """Validate the ``[speed_source]`` table."""
    where = "speed_source"
    if not isinstance(sec, Mapping):
        raise ScenarioError(f"{where}: must be a table", path)
    unknown = sorted(set(sec) - _SOURCE_KEYS)
    if unknown:
        raise ScenarioError(f"{where}.{unknown[0]}: unknown key (expected latency_s, rate_hz)", path)
    lat = _num(sec, "latency_s", where, path) or 0.0
    if not 0.0 <= lat <= 1.0:
        raise ScenarioError(f"{where}.latency_s: must be in [0, 1] s, got {lat!r}", path)
    rate = _num(sec, "rate_hz", where, path)
    if rate is not None and rate <= 0:
        raise ScenarioError(f"{where}.rate_hz: must be > 0, got {rate!r}", path)
    return SpeedSource(latency_s=lat, rate_hz=rate)


def road_table(road: tuple[RoadSegment, ...]) -> np.ndarray:
    """The segments as the simulator's kernel takes them: shape (m, 7), :data:`ROAD_COLUMNS`
    (an open end is +inf)."""
    out = np.empty((len(road), len(ROAD_COLUMNS)))
    for k, s in enumerate(road):
        out[k] = (1.0 if s.by_distance else 0.0, s.start, math.inf if s.end is None else s.end,
                  s.c1, s.c2, s.c3, s.grade)
    return out

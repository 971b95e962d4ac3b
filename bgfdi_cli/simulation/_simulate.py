"""``simulate``: a drive (lift or road) of the plant with optional faults, and its ground truth."""

from __future__ import annotations

from typing import Any

import numpy as np

from bgfdi_cli import WHEELS, __version__
from bgfdi_cli.errors import ConfigError, ScenarioError
from bgfdi_cli.model import CHAIN_KEYS
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.simulation._checks import check_physical
from bgfdi_cli.simulation._drives import DRIVES, lift_excitation, speed_reference, yaw_reference
from bgfdi_cli.simulation._plant import SimResult, replay, rest_state, run_closed_loop

CONTROLLERS: tuple[str, ...] = ("common", "per-wheel")

#: lowest sample rate [Hz]: the lift excitation reaches 40 Hz and the shaft mode is at ~21 Hz
MIN_RATE = 100.0


def time_base(duration: float, rate: float) -> np.ndarray:
    """Sample times 0, 1/rate, …, duration [s], shape (round(duration·rate) + 1,)."""
    if not (np.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration must be > 0 s, got {duration!r}")
    if not (np.isfinite(rate) and rate >= MIN_RATE):
        raise ConfigError(f"rate must be ≥ {MIN_RATE:g} Hz (the lift excitation reaches 40 Hz, the "
                          f"shaft mode is at ~21 Hz), got {rate!r}")
    n = int(round(duration * rate)) + 1
    return np.arange(n, dtype=float) / rate


def simulate(params: ParameterSet, drive: str, *, duration: float, rate: float, seed: int = 0,
             scenario: Any = None, profile: str = "cruise", controller: str = "common",
             cfg: Any = None) -> SimResult:
    """Simulate a drive of the traction system; true (noise-free) trajectories.

    Parameters
    ----------
    params : ParameterSet — per-wheel chain parameters, radii and the vehicle
    drive : ``"lift"`` (wheels free, per-wheel calibration excitation, see :mod:`._drives`) or
        ``"road"`` (PI speed controller following ``profile``)
    duration : float — [s];  rate : float — output and control sample rate [Hz]
    seed : int — seeds the lift excitation (the sensors are seeded in :func:`measure`)
    scenario : bgfdi_cli.scenario.Scenario or None — its parameter and ``Fx`` faults change the
        plant over time (sensor faults are applied by :func:`measure`); its ``[[road]]`` segments
        set the surface and grade of a road drive (its speed source acts in :func:`measure`)
    profile : str — a named speed profile or a ``time,speed[,yaw_rate]`` CSV file (road); a
        profile with a yaw rate steers the vehicle
    controller : ``"common"`` (one voltage for all four motors) or ``"per-wheel"`` (road)
    cfg : unused, accepted for symmetry with :func:`measure` callers
    """
    if drive not in DRIVES:
        raise ConfigError(f"unknown drive {drive!r} (one of {', '.join(DRIVES)})")
    if controller not in CONTROLLERS:
        raise ConfigError(f"unknown controller {controller!r} (one of {', '.join(CONTROLLERS)})")
    t = time_base(duration, rate)
    traj = None
    if scenario is not None and scenario.parameter_faults:
        from bgfdi_cli.scenario import plant_trajectories

        traj = plant_trajectories(scenario, t)
        check_physical(params, traj, t, scenario)
    x0 = rest_state(params)
    if drive == "lift":
        if scenario is not None and scenario.has_field:
            raise ScenarioError("road segments and a speed source need a road drive (the lift has "
                                "no road and logs no speed)", scenario.path or "<scenario>")
        u = lift_excitation(t, seed, supply_voltage=params.vehicle.supply_voltage)
        return replay(params, t, u, x0, lift=True, trajectories=traj)
    v_ref = speed_reference(profile, t, max_speed=params.vehicle.max_speed)
    road = None
    if scenario is not None and scenario.road:
        from bgfdi_cli.scenario import road_table

        road = road_table(scenario.road)
    return run_closed_loop(params, t, v_ref, x0, per_wheel=controller == "per-wheel",
                           trajectories=traj, road=road, yaw_ref=yaw_reference(profile, t))


def true_parameters(params: ParameterSet) -> dict[str, dict[str, float]]:
    """The plant's healthy per-wheel parameters (Θ and ρ), JSON-able."""
    rho = params.rho()
    return {w: {**{k: float(params.nominal(k)[j]) for k in CHAIN_KEYS}, "rho": float(rho[j])}
            for j, w in enumerate(WHEELS)}


def truth_document(params: ParameterSet, scenario: Any, t: np.ndarray, *, drive: str, seed: int,
                   rate: float, duration: float, profile: str | None, controller: str | None,
                   config_name: str, sim: SimResult | None = None) -> dict[str, Any]:
    """Ground truth of a simulated log: the scenario's faults and onsets (``faults``, from
    :func:`bgfdi_cli.scenario.ground_truth`), the healthy true parameters and how the run was made.

    With field conditions: ``road`` lists each segment as in the scenario with the time intervals
    it was in force (``active``, from ``sim.road_segment``), and in ``simulation`` the
    speed sensor's latency and rate (``speed_latency_s``, ``speed_rate_hz``)."""
    from bgfdi_cli.scenario import Scenario, ground_truth

    sc = scenario if scenario is not None else Scenario(name="normal", faults=())
    doc = ground_truth(sc, t)
    doc["source"] = "simulated"
    doc["simulation"] = {
        "tool": f"bgfdi {__version__}",
        "drive": drive,
        "profile": profile if drive == "road" else None,
        "controller": controller if drive == "road" else None,
        "seed": int(seed),
        "rate_hz": float(rate),
        "duration_s": float(duration),
        "config": config_name,
    }
    if sc.speed_source is not None:  # flat: the block holds scalars
        doc["simulation"]["speed_latency_s"] = sc.speed_source.latency_s
        if sc.speed_source.rate_hz is not None:
            doc["simulation"]["speed_rate_hz"] = sc.speed_source.rate_hz
    if sc.road:
        doc["road"] = road_truth(sc, t, sim)
    doc["true_parameters"] = true_parameters(params)
    doc["onsets_s"] = {f["name"]: f["onset_s"] for f in doc["faults"]}
    return doc


def road_truth(scenario: Any, t: np.ndarray, sim: SimResult | None) -> list[dict[str, Any]]:
    """Each road segment of ``scenario`` as in the scenario with its Burckhardt set ``c``, and the
    time intervals [on, off] it was in force in ``sim`` (``active``; absent when ``sim`` is None)."""
    seg = None if sim is None else sim.road_segment
    out = []
    for q, r in enumerate(scenario.road):
        entry: dict[str, Any] = {**r.describe(), "c": [r.c1, r.c2, r.c3]}
        if seg is not None:
            on = np.asarray(seg) == q
            edges = np.flatnonzero(np.diff(np.concatenate(([0], on.astype(np.int8), [0]))))
            entry["active"] = [[float(t[a]), float(t[b]) if b < t.shape[0] else None]
                               for a, b in zip(edges[::2], edges[1::2], strict=True)]
        out.append(entry)
    return out

"""Co-simulation with real data (docs/design.md §6): a fault's effect on the plant, added to the log.

    y_faulty(t) = y_logged(t) + (y_sim,faulty(t) − y_sim,healthy(t))

The model is replayed twice with the log's measured voltages from the log's initial state
(:func:`bgfdi_cli.simulation.replay`); the difference is added to every plant output the log
carries: current, motor and wheel angles (per wheel), speed, yaw rate and pose. Encoder angles
change by whole counts so they stay on the encoder's grid. Sensor faults are then applied to the
(possibly changed) measured streams directly.

On a road log the healthy replay follows the logged drive: the body force and yaw moment the
model lacks (grade, rolling and aerodynamic load other than the model's, wind, the steering's
lateral forces) are estimated sample by sample as those that bring the model's vehicle to the
logged speed and yaw rate (read ``params.speed_latency`` later, the source's latency); the faulty
replay is driven by the same voltages *and the same* body force and moment, so the difference is
the fault's effect around the drive that actually happened. The scenario's ``[[road]]`` segments
(surface, grade) act in both replays. On the lift both replays are open loop, as before.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.errors import ScenarioError
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.scenario import (
    ENCODER_SIGNALS,
    SENSOR_TARGETS,
    PlantTrajectories,
    Scenario,
    apply_sensor_faults_column,
    plant_trajectories,
)

#: Per-wheel plant outputs whose replay difference is added to the log.
WHEEL_OUTPUTS: tuple[str, ...] = ("current", "motor_angle", "wheel_angle")
#: Vehicle-level plant outputs whose replay difference is added to the log.
VEHICLE_OUTPUTS: tuple[str, ...] = ("speed", "yaw_rate", "x", "y", "heading")


@dataclass(frozen=True)
class PlantEffect:
    """The fault's effect on the plant's outputs on the log's time base.

    Attributes
    ----------
    time : ndarray, shape (n,) — the log's time [s]
    deltas : mapping canonical signal name → ndarray (n,)
        ``y_sim,faulty − y_sim,healthy`` for ``current_<w>``, ``motor_angle_<w>``,
        ``wheel_angle_<w>`` and ``speed``, ``yaw_rate``, ``x``, ``y``, ``heading`` (road logs);
        exactly 0 before the first plant fault acts. Empty when the scenario has no active plant fault.
    healthy, faulty : SimResult or None — the two replays (None when not run)
    lift : bool — replayed on the lift (no vehicle signals)
    """

    time: np.ndarray
    deltas: Mapping[str, np.ndarray]
    healthy: Any
    faulty: Any
    lift: bool

    @property
    def any(self) -> bool:
        """True when some output changes."""
        return any(bool(np.any(d)) for d in self.deltas.values())


def drive_targets(log: Any, params: ParameterSet) -> np.ndarray | None:
    """The logged vehicle speed [m/s] and yaw rate [rad/s] a road replay follows, shape (n, 2).

    Both are read ``params.speed_latency`` later (a late source, as diagnose reads them); missing
    samples are interpolated linearly between the finite ones (the ends held). A column is NaN
    when the log has no finite sample of it (not followed); None without a logged speed.
    """
    from bgfdi_cli.residuals import compensate_latency

    if "speed" not in log.vehicle:
        return None
    t = np.asarray(log.time, dtype=float)
    veh = compensate_latency(log, params.speed_latency).vehicle
    out = np.full((t.shape[0], 2), np.nan)
    for j, name in enumerate(("speed", "yaw_rate")):
        if name in veh:
            y = np.asarray(veh[name], dtype=float)
            ok = np.isfinite(y)
            if ok.any():
                out[:, j] = np.interp(t, t[ok], y[ok])
    return out if np.isfinite(out[:, 0]).any() else None


def plant_effect(log: Any, params: ParameterSet, scenario: Scenario, *, lift: bool | None = None,
                 always_replay: bool = False, healthy: Any = None) -> PlantEffect:
    """Replay ``log``'s voltages healthy and faulty; the difference of the outputs.

    Parameters
    ----------
    log : Log — the measured log (its ``voltage`` (n, 4) [V] drives the replay)
    params : ParameterSet — the model (identified parameters, or the reference vehicle)
    scenario : Scenario — its parameter and ``Fx`` faults, and its ``[[road]]`` segments (both
        replays; distances from the log's first sample)
    lift : bool, optional — replay on the lift (default: the log has no ``speed``)
    always_replay : bool — run the healthy replay even without a plant fault (trajectory plots)
    healthy : SimResult, optional — the healthy replay of this log with these parameters and
        road segments, when already computed (several scenarios on one log); not checked

    On a road log the healthy replay follows the logged speed and yaw rate
    (:func:`drive_targets`) and the faulty one takes its body force and yaw moment (module
    docstring); ``healthy.body_force`` holds them.
    """
    from bgfdi_cli.scenario import road_table
    from bgfdi_cli.simulation import check_finite, check_physical, initial_state_from_log, replay

    t = np.asarray(log.time, dtype=float)
    if lift is None:
        lift = "speed" not in log.vehicle
    traj = plant_trajectories(scenario, t)
    if not traj.any and not always_replay:
        return PlantEffect(time=t, deltas={}, healthy=None, faulty=None, lift=bool(lift))
    check_physical(params, traj, t, scenario)
    x0 = initial_state_from_log(log, params, lift=lift)
    road = road_table(scenario.road) if scenario.road and not lift else None
    if healthy is None:
        track = None if lift else drive_targets(log, params)
        healthy = replay(params, t, log.voltage, x0, lift=lift, road=road, track=track)
        check_finite(healthy, None, what="the healthy replay of the log", path=str(log.provenance.path))
    if not traj.any:
        return PlantEffect(time=t, deltas={}, healthy=healthy, faulty=healthy, lift=bool(lift))
    faulty = _faulty_replay(params, t, np.asarray(log.voltage, dtype=float), x0, lift, traj, healthy, road)
    check_finite(faulty, scenario, what="the faulty replay")
    deltas: dict[str, np.ndarray] = {}
    for stem in WHEEL_OUTPUTS:
        d = getattr(faulty, stem) - getattr(healthy, stem)
        for j, w in enumerate(WHEELS):
            deltas[f"{stem}_{w}"] = np.ascontiguousarray(d[:, j])
    if not lift:
        for name in VEHICLE_OUTPUTS:
            deltas[name] = getattr(faulty, name) - getattr(healthy, name)
    return PlantEffect(time=t, deltas=deltas, healthy=healthy, faulty=faulty, lift=bool(lift))


_SIM_SERIES = ("voltage", "current", "motor_angle", "wheel_angle", "motor_speed", "wheel_speed", "Fx",
               "speed", "yaw_rate", "x", "y", "heading")


def _faulty_replay(params: ParameterSet, t: np.ndarray, voltage: np.ndarray, x0: np.ndarray, lift: bool,
                   traj: PlantTrajectories, healthy: Any, road: np.ndarray | None) -> Any:
    """The faulty replay, integrated only from the first sample where a fault acts.

    It takes the healthy replay's body force and yaw moment (``healthy.body_force``, the road
    load estimated while following the log) as a given input. Before the first faulty sample the
    faulty plant is the healthy one, so its run restarts from the healthy state there (with its
    inputs given, replay is deterministic and memoryless: the stitched result equals a full faulty
    replay bit for bit) and the healthy samples before it are reused. Road segments by distance
    would restart their odometer there: with them the faulty replay runs from the start.
    """
    from bgfdi_cli.simulation import replay

    body = healthy.body_force
    active = np.any(traj.chain != 0, axis=(1, 2)) | np.any(traj.rho != 0, axis=1) | np.any(traj.Fx_ext != 0, axis=1)
    k0 = int(np.argmax(active))
    if k0 == 0 or (road is not None and bool(np.any(road[:, 0] > 0.5))):
        return replay(params, t, voltage, x0, lift=lift, trajectories=traj, road=road, body=body)
    part_traj = PlantTrajectories(chain=traj.chain[k0:], rho=traj.rho[k0:], Fx_ext=traj.Fx_ext[k0:])
    part = replay(params, t[k0:], voltage[k0:], healthy.state(k0), lift=lift, trajectories=part_traj,
                  body=None if body is None else body[k0:])
    changes: dict[str, Any] = {name: np.concatenate([getattr(healthy, name)[:k0], getattr(part, name)])
                               for name in _SIM_SERIES}
    for name in ("body_force", "road_segment"):
        if getattr(part, name) is not None:
            changes[name] = np.concatenate([getattr(healthy, name)[:k0], getattr(part, name)])
    for name in ("rho", "theta"):
        h, p = getattr(healthy, name), getattr(part, name)
        head = np.broadcast_to(h[:1], (k0, *h.shape[1:])) if h.shape[0] != t.shape[0] else h[:k0]
        tail = np.broadcast_to(p[:1], (t.shape[0] - k0, *p.shape[1:])) if p.shape[0] != t.shape[0] - k0 else p
        changes[name] = np.concatenate([head, tail])
    return replace(part, time=t, substeps=healthy.substeps + part.substeps, **changes)


def split_name(name: str) -> tuple[str, str | None]:
    """Canonical signal name → (stem, wheel): ``current_rl`` → (``current``, ``rl``), ``speed`` → (``speed``, None)."""
    stem, _, w = name.rpartition("_")
    if stem and w in WHEELS:
        return stem, w
    return name, None


def inject_stream(name: str, t: np.ndarray, y: np.ndarray, effect: PlantEffect, scenario: Scenario, *,
                  seed: int, encoder_counts: Mapping[str, int]) -> np.ndarray:
    """The faulty version of one measured stream.

    Parameters
    ----------
    name : str — canonical signal name (``current_rl``, ``speed``, ``x``...)
    t : ndarray, shape (m,) — the stream's own sample times [s from the log's start]
    y : ndarray, shape (m,) — its logged values
    effect : PlantEffect — interpolated onto ``t`` when the stream has its own time base

    Returns ``y`` itself (unchanged) when nothing touches it; otherwise a new array in which
    samples the faults do not reach keep their exact values.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    stem, wheel = split_name(name)
    d = effect.deltas.get(name)
    if d is not None and np.any(d):
        if t.shape == effect.time.shape and np.array_equal(t, effect.time):
            dd = d
        else:
            dd = np.interp(t, effect.time, d)
            dd[(t < effect.time[0]) | (t > effect.time[-1])] = 0.0
        if stem in ENCODER_SIGNALS and encoder_counts.get(stem):
            q = 2.0 * math.pi / encoder_counts[stem]
            dd = np.round(dd / q) * q  # whole counts: the reading stays on the encoder's grid
        ch = dd != 0
        if ch.any():
            y = y.copy()
            y[ch] = y[ch] + dd[ch]  # y_logged + (y_sim,faulty − y_sim,healthy), docs/design.md §6
    if stem in SENSOR_TARGETS:
        y = apply_sensor_faults_column(scenario, stem, wheel, t, y, seed=seed, encoder_counts=encoder_counts)
    return y


def inject_log(log: Any, params: ParameterSet, scenario: Scenario, *, seed: int = 0,
               encoder_counts: Mapping[str, int] | None = None,
               effect: PlantEffect | None = None) -> tuple[Any, PlantEffect]:
    """Inject ``scenario`` into a loaded :class:`~bgfdi_cli.logs.Log`: (faulty Log, plant effect).

    Every signal is on the log's one time base. ``encoder_counts`` defaults to the reference
    vehicle's encoders (``[sensors]`` of the reference configuration). Dropout samples are NaN in
    the returned log (``valid`` is not updated): write it and read it back to have them masked as
    the loader does.
    """
    if encoder_counts is None:
        from bgfdi_cli.config import load_config

        sensors = load_config().sensors
        encoder_counts = {"motor_angle": sensors.motor_counts_per_rev, "wheel_angle": sensors.wheel_counts_per_rev}
    counts = dict(encoder_counts)
    if effect is None:
        effect = plant_effect(log, params, scenario)
    for k, f in enumerate(scenario.faults, start=1):
        if f.is_sensor and f.wheel is None and f.target not in log.vehicle:
            raise ScenarioError(f"fault[{k}].target: the log has no {f.target!r} signal",
                                scenario.path or "<scenario>")
    t = np.asarray(log.time, dtype=float)
    changes: dict[str, Any] = {}
    for stem in ("voltage", "current", "motor_angle", "wheel_angle"):
        arr = np.asarray(getattr(log, stem), dtype=float)
        cols = [inject_stream(f"{stem}_{w}", t, arr[:, j], effect, scenario, seed=seed,
                              encoder_counts=counts) for j, w in enumerate(WHEELS)]
        changes[stem] = np.column_stack(cols)
    vehicle = {name: inject_stream(name, t, np.asarray(v, dtype=float), effect, scenario, seed=seed,
                                   encoder_counts=counts)
               for name, v in log.vehicle.items()}
    return replace(log, vehicle=vehicle, **changes), effect

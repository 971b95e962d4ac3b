"""Sensors: the simulated plant's true trajectories → a measured :class:`~bgfdi_cli.logs.Log`.

* encoder angles quantized to counts: ``floor(θ·counts/2π)·2π/counts``;
* current and voltage with Gaussian noise σ from the configuration (the logged voltage is the
  applied voltage plus noise);
* vehicle speed and yaw rate sampled at ``sensors.speed_rate`` (50 Hz) on traction samples, with
  Gaussian noise, linearly interpolated back onto the traction time base (decimating the log to
  the vehicle rate returns the noisy 50 Hz samples); a scenario's ``[speed_source]`` gives that
  source its own rate and a latency (the sample at t holds the true value at t − latency, the true
  trajectory held at its first value before the start); ``x``, ``y``, ``heading`` are the true pose;
* lift runs log no vehicle signals (the vehicle is still).

All noise comes from ``Generator(PCG64(SeedSequence([seed, 202])))``, drawn in a fixed order, so a
seed fixes the log bit for bit.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from bgfdi_cli.config import SensorSpec
from bgfdi_cli.logs import Log, Provenance
from bgfdi_cli.simulation._plant import SimResult


def quantize_angle(theta: np.ndarray, counts_per_rev: int) -> np.ndarray:
    """Encoder reading of angle ``theta`` [rad]: floor(θ·counts/2π)·2π/counts [rad]."""
    q = 2.0 * np.pi / counts_per_rev
    return np.floor(np.asarray(theta) / q) * q


def vehicle_sample_index(n: int, rate: float, vehicle_rate: float) -> np.ndarray:
    """Indices of the traction samples at which the vehicle topic is sampled (every 1/vehicle_rate s)."""
    if n == 0:
        return np.zeros(0, dtype=int)
    step = rate / vehicle_rate
    idx = np.unique(np.round(np.arange(0.0, n - 0.5, step)).astype(int))
    return idx[idx < n]


def measure_signals(sim: SimResult, sensors: SensorSpec, seed: int,
                    lift: bool | None = None, *, latency: float = 0.0,
                    speed_rate: float | None = None) -> dict[str, np.ndarray]:
    """Measured signals (noise, quantization) as a dict: ``voltage``, ``current``, ``motor_angle``,
    ``wheel_angle`` (n, 4); unless on the lift also ``speed``, ``yaw_rate``, ``x``, ``y``,
    ``heading`` (n,). ``latency`` [s] ≥ 0 and ``speed_rate`` [Hz] (default ``sensors.speed_rate``)
    describe the vehicle-speed source (speed and yaw rate)."""
    lift = sim.lift if lift is None else lift
    n = sim.n
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), 202])))
    out: dict[str, np.ndarray] = {
        "voltage": sim.voltage + sensors.voltage_sigma * rng.standard_normal((n, 4)),
        "current": sim.current + sensors.current_sigma * rng.standard_normal((n, 4)),
        "motor_angle": quantize_angle(sim.motor_angle, sensors.motor_counts_per_rev),
        "wheel_angle": quantize_angle(sim.wheel_angle, sensors.wheel_counts_per_rev),
    }
    if not lift:
        rate = 1.0 / float(np.median(np.diff(sim.time))) if n > 1 else sensors.rate
        idx = vehicle_sample_index(n, rate, sensors.speed_rate if speed_rate is None else speed_rate)
        tv = sim.time[idx]
        if latency > 0.0:  # the value at t is the true one at t − latency
            sp_true = np.interp(tv - latency, sim.time, sim.speed)
            yr_true = np.interp(tv - latency, sim.time, sim.yaw_rate)
        else:
            sp_true, yr_true = sim.speed[idx], sim.yaw_rate[idx]
        sp = sp_true + sensors.speed_sigma * rng.standard_normal(idx.size)
        yr = yr_true + sensors.yaw_rate_sigma * rng.standard_normal(idx.size)
        out["speed"] = np.interp(sim.time, tv, sp)
        out["yaw_rate"] = np.interp(sim.time, tv, yr)
        out["x"] = sim.x.copy()
        out["y"] = sim.y.copy()
        out["heading"] = sim.heading.copy()
    return out


def signals_to_log(time: np.ndarray, signals: Mapping[str, np.ndarray], *,
                   metadata: Mapping[str, Any] | None = None) -> Log:
    """Wrap measured signals in a :class:`Log` (one time base, everything valid)."""
    meta = {str(k): str(v) for k, v in (metadata or {}).items()}
    vehicle = {k: np.asarray(signals[k], dtype=float)
               for k in ("speed", "yaw_rate", "x", "y", "heading") if k in signals}
    return Log(
        time=np.asarray(time, dtype=float),
        voltage=np.asarray(signals["voltage"], dtype=float),
        current=np.asarray(signals["current"], dtype=float),
        motor_angle=np.asarray(signals["motor_angle"], dtype=float),
        wheel_angle=np.asarray(signals["wheel_angle"], dtype=float),
        vehicle=vehicle,
        valid=np.ones(len(time), dtype=bool),
        masked=(),
        provenance=Provenance(path="<simulated>", sha256="", format="simulated",
                              notes=("simulated by bgfdi",), metadata=meta),
    )


def measure(sim: SimResult, sensors: SensorSpec, seed: int, lift: bool | None = None, *,
            scenario: Any = None, metadata: Mapping[str, Any] | None = None) -> Log:
    """The log a vehicle with these sensors would record of ``sim``.

    ``scenario``: a :class:`bgfdi_cli.scenario.Scenario` whose sensor faults are applied to the
    measured signals (after noise and quantization; encoder faults stay on the count grid); its
    ``speed_source`` sets the speed sensor's latency and rate.
    """
    src = None if scenario is None else scenario.speed_source
    sig = measure_signals(sim, sensors, seed, lift, latency=0.0 if src is None else src.latency_s,
                          speed_rate=None if src is None else src.rate_hz)
    if scenario is not None and scenario.sensor_faults:
        from bgfdi_cli.scenario import apply_sensor_faults

        sig = apply_sensor_faults(
            scenario, sim.time, sig, seed=int(seed),
            encoder_counts={"motor_angle": sensors.motor_counts_per_rev,
                            "wheel_angle": sensors.wheel_counts_per_rev},
        )
    return signals_to_log(sim.time, sig, metadata=metadata)


def vehicle_rate(sensors: SensorSpec, scenario: Any = None) -> float:
    """Sample rate of the vehicle topic [Hz]: the scenario's speed source's, else the config's."""
    src = None if scenario is None else scenario.speed_source
    return float(sensors.speed_rate if src is None or src.rate_hz is None else src.rate_hz)

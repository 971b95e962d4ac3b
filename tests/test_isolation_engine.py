"""The structural FSM against the residual engine itself, for every fault the FSM lists.

For each fault target, perturb that parameter or signal in the engine's inputs and see which
residuals move: a parameter through the nominal values the engine is given, a sensor through the
log, an external force ``Fx`` through the tire–road torque (the one place a force on the wheel
enters the engine). The set of residuals that move must be the fault's row of the FSM, which is
derived from the model; the perturbations are generated from the FSM's own fault list, so a new
target without a perturbation here fails instead of being skipped.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bgfdi_cli import WHEELS, model
from bgfdi_cli.config import load_config
from bgfdi_cli.isolation import build_fsm, split_fault
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.residuals import _engine, evaluate

N, RATE = 3000, 1000.0
FSM = build_fsm()


@pytest.fixture(scope="module")
def setup():
    from _support.logs import synthetic_log

    cfg = load_config()
    params = ParameterSet.from_config(cfg)
    log = synthetic_log(N, RATE, seed=3)
    base = evaluate(log, params, cfg=cfg)
    assert base.available.all()
    return cfg, params, log, base


def _moved(base, other) -> set[str]:
    """Residual names whose values differ anywhere both are finite (the engine is deterministic)."""
    moved = set()
    for k in range(3):
        for w, wheel in enumerate(WHEELS):
            a, b = base.r[:, k, w], other.r[:, k, w]
            ok = np.isfinite(a) & np.isfinite(b)
            scale = 1.0 + np.max(np.abs(a[ok]))
            if np.max(np.abs(a[ok] - b[ok])) > 1e-9 * scale:
                moved.add(f"{model.RESIDUALS[k]}_{wheel}")
    return moved


def _drift(t: np.ndarray, scale: float) -> np.ndarray:
    return scale * (t + 0.3 * np.sin(7.0 * t))  # a drift with a varying rate: moves a signal and its derivatives


#: size of the sensor drifts, in the signal's unit per second
SENSOR_DRIFT = {"voltage": 0.5, "current": 0.5, "motor_angle": 2.0, "wheel_angle": 0.2, "speed": 0.05,
                "yaw_rate": 0.05}


def _perturbed(fault: str, setup, monkeypatch):
    """The engine's result with ``fault``'s target perturbed."""
    cfg, params, log, _ = setup
    target, wheel = split_fault(fault)
    w = None if wheel is None else WHEELS.index(wheel)
    if target in model.CHAIN_KEYS:
        m = params.wheels[wheel]
        m = dataclasses.replace(m, params=m.params.replace(**{target: getattr(m.params, target) * 1.2}))
        return evaluate(log, params.with_wheel(wheel, m), cfg=cfg)
    if target == "rho":
        m = dataclasses.replace(params.wheels[wheel], rho=params.rho()[w] * 0.95)
        return evaluate(log, params.with_wheel(wheel, m), cfg=cfg)
    if target == "Fx":  # an external force on the wheel adds ρn·F to its tire–road torque
        tire_torque = _engine._tire_torque

        def with_force(ww, omega, vw, ps, *roads):
            rhoF, dev = tire_torque(ww, omega, vw, ps, *roads)
            force = 50.0 * (1.0 + np.sin(3.0 * log.time))  # [N]
            return (rhoF + ps.rho()[ww] * force if ww == w else rhoF), dev

        monkeypatch.setattr(_engine, "_tire_torque", with_force)
        return evaluate(log, params, cfg=cfg)
    if target in model.WHEEL_SENSORS:
        arr = getattr(log, target).copy()
        arr[:, w] += _drift(log.time, SENSOR_DRIFT[target])
        return evaluate(dataclasses.replace(log, **{target: arr}), params, cfg=cfg)
    if target in model.VEHICLE_SENSORS:
        vehicle = dict(log.vehicle)
        vehicle[target] = vehicle[target] + _drift(log.time, SENSOR_DRIFT[target])
        return evaluate(dataclasses.replace(log, vehicle=vehicle), params, cfg=cfg)
    raise AssertionError(f"no perturbation known for the fault target {target!r}: add one here")


@pytest.mark.parametrize("fault", FSM.faults)
def test_every_fault_moves_exactly_its_fsm_row(setup, fault, monkeypatch):
    assert _moved(setup[3], _perturbed(fault, setup, monkeypatch)) == FSM.signature(fault)


def test_every_target_of_the_model_is_perturbed():
    targets = {split_fault(f)[0] for f in FSM.faults}
    assert targets == set(model.wheel_targets()) | set(model.vehicle_targets())
    assert {"Fx", "rho", "speed", "yaw_rate"} <= targets and len(FSM.faults) == 14 * 4 + 2

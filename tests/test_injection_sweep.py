"""Acceptance sweep (issue 6): every catalogue fault, injected on every wheel of a healthy drive,
lights exactly its column of the fault signature matrix when diagnosed.

The healthy drive is 12 s of the cruise profile (0 → 4 m/s from 2 s to 8 s, then 4 m/s), simulated
with seeded sensor noise and quantized encoders; faults start at 3 s, during the acceleration, so
that inertia and stiffness faults (whose effect is Δθ·θ̈ or a change of the transmitted torque's
twist) are excited. The parameters are the reference vehicle with a road-calibrated wheel radius
(δ̄ρ = 0.2 %): with the configuration's default δ̄ρ = (ρn − ρmin)/ρn = 3.6 % the radius term of
a3 alone is ≈ 180 N·m at cruise and r3 is blind to every wheel-side fault short of a puncture.
Magnitudes are chosen to be clearly detectable, not realistic (e.g. Js × 240).

Expected columns come from :func:`bgfdi_cli.isolation.build_fsm` (derived from the ARR structure),
not from a table typed here.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bgfdi_cli import WHEELS
from bgfdi_cli.config import load_config
from bgfdi_cli.diagnosis import diagnose
from bgfdi_cli.injection import inject_log, plant_effect
from bgfdi_cli.isolation import build_fsm
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.scenario import parse_scenario
from bgfdi_cli.simulation import initial_state_from_log, replay, rest_state, run_closed_loop
from bgfdi_cli.simulation._drives import speed_reference
from bgfdi_cli.simulation._sensors import measure

CFG = load_config()
PARAMS = dataclasses.replace(ParameterSet.from_config(CFG), delta_rho=0.002)
START = 3.0

#: target → fault fields (additive SI change; sensors with their kind).
CATALOGUE = {
    "L": {"value": 0.3},          # H (× 5): r1 sees ΔL·di/dt in the transients
    "R": {"value": 0.2},          # Ω
    "ke": {"value": 0.03},        # V·s/rad (+30 %)
    "Je": {"value": 0.02},        # kg·m² (× 11): ΔJe·θ̈e while accelerating
    "fe": {"value": 4e-3},        # N·m·s/rad
    "K": {"value": -15.0},        # N·m/rad (K/4): the same torque twists the shaft 4 ×
    "Js": {"value": 60.0},        # kg·m²: ΔJs·θ̈s while accelerating
    "fs": {"value": 5.0},         # N·m·s/rad
    "rho": {"value": -0.02},      # m (puncture)
    "Fx": {"value": 600.0},       # N (obstacle)
    "voltage": {"kind": "bias", "value": 3.0},        # V
    "current": {"kind": "bias", "value": 5.0},        # A
    "motor_angle": {"kind": "drift", "rate": 20.0},   # rad/s: θ̇e offset and a growing twist
    "wheel_angle": {"kind": "drift", "rate": 2.0},    # rad/s
}
VEHICLE_CATALOGUE = {
    "speed": {"kind": "bias", "value": 0.1},          # m/s
    "yaw_rate": {"kind": "bias", "value": 0.1},       # rad/s: vw = v ∓ (track/2)·r moves ± 4.5 cm/s
}
#: other kinds and profiles of the catalogue, on one wheel.
VARIANTS = [
    {"target": "current", "wheel": "fr", "kind": "gain", "gain": 1.6},
    {"target": "voltage", "wheel": "rr", "kind": "drift", "rate": 1.0},
    {"target": "voltage", "wheel": "fl", "kind": "stuck"},
    {"target": "R", "wheel": "rl", "profile": "ramp", "rate": 0.1, "max": 0.3},
    {"target": "Fx", "wheel": "fr", "profile": "intermittent", "value": 800.0, "period": 2.0, "duty": 0.5},
    {"target": "speed", "kind": "drift", "rate": 0.05, "max": 0.2},
]


@pytest.fixture(scope="module")
def drive():
    t = np.arange(0, 12.0, 1e-3)
    sim = run_closed_loop(PARAMS, t, speed_reference("cruise", t), rest_state())
    log = measure(sim, CFG.sensors, seed=1)
    healthy = replay(PARAMS, log.time, log.voltage, initial_state_from_log(log, PARAMS), lift=False)
    return log, healthy


@pytest.fixture(scope="module")
def fsm():
    return build_fsm()


def _pattern(log, healthy, fault: dict) -> tuple[set[str], str]:
    sc = parse_scenario({"name": "sweep", "fault": [{"start": START, **fault}]})
    eff = plant_effect(log, PARAMS, sc, healthy=healthy)
    faulty, _ = inject_log(log, PARAMS, sc, effect=eff)
    d = diagnose(faulty, PARAMS, None, CFG)
    return {f"{a.residual}_{a.wheel}" for a in d.alarms}, sc.faults[0].name


def test_healthy_drive_raises_no_alarm(drive):
    log, _ = drive
    assert diagnose(log, PARAMS, None, CFG).alarms == ()


@pytest.mark.parametrize("wheel", WHEELS)
@pytest.mark.parametrize("target", list(CATALOGUE))
def test_wheel_fault_lights_exactly_its_column(drive, fsm, target, wheel):
    log, healthy = drive
    got, name = _pattern(log, healthy, {"target": target, "wheel": wheel, **CATALOGUE[target]})
    assert got == set(fsm.signature(name)), name


@pytest.mark.parametrize("target", list(VEHICLE_CATALOGUE))
def test_vehicle_sensor_fault_lights_r3_of_every_wheel(drive, fsm, target):
    log, healthy = drive
    got, name = _pattern(log, healthy, {"target": target, **VEHICLE_CATALOGUE[target]})
    assert got == set(fsm.signature(name)) == {f"r3_{w}" for w in WHEELS}


@pytest.mark.parametrize("fault", VARIANTS, ids=lambda f: f"{f['target']}-{f.get('kind', f.get('profile', 'step'))}")
def test_kinds_and_profiles_light_their_column(drive, fsm, fault):
    log, healthy = drive
    got, name = _pattern(log, healthy, fault)
    assert got == set(fsm.signature(name)), name

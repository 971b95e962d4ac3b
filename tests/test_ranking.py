"""Ranked isolation with fault estimates: the fault model's entries, hitting sets, and exact cases
on simulated drives (one fault ranked first with its size; two faults on two wheels)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bgfdi_cli import model
from bgfdi_cli.config import load_config
from bgfdi_cli.diagnosis import diagnose
from bgfdi_cli.isolation import Estimate, build_fsm, describe, minimal_diagnoses, minimal_hitting_sets, rank
from bgfdi_cli.model import faults as fault_model
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.scenario import parse_scenario
from bgfdi_cli.simulation import measure, simulate

CFG = load_config()
PARAMS = ParameterSet.from_config(CFG)


def test_every_fsm_column_has_its_entries():
    fsm = build_fsm()
    for target in (*model.wheel_targets(), *model.vehicle_targets()):
        eff = fault_model.effect(target)
        assert eff.residuals == model.affected(target)
        name = target if eff.vehicle else f"{target}_rl"
        assert {f"{r}_rl" for r in eff.residuals} <= fsm.signature(name) | {f"{r}_fl" for r in eff.residuals}
    assert fault_model.effect_equations("R") == ("r1 += ΔR·i",)
    assert fault_model.effect_equations("current") == ("r1 += −L·ḃ − R·b", "r2 += ke·b")
    assert fault_model.effect_equations("wheel_angle")[0] == "r2 += N·K·b"
    assert not fault_model.effect("rho").linear and fault_model.effect("Fx").linear
    with pytest.raises(ValueError, match="must stay > 0"):
        fault_model.corrected_parameter({"R": 0.3}, "R", -0.4)


def test_minimal_hitting_sets_fewest_first():
    sets = [frozenset({"a", "b"}), frozenset({"b", "c"}), frozenset({"d"})]
    assert minimal_hitting_sets(sets, "abcd") == (("b", "d"), ("a", "c", "d"))
    fsm = build_fsm()
    two = minimal_diagnoses(fsm, {"r1_rl", "r3_fr"}, max_size=2)
    assert ("rho_fr", "R_rl") in two and all(len(d) == 2 for d in two)  # in the FSM's order
    assert ("R_rl", "speed") in two  # a vehicle-level fault hits r3_fr too


def test_describe_in_words():
    assert describe("rho_rl", -0.019, -0.023, -0.015, 50.0) == \
        "rear-left tire: rolling radius −1.9 cm (−2.3…−1.5) from 50.0 s"
    assert describe("current_fr", 3.04, 2.5, 3.5).startswith("front-right current sensor: bias +3.0 A")


def _drive(faults: list[dict], seed: int):
    sc = parse_scenario({"name": "t", "fault": faults})
    sim = simulate(PARAMS, "road", duration=20.0, rate=200.0, seed=seed, scenario=sc)
    return measure(sim, CFG.sensors, seed=seed, scenario=sc)


def test_puncture_ranked_first_with_its_size():
    d = diagnose(_drive([{"target": "rho", "wheel": "rl", "profile": "step", "start": 12.0, "value": -0.02}], 3),
                 PARAMS, cfg=CFG)
    a = d.alarms[0]
    assert (a.wheel, a.residual) == ("rl", "r3") and a.candidates[0] == "rho_rl"
    assert a.magnitude == pytest.approx(-0.02, rel=0.1) and a.unit == "m"
    assert a.magnitude_low < a.magnitude < a.magnitude_high and a.explained > 0.9
    assert set(a.candidates) <= {f for f in d.fsm.faults if {"r3_rl"} <= d.fsm.signature(f)}  # FSM prunes


@pytest.fixture(scope="module")
def two_faults():
    return diagnose(_drive([{"target": "R", "wheel": "rl", "profile": "step", "start": 12.0, "value": 0.4},
                            {"target": "rho", "wheel": "fr", "profile": "step", "start": 12.0, "value": -0.02}], 3),
                    PARAMS, cfg=CFG)


def test_two_faults_on_two_wheels_each_named_on_its_wheel(two_faults):
    d = two_faults
    by = {(a.wheel, a.residual): a for a in d.alarms}
    assert set(by) == {("rl", "r1"), ("fr", "r3")}
    assert by["rl", "r1"].candidates[0] == "R_rl" and by["rl", "r1"].magnitude == pytest.approx(0.4, rel=0.1)
    assert by["fr", "r3"].candidates[0] == "rho_fr" and by["fr", "r3"].magnitude == pytest.approx(-0.02, rel=0.1)
    assert all(c.endswith("_rl") or "_" not in c for c in by["rl", "r1"].candidates)  # never across wheels
    assert all(c.endswith("_fr") or c in ("speed", "yaw_rate") for c in by["fr", "r3"].candidates)
    first = d.diagnoses[0]
    assert set(first.faults) == {"R_rl", "rho_fr"} and first.explained > 0.9
    assert all(len(x.faults) == 2 for x in d.diagnoses)


def test_wheel_encoder_bias_told_from_motor_encoder_on_its_onset():
    """Only r2 alarms; at a steady cruise the motor-encoder bias −N·b gives the same twist: the
    wheel encoder's step moves the slip at its onset, which ranks it first."""
    d = diagnose(_drive([{"target": "wheel_angle", "wheel": "fr", "kind": "bias", "profile": "step",
                          "start": 12.0, "value": 2e-3}], 4), PARAMS, cfg=CFG)
    a = d.alarms[0]
    assert (a.wheel, a.residual) == ("fr", "r2") and a.candidates[0] == "wheel_angle_fr"
    assert "motor_angle_fr" in a.candidates[1:3]
    assert a.magnitude == pytest.approx(2e-3, rel=0.1) and a.unit == "rad"


def test_estimates_in_the_files(two_faults, tmp_path):
    import json

    import pyarrow.parquet as pq

    from bgfdi_cli.outputs import write_outputs

    write_outputs(two_faults, tmp_path)
    lines = (tmp_path / "alarms.csv").read_text(encoding="utf-8").splitlines()
    head = lines[0].split(",")
    rows = [dict(zip(head, ln.split(","), strict=True)) for ln in lines[1:]]
    by = {r["wheel"]: r for r in rows}
    assert by["rl"]["candidates"].split(";")[0] == "R_rl" and by["rl"]["unit"] == "Ω"
    assert float(by["fr"]["magnitude_low"]) < float(by["fr"]["magnitude"]) < float(by["fr"]["magnitude_high"])
    table = pq.read_table(tmp_path / "alarms.parquet").to_pylist()
    assert [t["magnitude"] for t in table] == pytest.approx([a.magnitude for a in two_faults.alarms])
    s = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    assert set(s["diagnoses"][0]["faults"]) == {"R_rl", "rho_fr"}
    assert s["candidates"][0] in ("R_rl", "rho_fr")  # most likely first, not sorted


class _Fits:
    """A fitter whose fits are given: fault → (cost J(m̂), explained); J(0) is ``base``."""

    def __init__(self, fits: dict[str, tuple[float, float]], base: float) -> None:
        self.fits, self.base = fits, base

    def fit(self, fault: str) -> Estimate:
        cost, explained = self.fits[fault]
        return Estimate(fault, 1.0, 0.5, 1.5, explained, cost, "1", base=self.base)


def test_ties_keep_the_order_given_when_the_best_explains_most_of_the_cost():
    fits = {"a": (12.0, 0.99), "b": (10.0, 0.99), "c": (40.0, 0.9)}  # a and b: one constant offset
    assert [e.fault for e in rank(_Fits(fits, 1000.0), ["a", "b", "c"])] == ["a", "b", "c"]
    assert [e.fault for e in rank(_Fits(fits, 1000.0), ["c", "b", "a"])] == ["b", "a", "c"]


def test_a_candidate_that_explains_nothing_never_ties_with_the_one_that_explains_the_alarm():
    # most of J(0) is noise of residuals not in alarm: costs all lie within 25 % of each other
    fits = {"Js": (26899.8, 0.0), "rho": (25652.2, 0.996), "Fx": (25647.2, 1.0), "K": (24000.0, 0.0)}
    ranked = rank(_Fits(fits, 26899.9), ["Js", "rho", "Fx", "K"])
    assert [e.fault for e in ranked] == ["rho", "Fx", "K", "Js"]  # K lowers the cost by fitting noise only


def test_receive_jitter_of_the_stamps_does_not_change_the_named_fault():
    """Angles and currents sampled up to 1 ms before their stamps (a log's receive times, read
    onto its time base): the noise of the differentiated angles in residuals not in alarm must not
    let a candidate that explains nothing of r3_rl be named for a puncture."""
    log = _drive([{"target": "rho", "wheel": "rl", "profile": "step", "start": 12.0, "value": -0.02}], 3)
    rng = np.random.default_rng(7)

    def early(x: np.ndarray) -> np.ndarray:
        u = rng.uniform(0.2e-3, 1.0e-3, size=x.shape)
        return np.stack([np.interp(log.time - u[:, w], log.time, x[:, w]) for w in range(x.shape[1])], axis=1)

    jittered = dataclasses.replace(log, motor_angle=early(log.motor_angle), wheel_angle=early(log.wheel_angle),
                                   current=early(log.current))
    a = diagnose(jittered, PARAMS, cfg=CFG).alarms[0]
    assert (a.wheel, a.residual, a.candidates[0]) == ("rl", "r3", "rho_rl")
    assert a.magnitude == pytest.approx(-0.02, rel=0.1) and a.explained > 0.9

"""Scoring a diagnosis against its ground truth: detected or missed, delay, wheel, isolation,
false alarms — on alarm lists written by hand, the expected scores worked out by hand."""

from __future__ import annotations

import dataclasses

import pytest
from _support.diagnoses import ground_truth, synthetic_diagnosis, truth_fault

from bgfdi_cli.diagnosis import AlarmEpisode, DetectionScore, score


def _alarm(wheel, residual, start, candidates, end=None):
    return AlarmEpisode(wheel, residual, start, end, start - 0.2, 2.0, tuple(candidates))


BASE = synthetic_diagnosis(200, alarms=False, truth=False)


def _scored(alarms, *faults):
    d = dataclasses.replace(BASE, alarms=tuple(alarms), ground_truth=ground_truth(*faults))
    return score(d)


def test_isolated_on_the_right_wheel_named_first():
    (s,) = _scored([_alarm("rl", "r1", 58.0, ["R_rl", "L_rl"])], truth_fault("R_rl", 50.0)).faults
    assert s.detected and s.delay_s == 8.0 and s.right_wheel and s.named_at_detection
    assert s.isolated and s.isolating is s.detecting and s.isolation_delay_s == 8.0 and s.rank == 1


def test_detected_elsewhere_then_isolated_later():
    alarms = [_alarm("fl", "r2", 51.0, ["Je_fl", "fe_fl"]), _alarm("rl", "r1", 60.5, ["L_rl", "R_rl", "voltage_rl"])]
    (s,) = _scored(alarms, truth_fault("R_rl", 50.0)).faults
    assert s.detecting == alarms[0] and s.delay_s == 1.0 and s.right_wheel is False
    assert not s.named_at_detection
    assert s.isolating == alarms[1] and s.isolation_delay_s == 10.5 and s.rank == 2


def test_detected_but_never_named():
    (s,) = _scored([_alarm("rl", "r3", 52.0, ["rho_rl"])], truth_fault("R_rl", 50.0)).faults
    assert s.detected and s.right_wheel and not s.isolated and s.isolation_delay_s is None and s.rank is None


def test_missed_and_false_alarms():
    early = _alarm("fr", "r1", 10.0, ["R_fr"])
    sc = _scored([early], truth_fault("K_fr", 30.0))
    (s,) = sc.faults
    assert not s.detected and s.delay_s is None and s.right_wheel is None and not s.isolated
    assert sc.false_alarms == (early,) and sc.first_onset_s == 30.0


def test_an_alarm_raised_at_the_onset_counts():
    (s,) = _scored([_alarm("rl", "r1", 50.0, ["R_rl"])], truth_fault("R_rl", 50.0)).faults
    assert s.detected and s.delay_s == 0.0


def test_vehicle_level_fault_any_wheel_is_right():
    (s,) = _scored([_alarm("rr", "r3", 71.0, ["speed"])], truth_fault("speed", 70.0)).faults
    assert s.wheel is None and s.right_wheel is True and s.rank == 1


def test_several_faults_by_onset_then_name_and_no_fault():
    alarms = [_alarm("rl", "r1", 40.0, ["R_rl"]), _alarm("fl", "r2", 60.0, ["fe_fl"])]
    sc = _scored(alarms, truth_fault("fe_fl", 55.0), truth_fault("R_rl", 30.0), truth_fault("K_fr", 55.0))
    assert [(s.fault, s.onset_s) for s in sc.faults] == [("R_rl", 30.0), ("K_fr", 55.0), ("fe_fl", 55.0)]
    # K_fr: the only alarm after its onset is on fl, the wheel of fe_fl — that one's, not K_fr's
    assert [s.delay_s for s in sc.faults] == [10.0, None, 5.0]
    assert [s.isolated for s in sc.faults] == [True, False, True] and sc.false_alarms == ()
    healthy = _scored(alarms)  # no fault in the truth: every alarm is a false alarm
    assert healthy.faults == () and healthy.false_alarms == tuple(alarms) and healthy.first_onset_s is None


def test_default_truth_is_the_diagnosis_own():
    d = synthetic_diagnosis(2000)  # R_rl from 6 s; r1_rl raised at 6.2 s, r2_fl at 2 s
    sc = score(d)
    assert isinstance(sc, DetectionScore) and sc == score(d, d.ground_truth)
    (s,) = sc.faults
    assert s.fault == "R_rl" and s.delay_s == pytest.approx(0.2) and s.isolating == d.alarms[0]
    assert sc.false_alarms == (d.alarms[1],)
    with pytest.raises(ValueError, match="no ground truth"):
        score(dataclasses.replace(d, ground_truth=None))


LONG = synthetic_diagnosis(20_000, alarms=False, truth=False)  # 100 s at 200 Hz, base filter support 21


def _estimated(onset, fault, **alarm):
    a = dataclasses.replace(_alarm("rl", "r1", onset + 0.4, ["R_rl", "voltage_rl"]), onset_s=onset + 0.2, **alarm)
    return score(dataclasses.replace(LONG, alarms=(a,), ground_truth=ground_truth(fault))).faults[0]


def test_estimate_against_a_step_s_truth():
    s = _estimated(50.0, truth_fault("R_rl", 50.0), magnitude=1.1)
    assert s.true_magnitude == pytest.approx(1.0) and s.estimate == 1.1
    assert s.estimate_error == pytest.approx(0.1)


def test_estimate_of_a_ramp_against_its_mean_over_the_fit_window():
    from bgfdi_cli.truth import Magnitude

    ramp = dataclasses.replace(truth_fault("R_rl", 50.0), profile="ramp",
                               magnitude=Magnitude((0.0, 50.0, 100.0), (0.0, 0.0, 5.0)))  # 0.1 Ω/s
    s = _estimated(50.0, ramp, magnitude=0.3)
    # window: onset 50.2 s + r1's settle (ceil(4·21) + 1 = 85 samples, 0.425 s) to onset + 5 s;
    # the ramp's mean over 50.625 … 55.195 s is 0.1·(0.625 + 5.195)/2
    assert s.true_magnitude == pytest.approx(0.1 * (0.625 + 5.195) / 2, rel=1e-9)
    assert s.estimate_error == pytest.approx(0.3 / 0.291 - 1.0, rel=1e-6)


def test_no_estimate_unless_named_first_or_for_a_gain():
    second = _estimated(50.0, truth_fault("voltage_rl", 50.0), magnitude=1.0)
    assert second.rank == 2 and second.estimate is None and second.estimate_error is None
    gain = dataclasses.replace(truth_fault("R_rl", 50.0), kind="gain")
    s = _estimated(50.0, gain, magnitude=1.0)
    assert s.rank == 1 and s.true_magnitude is None and s.estimate is None


def test_two_faults_on_two_wheels_each_scored_on_its_own_wheel():
    alarms = [_alarm("fr", "r1", 4.1, ["current_fr", "ke_fr"]), _alarm("rl", "r3", 4.2, ["rho_rl", "Fx_rl"])]
    cur, rho = _scored(alarms, truth_fault("current_fr", 4.0), truth_fault("rho_rl", 4.0)).faults
    assert cur.detecting == alarms[0] and cur.right_wheel and cur.rank == 1
    assert rho.detecting == alarms[1] and rho.right_wheel and rho.rank == 1
    assert rho.delay_s == pytest.approx(0.2)
    # with one fault in the truth, an alarm on another wheel is still its (wrong-wheel) detection
    (alone,) = _scored(alarms, truth_fault("rho_rl", 4.0)).faults
    assert alone.detecting == alarms[0] and alone.right_wheel is False

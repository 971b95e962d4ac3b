"""The residual engine on a subset of the wheels: the evaluated wheels' r and a are those of the
full evaluation to the bit, the others unavailable; the ranking's one-wheel re-evaluations give
the ranking of a full re-evaluation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _support.chains import CFG, make_log, simulate_chains

from bgfdi_cli import WHEELS
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.residuals import evaluate

PS = ParameterSet.from_config(CFG)


@pytest.fixture(scope="module")
def road():
    return make_log(*simulate_chains(4.0, 1000.0, seed=3))


@pytest.mark.parametrize("wheels", [(2,), (0, 3)])
def test_evaluated_wheels_are_the_full_evaluation_to_the_bit(road, wheels):
    # a changed parameter on one of them: the subset is evaluated under the same hypothesis
    wm = PS.wheels["rl"]
    ps = PS.with_wheel("rl", dataclasses.replace(wm, params=wm.params.replace(R=1.3 * wm.params.R)))
    full = evaluate(road, ps, CFG)
    part = evaluate(road, ps, CFG, wheels=wheels)
    for w in range(4):
        if w in wheels:
            assert np.array_equal(part.r[:, :, w], full.r[:, :, w])
            assert np.array_equal(part.a[:, :, w], full.a[:, :, w])
            assert part.available[:, w].all()
        else:
            assert not part.available[:, w].any() and np.isnan(part.r[:, :, w]).all()
            assert all(part.reasons[f"{rk}_{WHEELS[w]}"] == "not evaluated" for rk in ("r1", "r2", "r3"))
    assert not set(part.reasons) & {f"{rk}_{WHEELS[w]}" for w in wheels for rk in ("r1", "r2", "r3")}


def test_stretch_hypotheses_equal_a_full_re_evaluation(road):
    """Stretch re-evaluates only the hypothesis's wheel; the residuals under a wheel's parameter
    or sensor fault are those of evaluating every wheel under it."""
    from bgfdi_cli.isolation import Stretch
    from bgfdi_cli.isolation._signatures import wheel_theta
    from bgfdi_cli.model import faults as fault_model

    st = Stretch(road, PS, CFG, "gaussian", 0.005, 1000, 3000, 400)
    for fault, m in (("R_rl", 0.05), ("current_fl", 0.5), ("wheel_angle_rr", 0.01)):
        got = st.residuals(fault, m)
        target, wheel = fault.rsplit("_", 1)
        w = WHEELS.index(wheel)
        log, params = st.log, PS
        if target == "R":
            theta = fault_model.corrected_parameter(wheel_theta(PS, wheel), target, m)
            wm = PS.wheels[wheel]
            params = PS.with_wheel(wheel, dataclasses.replace(wm, params=wm.params.replace(R=theta["R"])))
        else:
            x = np.array(getattr(log, target), dtype=float, copy=True)
            x[:, w] = fault_model.corrected_signal(x[:, w], target, m)
            log = dataclasses.replace(log, **{target: x})
        ref = evaluate(log, params, CFG, filter_s=0.005, structured=False).r[st.window]
        assert np.array_equal(got, ref), fault
        assert not np.array_equal(got[:, :, w], st.r0[:, :, w])  # the hypothesis changed its wheel

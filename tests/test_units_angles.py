"""Angle units: pint counts the radian (and the count, the percent) as dimensionless, so only a
unit with an angle in it, or a bare number, may be taken for an angle or an angular rate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bgfdi_cli.errors import LogError
from bgfdi_cli.logs import read_log
from bgfdi_cli.units import affine
from tests._support.field_logs import can_map, config_with, scenario_window, write_blf


@pytest.mark.parametrize(("unit", "signal", "factor"), [
    ("deg", "motor_angle_fl", math.pi / 180), ("turn", "wheel_angle_rl", 2 * math.pi),
    ("°", "heading", math.pi / 180), ("rpm", "yaw_rate", 2 * math.pi / 60), ("deg/s", "yaw_rate", math.pi / 180),
    ("", "wheel_angle_fr", 1.0), ("mrad", "heading", 1e-3)])
def test_angle_units_convert(unit, signal, factor):
    assert affine(unit, signal) == pytest.approx((0.0, factor), rel=1e-12)


@pytest.mark.parametrize(("unit", "signal"), [("counts", "motor_angle_fl"), ("count", "wheel_angle_rr"),
                                              ("percent", "heading"), ("1/s", "yaw_rate"), ("Hz", "yaw_rate")])
def test_dimensionless_units_that_are_not_angles_are_refused(unit, signal):
    with pytest.raises(ValueError, match=rf"unit '{unit}' is not an angle unit like rad.* \(the unit of {signal}\)"):
        affine(unit, signal)


def test_a_dbc_angle_in_counts_is_refused_and_the_map_can_say_what_it_is(tmp_path):
    log = scenario_window("normal", 30.0, 30.5)
    blf = write_blf(log, tmp_path / "run.blf", tmp_path / "vehicle.dbc")
    dbc = tmp_path / "vehicle.dbc"
    lines = dbc.read_text(encoding="ascii").splitlines()
    for k, line in enumerate(lines):
        if "SG_ MOTOR_ANGLE" in line:
            lines[k] = line.replace('"deg"', '"counts"')
    dbc.write_text("\n".join(lines) + "\n", encoding="ascii")
    with pytest.raises(LogError, match=r"run\.blf: MOT_FL_POS\.MOTOR_ANGLE \(motor_angle_fl\): unit 'counts' is not an "
                                       r"angle unit like rad .*scale = 2π / \(counts per revolution\)"):
        read_log(blf, config_with({"can": can_map()}, tmp_path / "c.toml"))
    m = can_map()
    for w in ("fl", "fr", "rl", "rr"):
        m[f"motor_angle_{w}"] = {**m[f"motor_angle_{w}"], "unit": "deg"}  # what the values really are
    got = read_log(blf, config_with({"can": m}, tmp_path / "c.toml"))
    np.testing.assert_allclose(got.motor_angle[1:-1], log.motor_angle[1:-1], atol=1e-2)

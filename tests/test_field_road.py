"""Road surfaces and field conditions of a scenario: the named Burckhardt sets, ``[[road]]``
segments and ``[speed_source]``, and what the simulator makes of them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bgfdi_cli.config import load_config
from bgfdi_cli.errors import ScenarioError
from bgfdi_cli.model.tire import SURFACES, mu, peak, surface
from bgfdi_cli.params import load_params
from bgfdi_cli.scenario import parse_scenario
from bgfdi_cli.simulation import measure, simulate, yaw_reference

CFG = load_config()
PARAMS = load_params(None, CFG)


def test_named_surfaces_are_the_published_sets_and_peak_in_order():
    assert surface("dry") == (CFG.tire.c1, CFG.tire.c2, CFG.tire.c3)  # the configuration's tire
    peaks = {k: peak(*surface(k)) for k in ("dry", "wet", "snow", "ice")}
    mus = [peaks[k][1] for k in ("dry", "wet", "snow", "ice")]
    assert mus == sorted(mus, reverse=True)  # grip falls dry > wet > snow > ice
    assert peaks["dry"][0] == pytest.approx(0.17, abs=0.005)
    assert peaks["snow"][0] == pytest.approx(0.06, abs=0.005) and peaks["snow"][1] == pytest.approx(0.19, abs=0.005)
    for k, (lam, m) in peaks.items():  # the peak is a maximum of μ
        c = SURFACES[k]
        if lam < 1.0:
            assert mu(lam, *c) == pytest.approx(m)
            assert mu(0.9 * lam, *c) < m and mu(1.1 * lam, *c) < m


def test_unknown_surface_is_an_error_listing_the_known_ones():
    with pytest.raises(ValueError, match="known: dry, wet, snow, ice"):
        surface("gravel")
    doc = {"name": "x", "road": [{"from_s": 0.0, "surface": "dry"}, {"from_s": 5.0, "surface": "gravel"}]}
    with pytest.raises(ScenarioError, match=r"road\[2\]\.surface: unknown road surface 'gravel' \(known: dry"):
        parse_scenario(doc, "s.toml")


@pytest.mark.parametrize("seg, msg", [
    ({"from_s": 1.0}, "give surface"),
    ({"surface": "wet"}, "in time .* or in distance"),
    ({"from_s": 1.0, "from_m": 3.0, "surface": "wet"}, "one of the two"),
    ({"from_s": 5.0, "to_s": 2.0, "surface": "wet"}, "to_s: must be > from_s"),
    ({"from_s": 1.0, "surface": "wet", "c1": 1.0}, "not both"),
    ({"from_s": 1.0, "c1": 1.0, "c2": 2.0}, "all of c1, c2, c3"),
    ({"from_s": 1.0, "surface": "wet", "grip": 2}, "grip: unknown key"),
    ({"from_s": 1.0, "surface": "wet", "grade": 0.9}, "grade: rise/run"),
])
def test_bad_road_segments_name_the_field(seg, msg):
    with pytest.raises(ScenarioError, match=msg):
        parse_scenario({"name": "x", "road": [seg]}, "s.toml")


def test_road_and_speed_source_round_trip():
    doc = {"name": "x", "road": [{"from_m": 10.0, "to_m": 20.0, "c1": 0.5, "c2": 40.0, "c3": 0.1, "grade": 0.05},
                                 {"from_s": 3.0, "surface": "snow"}],
           "speed_source": {"latency_s": 0.02, "rate_hz": 25.0}}
    sc = parse_scenario(doc, "s.toml")
    assert sc.road[0].by_distance and sc.road[0].c2 == 40.0 and sc.road[1].c1 == SURFACES["snow"][0]
    assert parse_scenario(sc.to_doc()) == parse_scenario(doc)
    with pytest.raises(ScenarioError, match="latency_s"):
        parse_scenario({"name": "x", "speed_source": {"latency_s": -0.1}}, "s.toml")


def _drive(doc, profile="cruise", duration=16.0):
    sc = parse_scenario(doc, "s.toml")
    return sc, simulate(PARAMS, "road", duration=duration, rate=200.0, seed=1, scenario=sc, profile=profile)


def test_a_road_segment_changes_the_grip_where_it_lies_in_time_and_distance():
    # cruise reaches 4 m/s at 10 s; the distance segment starts where the odometer passes 20 m,
    # the later (ice from 12 s) wins where both lie
    sc, sim = _drive({"name": "x", "road": [{"from_m": 20.0, "to_m": 30.0, "surface": "wet"},
                                            {"from_s": 12.0, "surface": "ice"}]})
    seg = sim.road_segment
    odo = np.concatenate(([0.0], np.cumsum(0.5 * (np.abs(sim.speed[1:]) + np.abs(sim.speed[:-1])) / 200.0)))
    wet = seg == 0
    assert wet.any() and odo[wet].min() >= 20.0 - 0.05 and odo[wet].max() < 30.0
    assert np.all(seg[sim.time >= 12.0] == 1) and np.all(seg[odo < 19.95] == -1)
    # same drive on ice: the same force needs a larger slip (ice's slip stiffness is half of dry's)
    lam = (PARAMS.rho()[0] * sim.wheel_speed[:, 0] - sim.speed) / np.maximum(np.abs(sim.speed), 0.5)
    _, dry = _drive({"name": "x"})
    lam_dry = (PARAMS.rho()[0] * dry.wheel_speed[:, 0] - dry.speed) / np.maximum(np.abs(dry.speed), 0.5)
    late = sim.time > 14.0
    assert np.mean(lam[late]) > 1.5 * np.mean(lam_dry[late]) > 0


def test_a_climb_needs_the_force_of_gravity():
    _, flat = _drive({"name": "x"})
    _, hill = _drive({"name": "x", "road": [{"from_s": 11.0, "surface": "dry", "grade": 0.05}]})
    late = flat.time > 14.0
    extra = hill.Fx[late].sum(axis=1).mean() - flat.Fx[late].sum(axis=1).mean()
    m, g = CFG.vehicle.mass, CFG.vehicle.g
    assert extra == pytest.approx(m * g * np.sin(np.arctan(0.05)), rel=0.02)  # ≈ 171 N
    assert abs(hill.speed[late].mean() - 4.0) < 0.02  # the controller holds the speed


def test_the_speed_source_lags_and_has_its_own_rate():
    sc, sim = _drive({"name": "x", "speed_source": {"latency_s": 0.05, "rate_hz": 20.0}})
    log = measure(sim, CFG.sensors, 1, scenario=sc)
    v = log.vehicle["speed"]
    acc = (sim.time > 4.0) & (sim.time < 9.0)  # 0.5 m/s²: 50 ms late is 0.025 m/s slow
    assert np.mean(sim.speed[acc] - v[acc]) == pytest.approx(0.5 * 0.05, abs=0.003)
    knots = np.flatnonzero(np.abs(np.diff(v, 2)) > 1e-9) + 1  # kinks of the linear interpolation
    assert np.median(np.diff(knots)) == 10  # 20 Hz on a 200 Hz base


def test_field_profile_steers_with_the_models_kinematics():
    t = np.arange(0.0, 19.0, 0.005)
    r_ref = yaw_reference("field", t)
    assert r_ref is not None and r_ref.max() == pytest.approx(0.25) and r_ref.min() == pytest.approx(-0.2)
    assert yaw_reference("cruise", t) is None
    _, sim = _drive({"name": "x"}, "field", 6.0)
    bend = (sim.time > 5.0) & (sim.time < 5.5)  # 1 s after the set-point reached 0.25 rad/s (τ = 0.2 s)
    assert sim.yaw_rate[bend] == pytest.approx(0.25, abs=1e-3)
    # outer (right) wheels roll faster by track·r: vw = v ± (track/2)·r
    dv = PARAMS.rho()[1] * sim.wheel_speed[bend, 1] - PARAMS.rho()[0] * sim.wheel_speed[bend, 0]
    assert np.mean(dv) == pytest.approx(CFG.vehicle.track * 0.25, rel=0.03)


def test_lift_refuses_field_conditions():
    sc = parse_scenario({"name": "x", "road": [{"from_s": 0.0, "surface": "wet"}]}, "s.toml")
    with pytest.raises(ScenarioError, match="need a road drive"):
        simulate(PARAMS, "lift", duration=2.0, rate=200.0, scenario=sc)


def test_simulate_takes_the_encoder_resolutions_from_the_config(tmp_path):
    from click.testing import CliRunner

    from bgfdi_cli.cli import main
    from bgfdi_cli.logs import read_log

    text = (Path(CFG.path)).read_text(encoding="utf-8")
    text = text.replace("motor_counts_per_rev = 16384", "motor_counts_per_rev = 1000")
    text = text.replace("wheel_counts_per_rev = 65536", "wheel_counts_per_rev = 3600")
    (tmp_path / "coarse.toml").write_text(text, encoding="utf-8")
    out = tmp_path / "coarse.csv.gz"
    r = CliRunner().invoke(main, ["simulate", "--config", str(tmp_path / "coarse.toml"), "--profile", "field",
                                  "--duration", "5", "--rate", "200", "-o", str(out)], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    log = read_log(out, load_config(tmp_path / "coarse.toml"))
    for sig, counts in (("motor_angle", 1000), ("wheel_angle", 3600)):
        k = np.asarray(getattr(log, sig)) / (2 * np.pi / counts)
        assert np.allclose(k, np.round(k), atol=1e-3)  # the CSV keeps ~10 digits and len(np.unique(np.round(k[:, 0]))) > 10

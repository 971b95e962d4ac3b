"""Fault injection (docs/design.md §6): replay difference, exact sensor faults, same-format output files."""

from __future__ import annotations

import dataclasses
import json
import math
from decimal import Decimal

import numpy as np
import pytest
from _support.mcap_oracle import write_with_mcap_writer

from bgfdi_cli import WHEELS
from bgfdi_cli.config import load_config
from bgfdi_cli.errors import LogError, ScenarioError
from bgfdi_cli.injection import inject_file, inject_log, plant_effect, trajectories
from bgfdi_cli.logs import read_log, write_log
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.report import write_trajectory_plot
from bgfdi_cli.scenario import parse_scenario
from bgfdi_cli.simulation import (
    initial_state_from_log,
    lift_excitation,
    measure,
    replay,
    rest_state,
    run_closed_loop,
    speed_reference,
)
from bgfdi_cli.truth import read_truth

CFG = load_config()
PARAMS = ParameterSet.from_config(CFG)
QM = 2 * math.pi / CFG.sensors.motor_counts_per_rev
QW = 2 * math.pi / CFG.sensors.wheel_counts_per_rev


@pytest.fixture(scope="module")
def road_log():
    """6 s of the cruise drive (accelerating to 3 m/s), 1 kHz, seeded sensors."""
    t = np.arange(0, 6.0, 1e-3)
    sim = run_closed_loop(PARAMS, t, speed_reference("cruise", t), rest_state())
    return measure(sim, CFG.sensors, seed=11)


@pytest.fixture(scope="module")
def lift_log():
    t = np.arange(0, 2.0, 1e-3)
    u = lift_excitation(t, 3, supply_voltage=CFG.vehicle.supply_voltage)
    sim = replay(PARAMS, t, u, rest_state(), lift=True)
    return measure(sim, CFG.sensors, seed=4, lift=True)


@pytest.fixture(scope="module")
def files(road_log, tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    out = {}
    for ext in ("csv", "csv.gz", "mcap"):
        p = d / f"healthy.{ext}"
        write_log(road_log, p, vehicle_rate=50.0)
        out[ext] = p
    return out


def _sc(*faults):
    return parse_scenario({"name": "t", "fault": list(faults)}, "t.toml")


def _same(a, b):
    for k in ("time", "voltage", "current", "motor_angle", "wheel_angle"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert set(a.vehicle) == set(b.vehicle)
    for k in a.vehicle:
        np.testing.assert_array_equal(a.vehicle[k], b.vehicle[k], err_msg=k)


# ---------------------------------------------------------------------------------------------- in memory


def test_parameter_fault_adds_replay_difference(road_log):
    sc = _sc({"target": "R", "wheel": "rl", "start": 3.0, "value": 0.2})
    faulty, eff = inject_log(road_log, PARAMS, sc)
    # independent oracle: the two replays, run here; the healthy one follows the logged speed and
    # yaw rate, the faulty one takes its body force and yaw moment
    x0 = initial_state_from_log(road_log, PARAMS)
    track = np.column_stack([road_log.vehicle["speed"], road_log.vehicle["yaw_rate"]])
    h = replay(PARAMS, road_log.time, road_log.voltage, x0, lift=False, track=track)
    traj = type("T", (), {})()
    traj.chain = np.zeros((road_log.n, 4, 8))
    traj.chain[road_log.time >= 3.0, 2, 1] = 0.2
    traj.rho = np.zeros((road_log.n, 4))
    traj.Fx_ext = np.zeros((road_log.n, 4))
    f = replay(PARAMS, road_log.time, road_log.voltage, x0, lift=False, trajectories=traj, body=h.body_force)
    np.testing.assert_array_equal(faulty.current, road_log.current + (f.current - h.current))
    np.testing.assert_array_equal(faulty.voltage, road_log.voltage)
    np.testing.assert_array_equal(faulty.vehicle["speed"], road_log.vehicle["speed"] + (f.speed - h.speed))
    np.testing.assert_array_equal(faulty.vehicle["x"], road_log.vehicle["x"] + (f.x - h.x))
    # encoders move by whole counts and stay on the grid
    dm = faulty.motor_angle - road_log.motor_angle
    np.testing.assert_allclose(dm, np.round((f.motor_angle - h.motor_angle) / QM) * QM, rtol=0, atol=1e-9)
    for arr, q in ((faulty.motor_angle, QM), (faulty.wheel_angle, QW)):
        np.testing.assert_allclose(arr / q, np.round(arr / q), rtol=0, atol=1e-6)
    # nothing changes before the onset; the faulty wheel's current rises after it (less resistance… more R, less i)
    pre = road_log.time < 3.0
    np.testing.assert_array_equal(faulty.current[pre], road_log.current[pre])
    assert (faulty.current[~pre, 2] - road_log.current[~pre, 2]).mean() < -1.0
    assert eff.any and not eff.lift


@pytest.mark.parametrize(
    "fault",
    [
        {"target": "R", "wheel": "rl", "start": 1.0, "value": 0.0},
        {"target": "K", "wheel": "fl", "start": 10.0, "value": -5.0},
        {"target": "Fx", "wheel": "fr", "profile": "ramp", "start": 1.0, "rate": 0.0},
        {"target": "current", "wheel": "fr", "kind": "bias", "start": 1.0, "value": 0.0},
        {"target": "speed", "kind": "gain", "start": 0.0, "gain": 1.0},
        {"target": "motor_angle", "wheel": "rr", "kind": "dropout", "start": 7.0},
    ],
)
def test_null_or_late_fault_leaves_log_unchanged(road_log, fault):
    faulty, eff = inject_log(road_log, PARAMS, _sc(fault))
    _same(faulty, road_log)
    assert not eff.any


def test_sensor_bias_is_exact_in_memory(road_log):
    sc = _sc({"target": "current", "wheel": "fr", "kind": "bias", "start": 2.0, "value": 3.0})
    faulty, eff = inject_log(road_log, PARAMS, sc)
    on = road_log.time >= 2.0
    np.testing.assert_array_equal(faulty.current[on, 1], road_log.current[on, 1] + 3.0)
    np.testing.assert_array_equal(faulty.current[~on, 1], road_log.current[~on, 1])
    assert eff.healthy is None  # a pure sensor fault needs no replay


def test_lift_log_replays_on_the_lift(lift_log):
    assert "speed" not in lift_log.vehicle
    sc = _sc({"target": "fe", "wheel": "fl", "start": 1.0, "value": 2e-3})
    faulty, eff = inject_log(lift_log, PARAMS, sc)
    assert eff.lift and "speed" not in eff.deltas
    assert np.any(faulty.motor_angle[:, 0] != lift_log.motor_angle[:, 0])
    np.testing.assert_array_equal(faulty.current[:, 1:], lift_log.current[:, 1:])  # other chains free
    with pytest.raises(ScenarioError, match=r"t.toml: fault\[1\].target: the log has no 'speed'"):
        inject_log(lift_log, PARAMS, _sc({"target": "speed", "kind": "bias", "start": 0, "value": 1}))


def test_non_physical_parameter_is_an_error(road_log):
    """The model's range (as ``simulate``): the message names the parameter, wheel, time and rule."""
    k = int(np.searchsorted(road_log.time, 1.0))  # the step's first sample
    r_rl = PARAMS.nominal("R")[2]
    with pytest.raises(ScenarioError, match=rf"R_rl = {r_rl - 5.0:.6g} Ω at t = {road_log.time[k]:g} s "
                                            rf"\(sample {k}\), which is not physical: R must stay > 0"):
        inject_log(road_log, PARAMS, _sc({"target": "R", "wheel": "rl", "start": 1.0, "value": -5.0}))
    with pytest.raises(ScenarioError, match="rho_fl = .* m at t = .*: rho must stay > 0"):
        inject_log(road_log, PARAMS, _sc({"target": "rho", "wheel": "fl", "start": 1.0, "value": -0.3}))
    fe = PARAMS.nominal("fe")[1]
    with pytest.raises(ScenarioError, match="fe_fr = .*: fe must stay ≥ 0"):
        inject_log(road_log, PARAMS, _sc({"target": "fe", "wheel": "fr", "start": 1.0, "value": -2 * fe}))


def test_friction_driven_to_exactly_zero_is_injected(road_log):
    """fe = 0 is physical (an ideal bearing), as in ``simulate``: the fault is injected, not refused.
    Less friction, more motor speed for the same voltage: the fr motor angle runs ahead."""
    fe = PARAMS.nominal("fe")[1]
    assert fe + -fe == 0.0
    faulty, eff = inject_log(road_log, PARAMS, _sc({"target": "fe", "wheel": "fr", "start": 1.0, "value": -fe}))
    assert eff.any
    assert faulty.motor_angle[-1, 1] > road_log.motor_angle[-1, 1]
    np.testing.assert_array_equal(faulty.motor_angle[road_log.time < 1.0], road_log.motor_angle[road_log.time < 1.0])


# ---------------------------------------------------------------------------------------------- files


@pytest.mark.parametrize("ext", ["csv", "csv.gz", "mcap"])
def test_zero_fault_file_has_identical_values(files, tmp_path, ext):
    sc = _sc({"target": "R", "wheel": "rl", "start": 100.0, "value": 0.2},
             {"target": "current", "wheel": "fl", "kind": "bias", "start": 1.0, "value": 0.0})
    out = tmp_path / f"out.{ext}"
    res = inject_file(files[ext], out, sc, PARAMS, CFG)
    assert res.changed == 0
    _same(read_log(out, CFG), read_log(files[ext], CFG))
    if ext == "csv":
        assert out.read_bytes() == files[ext].read_bytes()
    truth = read_truth(out)
    assert truth["faults"][0]["in_log"] is False and truth["faults"][1]["in_log"] is True


def _cells(path, column):
    lines = path.read_text().splitlines()
    idx = lines[0].split(",").index(column)
    return [ln.split(",")[idx] for ln in lines[1:]]


def test_csv_bias_exact_and_other_cells_untouched(files, tmp_path):
    sc = _sc({"target": "current", "wheel": "fr", "kind": "bias", "start": 2.0, "value": 3.0})
    out = tmp_path / "bias.csv"
    res = inject_file(files["csv"], out, sc, PARAMS, CFG)
    src = files["csv"]
    a_lines, b_lines = src.read_text().splitlines(), out.read_text().splitlines()
    assert a_lines[0] == b_lines[0] and len(a_lines) == len(b_lines)
    t = np.array([float(c) for c in _cells(src, "time")])
    before, after = _cells(src, "current_fr"), _cells(out, "current_fr")
    on = t >= 2.0
    assert res.changed == int(on.sum())
    for k in np.flatnonzero(on)[:: 97]:
        assert Decimal(after[k]) - Decimal(before[k]) == Decimal(3)
    assert [after[k] for k in np.flatnonzero(~on)] == [before[k] for k in np.flatnonzero(~on)]
    # every other column keeps its exact text
    for col in a_lines[0].split(","):
        if col != "current_fr":
            assert _cells(src, col) == _cells(out, col), col


def test_csv_keeps_foreign_columns_and_order(road_log, tmp_path):
    """A log with its own column names (signal map), extra text columns and another order."""
    names = {f"current_{w}": f"I{w.upper()}" for w in WHEELS}
    cols = ["stamp", "note"] + [f"voltage_{w}" for w in WHEELS] + list(names.values()) + \
        [f"motor_angle_{w}" for w in WHEELS] + [f"wheel_angle_{w}" for w in WHEELS] + ["temp", "speed"]
    n = 1500
    rows = [",".join(cols)]
    for k in range(n):
        cells = [f"{100 + road_log.time[k]:.3f}", "ok" if k % 2 else "x y"]
        cells += [f"{road_log.voltage[k, j]:.3f}" for j in range(4)]
        cells += [f"{road_log.current[k, j]:.2f}" for j in range(4)]
        cells += [f"{road_log.motor_angle[k, j]:.9f}" for j in range(4)]
        cells += [f"{road_log.wheel_angle[k, j]:.9f}" for j in range(4)]
        cells += ["21.5", f"{road_log.vehicle['speed'][k]:.4f}"]
        rows.append(",".join(cells))
    src = tmp_path / "foreign.csv"
    src.write_text("\n".join(rows) + "\n")
    smap = dict(CFG.signals.csv)
    smap.update(names)
    smap["time"] = "stamp"
    for k in ("yaw_rate", "x", "y", "heading"):
        smap.pop(k)
    cfg = dataclasses.replace(CFG, signals=dataclasses.replace(CFG.signals, csv=smap))
    sc = _sc({"target": "current", "wheel": "rl", "kind": "gain", "start": 0.5, "gain": 1.5},
             {"target": "speed", "kind": "bias", "start": 1.0, "value": 0.25})
    out = tmp_path / "foreign-out.csv"
    inject_file(src, out, sc, PARAMS, cfg)
    a, b = src.read_text().splitlines(), out.read_text().splitlines()
    assert a[0] == b[0]
    for col in ("stamp", "note", "temp", "IFL", "voltage_rl"):
        assert _cells(src, col) == _cells(out, col)
    i_old = np.array([float(c) for c in _cells(src, "IRL")])
    i_new = np.array([float(c) for c in _cells(out, "IRL")])
    t = np.arange(n) * 1e-3
    on = t >= 0.5 - 1e-9
    np.testing.assert_allclose(i_new[on], i_old[on] * 1.5, rtol=0, atol=0.5e-4)
    np.testing.assert_array_equal(i_new[~on], i_old[~on])
    s_new, s_old = (np.array([float(c) for c in _cells(p, "speed")]) for p in (out, src))
    np.testing.assert_allclose(s_new - s_old, np.where(t >= 1.0 - 1e-9, 0.25, 0.0), rtol=0, atol=1e-12)


def test_mcap_same_topics_schemas_and_times(files, tmp_path):
    from mcap.reader import make_reader

    sc = _sc({"target": "Fx", "wheel": "rr", "start": 3.0, "value": 200.0},
             {"target": "current", "wheel": "fl", "kind": "bias", "start": 2.0, "value": 3.0},
             {"target": "speed", "kind": "dropout", "start": 4.0, "end": 4.5})
    out = tmp_path / "f.mcap"
    inject_file(files["mcap"], out, sc, PARAMS, CFG, seed=3)

    def dump(p):
        with open(p, "rb") as fh:
            r = make_reader(fh)
            summ = r.get_summary()
            schemas = sorted((s.name, s.encoding, s.data) for s in summ.schemas.values())
            chans = sorted((c.topic, c.message_encoding, summ.schemas[c.schema_id].name)
                           for c in summ.channels.values())
            msgs = [(ch.topic, m.log_time, m.publish_time, json.loads(m.data))
                    for _, ch, m in r.iter_messages(log_time_order=False)]
            meta = {m.name: dict(m.metadata) for m in r.iter_metadata()}
        return schemas, chans, msgs, meta

    s0, c0, m0, meta0 = dump(files["mcap"])
    s1, c1, m1, meta1 = dump(out)
    assert s0 == s1 and c0 == c1
    assert [(t, lt, pt) for t, lt, pt, _ in m0] == [(t, lt, pt) for t, lt, pt, _ in m1]
    rec = json.loads(meta1["bgfdi.scenario"]["scenario"])
    assert rec["name"] == "t" and len(rec["fault"]) == 3 and meta1["bgfdi.scenario"]["seed"] == "3"
    t0 = min(lt for _, lt, _, _ in m0)
    for (topic, lt, _, a), (_, _, _, b) in zip(m0, m1, strict=True):
        t = (lt - t0) / 1e9
        if topic == "/traction/fl":
            if 2.0 <= t < 3.0:  # the bias alone (the Fx fault acts from 3 s): exact
                assert b["current"] == a["current"] + 3.0
                assert {k: v for k, v in b.items() if k != "current"} == \
                    {k: v for k, v in a.items() if k != "current"}
            elif t < 2.0:
                assert b == a
        if topic == "/vehicle/state":
            if 4.0 <= t < 4.5:
                assert b["speed"] is None
            elif t < 3.0:
                assert b == a
    # the loader sees the dropout as missing speed
    log = read_log(out, CFG)
    assert not log.vehicle_valid["speed"][(log.time > 4.05) & (log.time < 4.45)].any()


def test_file_outputs_are_deterministic(files, tmp_path):
    sc = _sc({"target": "fe", "wheel": "rl", "profile": "ramp", "start": 2.0, "rate": 1e-3},
             {"target": "yaw_rate", "kind": "noise", "start": 1.0, "sigma": 0.01})
    for ext in ("csv.gz", "mcap"):
        a, b = tmp_path / f"a.{ext}", tmp_path / f"b.{ext}"
        inject_file(files[ext], a, sc, PARAMS, CFG, seed=5)
        inject_file(files[ext], b, sc, PARAMS, CFG, seed=5)
        assert a.read_bytes() == b.read_bytes()
        assert (tmp_path / "a.truth.json").read_bytes() == (tmp_path / "b.truth.json").read_bytes()


def test_file_errors(files, tmp_path):
    sc = _sc({"target": "R", "wheel": "rl", "start": 1.0, "value": 0.1})
    with pytest.raises(LogError, match="the output must have the input's format"):
        inject_file(files["csv"], tmp_path / "x.mcap", sc, PARAMS, CFG)
    with pytest.raises(LogError, match="overwrite the input"):
        inject_file(files["csv"], files["csv"], sc, PARAMS, CFG)
    with pytest.raises(LogError, match="no such file"):
        inject_file(tmp_path / "missing.csv", tmp_path / "y.csv", sc, PARAMS, CFG)
    assert not (tmp_path / "y.csv").exists()


def test_truth_beside_output(files, tmp_path):
    sc = _sc({"target": "R", "wheel": "rl", "profile": "ramp", "start": 1.0, "rate": 0.05, "max": 0.1})
    res = inject_file(files["csv"], tmp_path / "r.csv", sc, PARAMS, CFG)
    truth = read_truth(tmp_path / "r.csv")
    assert truth == json.loads(json.dumps(res.truth_doc))
    (f,) = truth["faults"]
    assert f["name"] == "R_rl" and f["active"] == [[1.0, None]]
    assert f["magnitude"] == {"time": [0.0, 1.0, 3.0, truth["log_span_s"][1]], "value": [0.0, 0.0, 0.1, 0.1]}
    assert truth["source"] == "injected" and truth["onsets_s"] == {"R_rl": 1.0}
    assert truth["injection"]["source_sha256"] and truth["injection"]["replay"] == "road"


# ---------------------------------------------------------------------------------------------- plots


def test_trajectory_plot_deterministic(files, tmp_path):
    sc = _sc({"target": "rho", "wheel": "rl", "start": 2.0, "value": -0.02})
    res = inject_file(files["csv"], tmp_path / "p.csv", sc, PARAMS, CFG)
    tr = trajectories(res, PARAMS)
    for ext in ("png", "pdf"):
        a = write_trajectory_plot(tr.healthy, tr.faulty, tmp_path / f"a.{ext}", title=tr.title, onset=tr.onset)
        b = write_trajectory_plot(tr.healthy, tr.faulty, tmp_path / f"b.{ext}", title=tr.title, onset=tr.onset)
        assert a.read_bytes() == b.read_bytes() and a.stat().st_size > 1000
    # the puncture bends the path towards the punctured side
    eff = res.effect
    assert not np.array_equal(eff.healthy.y, eff.faulty.y)
    assert eff.faulty.heading[-1] != eff.healthy.heading[-1]


def test_plot_accepts_arrays(tmp_path):
    x = np.linspace(0, 10, 50)
    p = write_trajectory_plot((x, 0 * x), (x, 0.01 * x**2), tmp_path / "t.svg", title="arrays")
    assert p.read_text().startswith("<?xml")


def test_plant_effect_without_fault_skips_replay(road_log):
    eff = plant_effect(road_log, PARAMS, _sc())
    assert eff.healthy is None and eff.deltas == {} and not eff.any
    eff2 = plant_effect(road_log, PARAMS, _sc(), always_replay=True)
    assert eff2.healthy is eff2.faulty and eff2.healthy.n == road_log.n


@pytest.mark.parametrize("which", ["road", "lift"])
def test_faulty_replay_from_onset_equals_full_replay(road_log, lift_log, which):
    """The faulty run restarts from the healthy state at the onset: bit for bit a full run (with the
    healthy replay's body force and yaw moment as its input, on the road)."""
    log = road_log if which == "road" else lift_log
    sc = _sc({"target": "K", "wheel": "fr", "profile": "ramp", "start": 1.0, "rate": -2.0, "max": -5.0},
             {"target": "Fx", "wheel": "rl", "start": 1.5, "value": 100.0})
    eff = plant_effect(log, PARAMS, sc)
    from bgfdi_cli.scenario import plant_trajectories

    x0 = initial_state_from_log(log, PARAMS)
    full = replay(PARAMS, log.time, log.voltage, x0, lift=which == "lift",
                  trajectories=plant_trajectories(sc, log.time), body=eff.healthy.body_force)
    assert (eff.healthy.body_force is None) == (which == "lift")
    for name in ("current", "motor_angle", "wheel_angle", "motor_speed", "wheel_speed", "Fx", "speed",
                 "yaw_rate", "x", "y", "heading"):
        np.testing.assert_array_equal(getattr(eff.faulty, name), getattr(full, name), err_msg=name)
    np.testing.assert_array_equal(np.broadcast_to(eff.faulty.theta, full.theta.shape), full.theta)


@pytest.mark.parametrize("chunked", [True, False], ids=["lz4-chunks", "unchunked"])
def test_mcap_copies_foreign_records(road_log, tmp_path, chunked):
    """Another logger's MCAP: lz4 chunks or none, extra topic, attachment, metadata, field order, sequences."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    src = tmp_path / "foreign.mcap"
    n = 1200
    t0 = 1_700_000_000_000_000_000
    with open(src, "wb") as fh:
        w = Writer(fh, compression=CompressionType.LZ4, chunk_size=20_000, use_chunking=chunked)
        w.start(profile="x-robot", library="other-logger 1.0")
        sid = w.register_schema("Traction", "jsonschema", b'{"type":"object"}')
        chans = {wh: w.register_channel(f"/traction/{wh}", "json", sid, {"unit": "SI"}) for wh in WHEELS}
        vs = w.register_channel("/vehicle/state", "json", sid)
        cam = w.register_channel("/camera/info", "json", 0)
        w.add_attachment(t0, t0, "calib.bin", "application/octet-stream", b"\x00\x01\x02")
        w.add_metadata("vehicle", {"id": "unseen-7"})
        for k in range(n):
            ts = t0 + k * 1_000_000
            for j, wh in enumerate(WHEELS):
                obj = {"wheel_angle": road_log.wheel_angle[k, j], "stamp": k, "voltage": road_log.voltage[k, j],
                       "current": road_log.current[k, j], "motor_angle": road_log.motor_angle[k, j]}
                w.add_message(chans[wh], ts, json.dumps(obj).encode(), ts + 7, sequence=k)
            if k % 20 == 0:
                w.add_message(vs, ts, json.dumps({"speed": road_log.vehicle["speed"][k]}).encode(), ts, k)
                w.add_message(cam, ts, b'{"exposure":1}', ts, k)
        w.finish()
    sc = _sc({"target": "current", "wheel": "rr", "kind": "bias", "start": 0.5, "value": -2.0},
             {"target": "speed", "kind": "stuck", "start": 0.8})
    out = tmp_path / "foreign-out.mcap"
    res = inject_file(src, out, sc, PARAMS, CFG)
    assert res.changed > 0

    def dump(p):
        with open(p, "rb") as fh:
            r = make_reader(fh, validate_crcs=True)
            s = r.get_summary()
            msgs = [(ch.topic, m.sequence, m.log_time, m.publish_time, m.data)
                    for _, ch, m in r.iter_messages(log_time_order=False)]
            atts = [(a.name, a.media_type, a.data) for a in r.iter_attachments()]
            meta = [(m.name, dict(m.metadata)) for m in r.iter_metadata()]
            chans = sorted((c.topic, dict(c.metadata)) for c in s.channels.values())
            hdr = r.get_header()
        return msgs, atts, meta, chans, (hdr.profile, s.statistics.message_count)

    m0, a0, md0, c0, h0 = dump(src)
    m1, a1, md1, c1, h1 = dump(out)
    assert a0 == a1 and c0 == c1 and h0[0] == h1[0] == "x-robot" and h0[1] == h1[1]
    assert md1[:-1] == md0 and md1[-1][0] == "bgfdi.scenario"
    assert [x[:4] for x in m0] == [x[:4] for x in m1]
    for (topic, _seq, lt, _, a), (_, _, _, _, b) in zip(m0, m1, strict=True):
        t = (lt - t0) / 1e9
        if topic == "/traction/rr" and t >= 0.5:
            oa, ob = json.loads(a), json.loads(b)
            assert list(oa) == list(ob) and ob["current"] == oa["current"] - 2.0
            assert {k: v for k, v in ob.items() if k != "current"} == {k: v for k, v in oa.items() if k != "current"}
        elif topic == "/vehicle/state" and t >= 0.8:
            continue  # stuck: checked below
        else:
            assert a == b, (topic, t)
    sp = [json.loads(b)["speed"] for topic, _, lt, _, b in m1 if topic == "/vehicle/state" and lt - t0 >= 800_000_000]
    held = [json.loads(a)["speed"] for topic, _, lt, _, a in m0 if topic == "/vehicle/state"
            and lt - t0 >= 800_000_000][0]
    assert sp and set(sp) == {held}  # stuck at its value at the onset


def _big_mcap(path, n, *, chunked):
    """n samples of the four traction topics, each with a 128 kB unmapped camera message (seeded bytes),
    and an attachment and a metadata record every 50 samples."""
    from mcap.writer import CompressionType, Writer

    rng = np.random.default_rng(1)
    t0 = 1_700_000_000_000_000_000
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.LZ4 if chunked else CompressionType.NONE, use_chunking=chunked)
        w.start(profile="", library="big")
        sid = w.register_schema("Traction", "jsonschema", b"{}")
        chans = {wh: w.register_channel(f"/traction/{wh}", "json", sid) for wh in WHEELS}
        cam = w.register_channel("/camera/raw", "raw", 0)
        for k in range(n):
            ts = t0 + k * 1_000_000
            if k % 50 == 25:
                w.add_attachment(ts, ts, f"frame{k}.bin", "application/octet-stream", rng.bytes(100_000))
                w.add_metadata(f"mark{k}", {"k": str(k)})
            for j, wh in enumerate(WHEELS):
                obj = {"voltage": 0.5 * k, "current": 0.25 * j, "motor_angle": 0.0, "wheel_angle": 0.0}
                w.add_message(chans[wh], ts, json.dumps(obj).encode(), ts)
            w.add_message(cam, ts, rng.bytes(128_000), ts)
        w.finish()
    return path


@pytest.mark.parametrize("chunked", [True, False], ids=["lz4-chunks", "unchunked"])
def test_mcap_rewrite_memory_does_not_grow_with_the_file(tmp_path, chunked):
    """docs/design.md §8: the rewrite holds a window or a chunk of the input at a time, never the whole file."""
    import tracemalloc

    from mcap.reader import make_reader

    from bgfdi_cli.logs import rewrite_mcap

    def bias(name, t, y):
        return y + 1.0 if name == "current_fl" else y

    peaks, sizes = [], []
    for n in (100, 300):
        src = _big_mcap(tmp_path / f"big{n}.mcap", n, chunked=chunked)
        out = tmp_path / f"out{n}.mcap"
        rewrite_mcap(str(src), str(out), CFG.signals.mcap, None, bias, {}, "t")  # warm: imports, numba
        tracemalloc.start()
        try:
            changed = rewrite_mcap(str(src), str(out), CFG.signals.mcap, None, bias, {}, "t")
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
        sizes.append(src.stat().st_size)
        assert changed == n
    assert sizes[1] > 38e6 and sizes[1] - sizes[0] > 25e6
    # three times the file, the same peak: nothing of the input is held past its window or chunk
    assert peaks[1] - peaks[0] < 1 << 20, peaks
    assert peaks[1] < sizes[1] / 3, (peaks, sizes)
    # and the output is the input with the one field changed: camera frames, attachments, metadata as they were
    with open(src, "rb") as fa, open(out, "rb") as fb:
        ra, rb = make_reader(fa), make_reader(fb, validate_crcs=True)
        ma = [(c.topic, m.log_time, m.data) for _, c, m in ra.iter_messages(log_time_order=False)]
        mb = [(c.topic, m.log_time, m.data) for _, c, m in rb.iter_messages(log_time_order=False)]
        assert [(a.name, a.data) for a in ra.iter_attachments()] == [(a.name, a.data) for a in rb.iter_attachments()]
        assert [(m.name, m.metadata) for m in ra.iter_metadata()] == [(m.name, m.metadata) for m in rb.iter_metadata()]
    assert len(ma) == len(mb) == 5 * 300
    for (ta, la, a), (tb, lb, b) in zip(ma, mb, strict=True):
        assert (ta, la) == (tb, lb)
        if ta == "/traction/fl":
            oa, ob = json.loads(a), json.loads(b)
            assert ob["current"] == oa["current"] + 1.0 and {**ob, "current": oa["current"]} == oa
        else:
            assert a == b


@pytest.mark.parametrize("chunked", [True, False], ids=["lz4-chunks", "unchunked"])
def test_mcap_rewrite_window_size_does_not_change_the_bytes(tmp_path, monkeypatch, chunked):
    """Windows smaller than a record (each record read on its own) or cutting records anywhere: same file."""
    import bgfdi_cli.logs.mcap.segments as seg
    from bgfdi_cli.logs import rewrite_mcap

    src = _big_mcap(tmp_path / "big.mcap", 60, chunked=chunked)

    def step(name, t, y):
        return np.where(t >= 0.02, y - 0.5, y) if name.startswith("current") else y

    outs = []
    for window in (seg.WINDOW, 64, 150_001):
        monkeypatch.setattr(seg, "WINDOW", window)
        out = tmp_path / f"w{window}.mcap"
        assert rewrite_mcap(str(src), str(out), CFG.signals.mcap, None, step,
                               {"bgfdi.scenario": {"name": "w"}}, "t") == 4 * 40
        outs.append(out.read_bytes())
    assert outs[1] == outs[0] and outs[2] == outs[0]


@pytest.mark.parametrize("window", [None, 64])
@pytest.mark.parametrize("chunked", [True, False], ids=["zstd-chunks", "unchunked"])
def test_mcap_rewrite_truncated_input_names_the_record(road_log, tmp_path, monkeypatch, chunked, window):
    import struct

    import bgfdi_cli.logs.mcap.segments as seg
    from bgfdi_cli.logs import rewrite_mcap

    if window is not None:
        monkeypatch.setattr(seg, "WINDOW", window)
    full = tmp_path / "full.mcap"
    write_with_mcap_writer(road_log, str(full), vehicle_rate=50.0, compression="zstd" if chunked else "none",
                           use_chunking=chunked)
    data = full.read_bytes()
    for cut in (len(data) // 3 + 5, len(data) // 2):
        # oracle: walk the records from the magic; the first one running past the cut
        p = 8
        while True:
            op, n = struct.unpack_from("<BQ", data, p)
            if p + 9 + n > cut:
                break
            p += 9 + n
        src = tmp_path / f"cut{cut}.mcap"
        src.write_bytes(data[:cut])
        with pytest.raises(LogError, match=rf"cannot rewrite this MCAP \(record at byte {p} overruns the data\)"):
            rewrite_mcap(str(src), str(tmp_path / "o.mcap"), CFG.signals.mcap, None, lambda n, t, y: y, {}, "t")

"""Injection benchmark: `bgfdi inject` on a 2-minute, 1 kHz road log (CSV and MCAP), as ratios to the
time pyarrow takes to read the same CSV, with the replay cost and the sweep's per-fault cost."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np


def run(workdir: Path) -> list[tuple[str, float, str]]:
    import pyarrow.csv as pacsv

    from bgfdi_cli.config import load_config
    from bgfdi_cli.injection import inject_file, plant_effect
    from bgfdi_cli.logs import read_log, write_log
    from bgfdi_cli.params import ParameterSet
    from bgfdi_cli.scenario import parse_scenario
    from bgfdi_cli.simulation import rest_state, run_closed_loop
    from bgfdi_cli.simulation._drives import speed_reference
    from bgfdi_cli.simulation._sensors import measure

    cfg = load_config()
    params = ParameterSet.from_config(cfg)
    t = np.arange(0, 120.0, 1e-3)
    sim = run_closed_loop(params, t, speed_reference("urban", t), rest_state())
    log = measure(sim, cfg.sensors, seed=7)
    paths = {ext: workdir / f"road.{ext}" for ext in ("csv", "mcap")}
    for p in paths.values():
        write_log(log, p, vehicle_rate=50.0)
    plant = parse_scenario({"name": "R ramp", "fault": [
        {"target": "R", "wheel": "rl", "profile": "ramp", "start": 50.0, "rate": 0.0125, "max": 0.25}]})
    sensor = parse_scenario({"name": "bias", "fault": [
        {"target": "current", "wheel": "rl", "kind": "bias", "start": 50.0, "value": 5.0}]})
    # warm-up (numba caches, imports)
    inject_file(paths["csv"], workdir / "warm.csv", plant, params, cfg)

    t0 = time.perf_counter()
    pacsv.read_csv(paths["csv"])
    t_arrow = time.perf_counter() - t0
    t0 = time.perf_counter()
    rl = read_log(paths["csv"], cfg)
    t_read = time.perf_counter() - t0
    t0 = time.perf_counter()
    plant_effect(rl, params, plant)
    t_replay = time.perf_counter() - t0
    rows = [("inject: pyarrow CSV read [s]", t_arrow, "2 min, 1 kHz road log, 22 columns"),
            ("inject: healthy+faulty replay / pyarrow read", t_replay / t_arrow,
             f"{t_replay:.2f} s for 2 × 120 000 samples")]
    for ext in ("csv", "mcap"):
        for label, sc in (("parameter fault", plant), ("sensor fault", sensor)):
            t0 = time.perf_counter()
            res = inject_file(paths[ext], workdir / f"out.{ext}", sc, params, cfg)
            dt = time.perf_counter() - t0
            rows.append((f"inject {ext}, {label}: total / pyarrow read", dt / t_arrow,
                         f"{dt:.2f} s ({res.changed} values changed; read_log alone {t_read / t_arrow:.1f}×)"))
    return rows

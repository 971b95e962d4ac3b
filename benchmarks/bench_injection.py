"""Injection benchmark: `bgfdi inject` on a 2-minute, 1 kHz road log (CSV and MCAP), as ratios to the
time pyarrow takes to read the same CSV and to `read_log` of the same file; and the replay's cost.

Timings are the best of a few runs (the machine is shared), after a warm-up run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _timing import best_of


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
    inject_file(paths["csv"], workdir / "warm.csv", plant, params, cfg)  # numba caches, imports

    t_arrow = best_of(lambda: pacsv.read_csv(paths["csv"]), 3)
    rl = read_log(paths["csv"], cfg)
    t_replay = best_of(lambda: plant_effect(rl, params, plant), 2)
    rows = [("inject: pyarrow CSV read [s]", t_arrow, "2 min, 1 kHz road log, 22 columns, 120 000 rows"),
            ("inject: healthy + faulty replay / pyarrow read", t_replay / t_arrow,
             f"{t_replay:.2f} s; the faulty run starts at the onset (50 s)")]
    for ext in ("csv", "mcap"):
        t_read = best_of(lambda e=ext: read_log(paths[e], cfg), 2)
        for label, sc in (("sensor fault", sensor), ("parameter fault", plant)):
            out = workdir / f"out.{ext}"
            dt = best_of(lambda e=ext, s=sc, o=out: inject_file(paths[e], o, s, params, cfg), 2)
            rows.append((f"inject {ext}, {label}: total / pyarrow read", dt / t_arrow,
                         f"{dt:.2f} s = {dt / t_read:.1f} × read_log of the same file ({t_read:.2f} s)"))
    return rows

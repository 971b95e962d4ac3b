"""Simulator speed: simulated seconds per wall-clock second (target ≥ 10 for a 4-wheel road run
at 1 kHz output)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np


def _best(fn, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run(workdir: Path) -> list[tuple[str, float, str]]:
    from bgfdi_cli.config import load_config
    from bgfdi_cli.params import load_params
    from bgfdi_cli.simulation import measure, replay, rest_state, simulate

    cfg = load_config()
    params = load_params(None, cfg)
    simulate(params, "road", duration=0.5, rate=1000.0)  # compile / load the numba cache
    rows: list[tuple[str, float, str]] = []

    T = 60.0
    wall = _best(lambda: simulate(params, "road", duration=T, rate=1000.0, profile="urban"))
    rows.append(("simulate road 1 kHz (urban, stop and go)", T / wall,
                 f"simulated s per wall s ({T:g} s run in {wall:.3f} s; target >= 10)"))
    wall = _best(lambda: simulate(params, "road", duration=T, rate=1000.0, profile="cruise"))
    rows.append(("simulate road 1 kHz (cruise)", T / wall, f"simulated s per wall s ({wall:.3f} s)"))
    wall = _best(lambda: simulate(params, "lift", duration=T, rate=1000.0))
    rows.append(("simulate lift 1 kHz", T / wall, f"simulated s per wall s ({wall:.3f} s)"))

    sim = simulate(params, "road", duration=T, rate=1000.0, profile="urban")
    wall = _best(lambda: replay(params, sim.time, sim.voltage, rest_state(), lift=False))
    rows.append(("replay road 1 kHz (open loop, for inject)", T / wall,
                 f"simulated s per wall s ({wall:.3f} s)"))
    wall = _best(lambda: measure(sim, cfg.sensors, 0))
    rows.append(("sensors (measure) 1 kHz", T / wall, f"simulated s per wall s ({wall:.3f} s)"))
    rows.append(("RK4 sub-steps per output sample (urban)", sim.substeps / (sim.n - 1),
                 "adaptive to the slip stiffness: ~35 at standstill, ~5 at 4 m/s"))
    return rows

"""Simulator speed: simulated seconds per wall-clock second (target ≥ 10 for a 4-wheel road run
at 1 kHz output)."""

from __future__ import annotations

from pathlib import Path

from _timing import best_of


def run(workdir: Path) -> list[tuple[str, float, str]]:
    from bgfdi_cli.config import load_config
    from bgfdi_cli.params import load_params
    from bgfdi_cli.simulation import measure, replay, rest_state, simulate

    cfg = load_config()
    params = load_params(None, cfg)
    simulate(params, "road", duration=0.5, rate=1000.0)  # compile / load the numba cache
    rows: list[tuple[str, float, str]] = []

    T = 60.0
    wall = best_of(lambda: simulate(params, "road", duration=T, rate=1000.0, profile="urban"))
    rows.append(("simulate road 1 kHz (urban, stop and go)", T / wall,
                 f"simulated s per wall s ({T:g} s run in {wall:.3f} s; target >= 10)"))
    wall = best_of(lambda: simulate(params, "road", duration=T, rate=1000.0, profile="cruise"))
    rows.append(("simulate road 1 kHz (cruise)", T / wall, f"simulated s per wall s ({wall:.3f} s)"))
    wall = best_of(lambda: simulate(params, "lift", duration=T, rate=1000.0))
    rows.append(("simulate lift 1 kHz", T / wall, f"simulated s per wall s ({wall:.3f} s)"))

    sim = simulate(params, "road", duration=T, rate=1000.0, profile="urban")
    wall = best_of(lambda: replay(params, sim.time, sim.voltage, rest_state(), lift=False))
    rows.append(("replay road 1 kHz (open loop, for inject)", T / wall,
                 f"simulated s per wall s ({wall:.3f} s)"))
    wall = best_of(lambda: measure(sim, cfg.sensors, 0))
    rows.append(("sensors (measure) 1 kHz", T / wall, f"simulated s per wall s ({wall:.3f} s)"))
    rows.append(("RK4 sub-steps per output sample (urban)", sim.substeps / (sim.n - 1),
                 "adaptive to the slip stiffness: ~35 at standstill, ~5 at 4 m/s"))
    return rows

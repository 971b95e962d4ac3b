"""Regenerate ``sample_logs/`` byte-identically (``make sample-logs``).

Every run is simulated by :mod:`bgfdi_cli.simulation` with the reference vehicle
(``configs/robucar.toml``), written as ``.csv.gz`` and ``.mcap`` (compact: no per-message index)
with its ground truth ``<name>.truth.json``; ``SHA256SUMS`` lists the files' digests.
See ``sample_logs/README.md`` for what each log must show.

    python scripts/make_sample_logs.py [--out DIR] [--only NAME ...] [--duration S] [--list]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"

#: sample (and control) rate of every sample log [Hz]; ≥ 200 Hz keeps the 21 Hz shaft mode and
#: the derivatives of the residuals well resolved while the whole folder stays under 15 MB.
RATE = 200.0


@dataclass(frozen=True)
class Run:
    """One sample log: how it is simulated."""

    name: str
    drive: str  # lift | road
    duration: float  # s
    seed: int
    profile: str = "cruise"
    scenario: str | None = None  # file name in configs/<folder>/
    folder: str = "scenarios"  # scenarios/ (faults) or drives/ (field conditions)


#: the shipped logs; the scenario runs share a seed, so they equal the normal run before 50 s
RUNS: tuple[Run, ...] = (
    Run("lift_calibration", "lift", 30.0, seed=1),
    Run("road_calibration", "road", 80.0, seed=2, profile="calibration"),
    Run("normal", "road", 78.0, seed=3, scenario="normal.toml"),
    Run("resistance_ramp_rl", "road", 78.0, seed=3, scenario="resistance-ramp-rl.toml"),
    Run("friction_ramp_rl", "road", 78.0, seed=3, scenario="friction-ramp-rl.toml"),
    Run("puncture_rl", "road", 78.0, seed=3, scenario="puncture-rl.toml"),
    Run("current_bias_rl", "road", 78.0, seed=3, scenario="current-bias-rl.toml"),
    Run("speed_bias", "road", 78.0, seed=3, scenario="speed-bias.toml"),
    # bends, wet and snow, a climb, regeneration to a standstill, restart, reversing; 25 Hz speed
    Run("field_drive", "road", 19.0, seed=4, profile="field", scenario="field.toml", folder="drives"),
)


def make_run(run: Run, out: Path, *, rate: float = RATE) -> list[Path]:
    """Simulate one run and write its ``.csv.gz``, ``.mcap`` and ``.truth.json`` into ``out``."""
    from bgfdi_cli.config import load_config
    from bgfdi_cli.params import load_params
    from bgfdi_cli.scenario import load_scenario
    from bgfdi_cli.simulation import measure, simulate, truth_document, vehicle_rate, write_simulated

    cfg = load_config()
    params = load_params(None, cfg)
    scenario = load_scenario(CONFIGS / run.folder / run.scenario) if run.scenario else None
    sim = simulate(params, run.drive, duration=run.duration, rate=rate, seed=run.seed,
                   scenario=scenario, profile=run.profile)
    log = measure(sim, cfg.sensors, run.seed, scenario=scenario)
    truth = truth_document(params, scenario, sim.time, drive=run.drive, seed=run.seed, rate=rate,
                           duration=run.duration, profile=run.profile, controller="common",
                           config_name=cfg.name, sim=sim)
    # the ground truth names the scenario file relative to the repository, not this machine
    truth["simulation"]["scenario_file"] = (f"configs/{run.folder}/{run.scenario}" if run.scenario
                                            else None)
    written: list[Path] = []
    for suffix in (".csv.gz", ".mcap"):
        log_path, truth_path = write_simulated(log, out / f"{run.name}{suffix}", truth,
                                               vehicle_rate=vehicle_rate(cfg.sensors, scenario), compact=True)
        written.append(log_path)
    written.append(truth_path)
    return written


def write_sums(out: Path) -> Path:
    """``SHA256SUMS`` of every log and truth file in ``out`` (sorted, ``sha256sum -c`` format)."""
    from bgfdi_cli._atomic import atomic_open, sha256_file

    files = sorted(p for p in out.iterdir()
                   if p.is_file() and p.name.endswith((".csv.gz", ".mcap", ".truth.json")))
    path = out / "SHA256SUMS"
    with atomic_open(path, "w", encoding="utf-8") as fh:
        for p in files:
            fh.write(f"{sha256_file(p)}  {p.name}\n")
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "sample_logs", help="output folder")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="only these runs")
    ap.add_argument("--duration", type=float, default=None, help="override every run's duration [s]")
    ap.add_argument("--list", action="store_true", help="list the runs and exit")
    args = ap.parse_args(argv)
    names = [r.name for r in RUNS]
    if args.list:
        for r in RUNS:
            print(f"{r.name:<20s} {r.drive:<5s} {r.duration:6.1f} s  seed {r.seed}  "
                  f"{r.profile if r.drive == 'road' else '-':<12s} {r.scenario or '-'}")
        return 0
    unknown = sorted(set(args.only or ()) - set(names))
    if unknown:
        print(f"make_sample_logs: unknown run {unknown[0]!r} (one of {', '.join(names)})", file=sys.stderr)
        return 2
    runs = [r for r in RUNS if not args.only or r.name in args.only]
    if args.duration is not None:
        runs = [replace(r, duration=args.duration) for r in runs]
    args.out.mkdir(parents=True, exist_ok=True)
    total = 0
    for r in runs:
        for p in make_run(r, args.out):
            total += p.stat().st_size
            print(f"{p.stat().st_size:>10d}  {p}")
    if not args.only and args.duration is None:
        write_sums(args.out)
    print(f"{total / 1e6:.2f} MB in {len(runs)} runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())

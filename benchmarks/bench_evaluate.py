"""Evaluation benchmark: a campaign of N logs × M faults costs about N·M diagnoses plus the injections.

On the shipped healthy drive (78 s, 200 Hz) and a copy of it under another name (N = 2 logs), a
catalogue of M = 6 faults at one onset (three parameter faults, which need the co-simulation,
three sensor faults, which do not): the processor time of the campaign in this process
(``run_cases``, -j 1) against the sum, measured one by one in the same process, of what it must
do at least: read each log once, one healthy replay per log, and per case the injection
(``plant_effect`` given the healthy replay + ``inject_log``) and one ``diagnose``, plus the
healthy diagnoses. Processor time, best of three, after a warm-up (numba caches).
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FAULTS = ("R:rl:start=40,value=0.1", "rho:fr:start=40,value=-0.02", "fe:fl:start=40,value=0.002",
          "current:rr:bias:start=40,value=5", "speed:bias:start=40,value=0.05", "wheel_angle:rl:stuck:start=40")

_CATALOGUE = """name = "bench"
onsets = [40.0]
[[fault]]
target = "R"
wheel = "rl"
value = 0.1
[[fault]]
target = "rho"
wheel = "fr"
value = -0.02
[[fault]]
target = "fe"
wheel = "fl"
value = 0.002
[[fault]]
target = "current"
wheel = "rr"
kind = "bias"
value = 5.0
[[fault]]
target = "speed"
kind = "bias"
value = 0.05
[[fault]]
target = "wheel_angle"
wheel = "rl"
kind = "stuck"
"""


def _cpu(fn, repeat: int = 3) -> float:  # noqa: ANN001
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def run(workdir: Path) -> list[tuple[str, float, str]]:
    from bgfdi_cli.config import load_config
    from bgfdi_cli.diagnosis import diagnose
    from bgfdi_cli.evaluation import RunSpec, campaign_cases, load_catalogue, make_runner, run_cases
    from bgfdi_cli.injection import inject_log, plant_effect
    from bgfdi_cli.logs import read_log
    from bgfdi_cli.params import ParameterSet
    from bgfdi_cli.scenario import ground_truth, scenario_from_options

    logs = [workdir / "a.csv.gz", workdir / "b.csv.gz"]
    for p in logs:
        shutil.copyfile(ROOT / "sample_logs" / "normal.csv.gz", p)
    (workdir / "cat.toml").write_text(_CATALOGUE, encoding="utf-8")
    cfg = load_config()
    params = ParameterSet.from_config(cfg)
    catalogue = load_catalogue(workdir / "cat.toml")
    spec = RunSpec(tuple(str(p) for p in logs), None, None, None, catalogue)

    def campaign() -> int:
        runner = make_runner(spec)
        return len(run_cases(runner, spec, campaign_cases(runner, catalogue)))

    n_cases = campaign()  # warm-up: numba caches, imports
    t_campaign = _cpu(campaign)

    scenarios = [scenario_from_options(None, [f]) for f in FAULTS]
    counts = {"motor_angle": cfg.sensors.motor_counts_per_rev, "wheel_angle": cfg.sensors.wheel_counts_per_rev}

    def floor() -> None:
        for p in logs:
            log = read_log(p, cfg)
            diagnose(log, params, None, cfg)
            healthy = None
            for sc in scenarios:
                eff = None
                if sc.parameter_faults:
                    if healthy is None:
                        healthy = plant_effect(log, params, sc).healthy
                    eff = plant_effect(log, params, sc, healthy=healthy)
                faulty, _ = inject_log(log, params, sc, encoder_counts=counts, effect=eff)
                doc = ground_truth(sc, log.time)
                doc["source"] = "injected"
                diagnose(faulty, params, None, cfg, ground_truth=doc)

    t_floor = _cpu(floor)
    return [
        ("evaluate: campaign 2 logs x 6 faults, CPU [s]", t_campaign,
         f"{n_cases} cases (2 healthy + 12 faulty), run_cases -j 1"),
        ("evaluate: campaign / (reads + injections + diagnoses)", t_campaign / t_floor,
         f"floor {t_floor:.2f} s CPU: 2 reads, 2 healthy replays, 12 injections, 14 diagnoses"),
    ]


if __name__ == "__main__":
    import sys
    import tempfile

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    with tempfile.TemporaryDirectory() as tmp:
        for row in run(Path(tmp)):
            print(f"{row[0]:<55s} {row[1]:>10.3f}   {row[2]}")

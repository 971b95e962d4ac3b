"""Ranked isolation measured: is the first-ranked candidate the injected fault, and how far is its
estimated magnitude from the truth?

Single faults are injected (co-simulation, :func:`bgfdi_cli.injection.inject_log`, as ``bgfdi
inject`` does) into healthy drives — the shipped cruise at 4 m/s (``sample_logs/normal.csv.gz``)
and a simulated drive of the ``calibration`` speed profile (accelerating and braking) — at several
onsets and on every wheel, then diagnosed with parameters identified by ``bgfdi identify`` on the
shipped calibration logs. For each case: detected (an alarm at or after the onset), ranked first
(the first candidate of the first alarm after the onset is the injected fault), and the relative
error of its magnitude against the truth's mean over the estimation window ([onset of that alarm,
+5 s], the window the estimate is the mean over). Two simultaneous faults on two wheels are a test
(tests/test_ranking.py), not measured here.

    .venv/bin/python benchmarks/bench_isolation.py [--quick]

Prints one table per drive and the totals; not a timed test.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from click.testing import CliRunner

from bgfdi_cli import WHEELS
from bgfdi_cli.cli import main
from bgfdi_cli.config import load_config
from bgfdi_cli.diagnosis import diagnose
from bgfdi_cli.injection import inject_log
from bgfdi_cli.logs import read_log
from bgfdi_cli.params import load_params
from bgfdi_cli.scenario import parse_scenario
from bgfdi_cli.simulation import measure, simulate

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"
WINDOW_S = 5.0

#: case → (fault table without start/wheel, the FSM name's target); wheel-less for speed
CASES = {
    "R ramp": ({"target": "R", "profile": "ramp", "rate": 0.0125, "max": 0.25}, True),
    "fe ramp": ({"target": "fe", "profile": "ramp", "rate": 1e-4, "max": 4e-3}, True),
    "puncture 2 cm": ({"target": "rho", "profile": "step", "value": -0.02}, True),
    "current bias 3 A": ({"target": "current", "kind": "bias", "profile": "step", "value": 3.0}, True),
    "wheel-encoder bias 2 mrad": ({"target": "wheel_angle", "kind": "bias", "profile": "step", "value": 2e-3}, True),
    "motor-encoder bias 20 mrad": ({"target": "motor_angle", "kind": "bias", "profile": "step", "value": 2e-2}, True),
    "voltage bias 1 V": ({"target": "voltage", "kind": "bias", "profile": "step", "value": 1.0}, True),
    "speed bias 0.05 m/s": ({"target": "speed", "kind": "bias", "profile": "step", "value": 0.05}, False),
}


def _identify(d: Path) -> Path:
    out = d / "params.toml"
    r = CliRunner().invoke(main, ["-q", "identify", str(SAMPLES / "lift_calibration.csv.gz"), "--road",
                                  str(SAMPLES / "road_calibration.csv.gz"), "-o", str(out)])
    if r.exit_code != 0:
        sys.exit(r.output)
    return out


def _truth_mean(f: dict, t0: float, t1: float) -> float:
    """The fault's mean magnitude over [t0, t1] (0 before its start)."""
    t = np.linspace(t0, t1, 501)
    start = f["start"]
    if f["profile"] == "ramp":
        m = np.clip(f["rate"] * (t - start), 0.0, f.get("max", np.inf))
    else:
        m = np.full_like(t, f["value"])
    return float(np.mean(np.where(t >= start, m, 0.0)))


def run_case(log, params, fault: dict) -> dict:
    name = fault["target"] if "wheel" not in fault else f"{fault['target']}_{fault['wheel']}"
    sc = parse_scenario({"name": "bench", "fault": [fault]})
    faulty, _ = inject_log(log, params, sc, seed=1)
    d = diagnose(faulty, params)
    after = [a for a in d.alarms if a.start_s >= fault["start"]]
    row = {"fault": name, "detected": bool(after), "first": None, "rank1": False, "err": None, "rank": None}
    if after:
        a = after[0]
        row["rank"] = a.candidates.index(name) + 1 if name in a.candidates else None
        row["first"] = a.candidates[0] if a.candidates else None
        row["rank1"] = row["first"] == name
        if row["rank1"] and a.magnitude is not None:
            truth = _truth_mean(fault, a.onset_s, min(a.onset_s + WINDOW_S, float(log.time[-1])))
            row["err"] = (a.magnitude - truth) / truth if truth else None
    return row


def _drives(params, quick: bool):
    cfg = load_config()
    yield "cruise 4 m/s (normal.csv.gz)", read_log(SAMPLES / "normal.csv.gz"), (30.0, 50.0) if quick else (25.0, 40.0, 55.0)
    sim = simulate(params, "road", duration=80.0, rate=200.0, seed=5, profile="calibration")
    yield "calibration profile (accelerating, braking)", measure(sim, cfg.sensors, seed=5), \
        (30.0, 50.0) if quick else (20.0, 35.0, 50.0)


def main_(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two onsets per drive, two wheels")
    ns = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        params = load_params(_identify(Path(tmp)))
    wheels = ("rl", "fr") if ns.quick else WHEELS
    total: list[dict] = []
    for drive, log, onsets in _drives(params, ns.quick):
        print(f"\n## {drive}")
        print(f"{'case':<28}{'n':>4}{'detected':>10}{'ranked 1st':>12}{'|err| med':>11}{'|err| max':>11}{'2nd':>5}  first-ranked when wrong")
        for case, (tbl, per_wheel) in CASES.items():
            rows = []
            for start in onsets:
                for w in (wheels if per_wheel else (None,)):
                    f = {**tbl, "start": start, **({"wheel": w} if w else {})}
                    rows.append(run_case(log, params, f))
            total += [{**r, "case": case, "drive": drive} for r in rows]
            errs = [abs(r["err"]) for r in rows if r["err"] is not None]
            wrong = sorted({str(r["first"]) for r in rows if r["detected"] and not r["rank1"]})
            print(f"{case:<28}{len(rows):>4}{sum(r['detected'] for r in rows):>10}{sum(r['rank1'] for r in rows):>12}"
                  f"{(f'{100 * np.median(errs):.1f} %' if errs else '-'):>11}"
                  f"{(f'{100 * max(errs):.1f} %' if errs else '-'):>11}{sum(r['rank'] == 2 for r in rows):>5}"
                  f"  {' '.join(wrong)}")
    n = len(total)
    det = sum(r["detected"] for r in total)
    r1 = sum(r["rank1"] for r in total)
    errs = [abs(r["err"]) for r in total if r["err"] is not None]
    within = sum(e <= 0.2 for e in errs)
    print("(2nd: cases where the injected fault is ranked second)")
    print(f"\nall single faults: {n} cases, detected {det}, first-ranked = injected {r1} "
          f"({100 * r1 / max(det, 1):.0f} % of detected), magnitude within ±20 % {within} of {len(errs)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main_())

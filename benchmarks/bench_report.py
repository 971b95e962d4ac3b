"""Benchmark of the PDF report on a 1,000,000-row diagnosis, as a ratio to reading a CSV of as many rows.

The Diagnosis is the package's own: a 1000 s road drive at 1 kHz simulated by
``bgfdi_cli.simulation`` (reference vehicle, cruise profile, an R ramp on rl from 500 s and a
current bias on fl from 700 s, so the report has alarms, candidates and ground-truth onsets to
draw) and diagnosed by ``bgfdi_cli.diagnosis.diagnose``; it is pickled, and the report is timed in
a fresh interpreter that unpickles it first (so the matplotlib import is paid, as in one
``bgfdi diagnose`` run; numpy and the Diagnosis are already in memory, as after diagnosis).

Also the ranking of that drive's alarm episodes (diagnose's isolation step: each episode's
candidates fitted by re-running the residual engine on its window), re-run from the pickle in a
fresh process, processor time, best of 3.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from _timing import pyarrow_read_time

N_SECONDS = 1000.0
RATE = 1000.0
N_ROWS = int(N_SECONDS * RATE)
FAULTS = [
    {"target": "R", "wheel": "rl", "profile": "ramp", "start": 500.0, "rate": 0.05, "max": 1.0},
    {"target": "current", "wheel": "fl", "kind": "bias", "profile": "step", "start": 700.0, "value": 5.0},
]

_CHILD = r"""
import json, pickle, time
with open({pkl!r}, "rb") as fh:
    d = pickle.load(fh)
t0, c0 = time.perf_counter(), time.process_time()
import matplotlib.figure, matplotlib.backends.backend_pdf  # what write_report imports
from bgfdi_cli.report import write_report
t1 = time.perf_counter()
write_report(d, {out!r})
t2, c2 = time.perf_counter(), time.process_time()
warm, warm_cpu = [], []
for _ in range(3):  # best of 3 (the machine is shared: CPU time is the steadier figure)
    t3, c3 = time.perf_counter(), time.process_time()
    write_report(d, {out2!r})
    warm.append(time.perf_counter() - t3)
    warm_cpu.append(time.process_time() - c3)
print(json.dumps({{"import": t1 - t0, "first": t2 - t0, "first_cpu": c2 - c0, "second": min(warm),
                  "second_cpu": min(warm_cpu)}}))
"""


# the ranking of the same drive's alarms, re-run from the pickled diagnosis (its log, parameters
# and the raw episodes), in a fresh process: CPU time, best of 3 (numba's start-up not timed)
_RANK = r"""
import json, pickle, time
with open({pkl!r}, "rb") as fh:
    d = pickle.load(fh)
from bgfdi_cli.config import load_config
from bgfdi_cli.diagnosis import AlarmEpisode
from bgfdi_cli.diagnosis._diagnose import assign_candidates
from bgfdi_cli.diagnosis._ranking import rank_alarms
from bgfdi_cli.residuals import warm_up
warm_up()
cfg = load_config()
raw = [AlarmEpisode(a.wheel, a.residual, a.start_s, a.end_s, a.onset_s, a.peak_ratio, ()) for a in d.alarms]
alarms = assign_candidates(raw, d.fsm)
best = float("inf")
for _ in range(3):
    c0 = time.process_time()
    rank_alarms(alarms, d.fsm, d.log, d.params, cfg, differentiator=d.differentiator, filter_s=d.filter_s,
                support=d.support)
    best = min(best, time.process_time() - c0)
print(json.dumps({{"cpu": best, "alarms": len(alarms)}}))
"""


def pickle_diagnosis(path: Path) -> None:
    """Simulate the drive of the module docstring, diagnose it with its ground truth, pickle the Diagnosis."""
    import pickle

    from bgfdi_cli.config import load_config
    from bgfdi_cli.diagnosis import diagnose
    from bgfdi_cli.params import load_params
    from bgfdi_cli.scenario import parse_scenario
    from bgfdi_cli.simulation import measure, simulate, truth_document

    cfg = load_config()
    ps = load_params(None, cfg)
    sc = parse_scenario({"name": "bench-report", "fault": FAULTS})
    sim = simulate(ps, "road", duration=N_SECONDS, rate=RATE, seed=0, scenario=sc, profile="cruise")
    log = measure(sim, cfg.sensors, seed=0, scenario=sc)
    truth = truth_document(ps, sc, log.time, drive="road", seed=0, rate=RATE, duration=N_SECONDS,
                           profile="cruise", controller="common", config_name=cfg.name)
    d = diagnose(log, ps, None, cfg, ground_truth=truth)
    with open(path, "wb") as fh:
        pickle.dump(d, fh, protocol=pickle.HIGHEST_PROTOCOL)


def _csv_read_time(workdir: Path, n: int) -> float:
    """Best of 3: pyarrow reading a CSV of ``n`` rows with the canonical columns of docs/design.md §1."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.csv as pacsv

    path = workdir / "log.csv"
    rng = np.random.default_rng(0)
    t = np.arange(n) * 1e-3
    cols = {"time": t}
    for w in ("fl", "fr", "rl", "rr"):
        cols[f"voltage_{w}"] = np.round(12 + rng.normal(0, 0.1, n), 4)
        cols[f"current_{w}"] = np.round(5 + rng.normal(0, 0.2, n), 4)
        cols[f"motor_angle_{w}"] = np.round(80.0 * t, 6)
        cols[f"wheel_angle_{w}"] = np.round(8.0 * t, 6)
    cols["speed"] = np.round(2.0 + 0.0 * t, 4)
    cols["yaw_rate"] = np.zeros(n)
    pacsv.write_csv(pa.table(cols), path)
    return pyarrow_read_time(path)


def run(workdir: Path) -> list[tuple[str, float, str]]:
    """Report time on a 1M-row Diagnosis (with and without the matplotlib import) and its ratio."""
    read_s = _csv_read_time(workdir, N_ROWS)
    pkl = workdir / "diagnosis.pickle"
    pickle_diagnosis(pkl)
    code = _CHILD.format(pkl=str(pkl), out=str(workdir / "a.pdf"), out2=str(workdir / "b.pdf"))
    # once to warm matplotlib's font cache, then measured
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, cwd=workdir)
    proc = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=workdir)
    m = json.loads(proc.stdout.strip().splitlines()[-1])
    same = (workdir / "a.pdf").read_bytes() == (workdir / "b.pdf").read_bytes()
    proc = subprocess.run([sys.executable, "-c", _RANK.format(pkl=str(pkl))], check=True, capture_output=True,
                          text=True, cwd=workdir)
    rk = json.loads(proc.stdout.strip().splitlines()[-1])
    size = (workdir / "a.pdf").stat().st_size / 1e6
    return [
        ("report: pyarrow read of the 1M-row CSV [s]", read_s, "reference for the ratios (best of 3)"),
        ("report: 1M-row report incl. matplotlib import [s]", m["first"], "target < 1.5 s"),
        ("report: same, CPU time of the process [s]", m["first_cpu"], "less sensitive to other load"),
        ("report: matplotlib + report import [s]", m["import"], "paid once per process"),
        ("report: 1M-row report, warm [s]", m["second"], "a later report in the same process (best of 3)"),
        ("report: same, CPU time [s]", m["second_cpu"], "best of 3"),
        ("report: report / CSV read (cold)", m["first"] / read_s,
         "share of diagnose's 3x budget that the report takes"),
        ("report: PDF size [MB]", size, "min/max downsampled to ≤ 1200 columns per plot"),
        ("report: byte-identical on rewrite (1 = yes)", float(same), "deterministic PDF bytes"),
        ("report: ranking of the drive's alarms [s CPU]", rk["cpu"],
         f"{rk['alarms']} alarm episodes fitted on their windows (diagnose's isolation step), best of 3"),
    ]


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory(prefix="bgfdi-bench-") as tmp:
        for row in run(Path(tmp)):
            print(f"{row[0]:<55s} {row[1]:>10.3f}   {row[2]}")

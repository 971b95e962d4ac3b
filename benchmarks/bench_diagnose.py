"""Benchmark of `bgfdi diagnose` (report included) on a 1,000,000-row log, as a ratio to reading it.

The log is a simulated 1000 s road drive at 1 kHz (``bgfdi simulate``-equivalent library calls:
speed profile ``calibration``, reference vehicle, sensors as configured), written as CSV. Measured:

* ``pyarrow.csv.read_csv`` of that CSV (steady state: best of 5 after 2 untimed reads,
  multithreaded as pyarrow is by default; ``_timing.pyarrow_read_time``);
* ``bgfdi diagnose LOG -o OUT`` in a fresh interpreter (imports, reading, residuals, alarms,
  isolation, all five output files including report.pdf): wall time and peak resident memory.

Targets: diagnose ≤ 2.5× a fresh-process pyarrow read of the same file, peak memory < 2 GiB.

Also reported, to tell start-up from throughput: the same diagnose on the log's first 10,001
rows (interpreter, imports, numba's start-up, matplotlib, a report of 8 pages — paid once per
process whatever the log's length), and the marginal ratio (diagnose of 1M rows − diagnose of 10k
rows) / (pyarrow read of 1M rows − pyarrow read of 10k rows): what each further row costs.

And two like-for-like references, to show where the target sits (they do not replace it):

* pyarrow reading the log in a fresh process, timed as diagnose is (from before the imports to the
  end of the first ``read_csv``; pyarrow on the system allocator, as in bgfdi's processes);
* the *floor*: that fresh read plus what diagnose writes, with the engine free — a fresh process
  that imports matplotlib and the report while it reads the log with pyarrow, then writes the five
  output files of the log's diagnosis computed beforehand (unpickled before the clock starts, so
  none of numba's start-up, the loader, the engine or the alarms is timed). Whatever the engine,
  diagnose cannot be faster than this with a matplotlib report and a parquet table of residuals.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from _timing import pyarrow_read_time

N_SECONDS = 1000.0
RATE = 1000.0

# Peak memory is the child's VmHWM (/proc/self/status): getrusage's ru_maxrss survives execve on
# Linux, so it would report the forked copy of this (large, simulating) parent instead.
_CHILD = r"""
import json, os, sys, time
t0 = time.perf_counter()
from bgfdi_cli.cli import main
code = main({args!r}, standalone_mode=False)
t1 = time.perf_counter()
cpu = sum(os.times()[:2])
hwm = [line for line in open("/proc/self/status") if line.startswith("VmHWM:")][0].split()[1]
print(json.dumps({{"code": code, "wall": t1 - t0, "cpu": cpu, "maxrss_mib": int(hwm) / 1024}}))
"""


# pyarrow alone in a fresh process, timed from the same point as _CHILD (before the imports)
_FRESH_READ = r"""
import json, os, time
t0 = time.perf_counter()
os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", "system")
import pyarrow.csv
pyarrow.csv.read_csv({log!r})
print(json.dumps({{"wall": time.perf_counter() - t0}}))
"""

# the floor: a fresh read and diagnose's outputs of a diagnosis computed beforehand (module docstring)
_FLOOR = r"""
import json, pickle, threading, time
from bgfdi_cli._memory import arrow_system_pool, no_hugepage_advice, single_thread_blas
single_thread_blas(); arrow_system_pool(); no_hugepage_advice()
with open({pkl!r}, "rb") as fh:
    d = pickle.load(fh)
from bgfdi_cli.outputs import write_outputs
t0 = time.perf_counter()
import pyarrow.csv
def report_imports():
    import bgfdi_cli.report; bgfdi_cli.report.warm_up()
th = threading.Thread(target=report_imports)
th.start()
pyarrow.csv.read_csv({log!r})
th.join()
from bgfdi_cli.report import write_report
write_outputs(d, {out!r}, report=write_report)
print(json.dumps({{"wall": time.perf_counter() - t0}}))
"""


def _child_wall(code: str) -> float:
    cp = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    if cp.returncode != 0:
        raise RuntimeError(cp.stderr.strip())
    return float(json.loads(cp.stdout.strip().splitlines()[-1])["wall"])


def _pickle_diagnosis(log: Path, pkl: Path) -> None:
    """The log's diagnosis, as ``bgfdi diagnose LOG`` computes it, pickled for the floor."""
    import pickle

    from bgfdi_cli.config import load_config
    from bgfdi_cli.diagnosis import diagnose
    from bgfdi_cli.logs import read_log
    from bgfdi_cli.params import load_params
    from bgfdi_cli.truth import read_truth

    cfg = load_config()
    d = diagnose(read_log(log, cfg), load_params(None, cfg), None, cfg, ground_truth=read_truth(str(log)))
    with open(pkl, "wb") as fh:
        pickle.dump(d, fh, protocol=pickle.HIGHEST_PROTOCOL)


def make_log(path: Path) -> None:
    """A healthy 1,000,001-row road log (CSV) of the reference vehicle."""
    from bgfdi_cli.config import load_config
    from bgfdi_cli.logs import write_log
    from bgfdi_cli.params import load_params
    from bgfdi_cli.simulation import measure, simulate

    cfg = load_config()
    ps = load_params(None, cfg)
    sim = simulate(ps, "road", duration=N_SECONDS, rate=RATE, seed=0, profile="calibration")
    write_log(measure(sim, cfg.sensors, seed=0), path)


def _pyarrow_read(path: Path) -> float:
    return pyarrow_read_time(path)


def _diagnose_once(log: Path, out: Path) -> dict:
    code = _CHILD.format(args=["-q", "diagnose", str(log), "-o", str(out)])
    cp = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    if cp.returncode != 0:
        raise RuntimeError(f"bgfdi diagnose failed: {cp.stderr.strip()}")
    return json.loads(cp.stdout.strip().splitlines()[-1])


def _head(src: Path, dst: Path, rows: int) -> None:
    """The header and the first ``rows`` data rows of a CSV."""
    with open(src, "rb") as fi, open(dst, "wb") as fo:
        for _ in range(rows + 1):
            fo.write(fi.readline())


def run(workdir: Path, log: Path | None = None, repeat: int = 3) -> list[tuple[str, float, str]]:
    """Measure; ``log`` reuses an existing CSV (else one is simulated into ``workdir``).

    With ``repeat`` > 1, pyarrow read and diagnose alternate and the best of each is kept (the
    machine is shared: interleaving keeps both under the same load).
    """
    if log is None:
        log = workdir / "long.csv"
        make_log(log)
    short = workdir / "short.csv"
    _head(log, short, 10_000)
    pkl = workdir / "diagnosis.pickle"
    _pickle_diagnosis(log, pkl)
    t_read = t_read_short = t_fresh = t_floor = float("inf")
    best: dict | None = None
    best_short: dict | None = None
    for k in range(max(1, repeat)):
        t_read = min(t_read, _pyarrow_read(log))
        t_read_short = min(t_read_short, _pyarrow_read(short))
        out = workdir / f"out{k}"  # a fresh folder, as a CI job has
        res = _diagnose_once(log, out)
        if best is None or res["wall"] < best["wall"]:
            best = res
        res = _diagnose_once(short, workdir / f"short{k}")
        if best_short is None or res["wall"] < best_short["wall"]:
            best_short = res
        t_fresh = min(t_fresh, _child_wall(_FRESH_READ.format(log=str(log))))
        t_floor = min(t_floor, _child_wall(_FLOOR.format(pkl=str(pkl), log=str(log), out=str(workdir / f"floor{k}"))))
    pkl.unlink()
    assert best is not None and best_short is not None
    n_files = sum(1 for _ in out.iterdir())
    marginal = (best["wall"] - best_short["wall"]) / (t_read - t_read_short)
    return [
        ("diagnose: pyarrow read_csv of the log [s]", t_read, "1,000,001 rows × 22 columns, steady state (best of 5 after 2)"),
        ("diagnose: bgfdi diagnose wall time [s]", best["wall"],
         f"fresh process, report included, exit {best['code']}, {n_files} files written"),
        ("diagnose: bgfdi diagnose CPU time (user + sys) [s]", best["cpu"], "all threads"),
        ("diagnose: time ratio diagnose / pyarrow read", best["wall"] / t_read,
         "against the steady-state read (the target is on the fresh-process read, below)"),
        ("diagnose: peak resident memory [MiB]", best["maxrss_mib"], "target < 2048"),
        ("diagnose: start-up, same on its first 10,001 rows [s]", best_short["wall"],
         f"CPU {best_short['cpu']:.2f} s: paid once per process, whatever the length"),
        ("diagnose: marginal ratio per row (1M − 10k) / read", marginal,
         "what each further row costs, relative to pyarrow reading it; target ≤ 2"),
        ("diagnose: pyarrow read in a fresh process [s]", t_fresh,
         f"imports + first read_csv, timed as diagnose is; diagnose / it = {best['wall'] / t_fresh:.2f} "
         "(target ≤ 2.5)"),
        ("diagnose: floor, fresh read + the outputs, engine free [s]", t_floor,
         f"= {t_floor / t_read:.2f} × the read, {t_floor / t_fresh:.2f} × the fresh read: no diagnose with "
         "this report can be faster"),
    ]


if __name__ == "__main__":
    import argparse
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, default=None, help="existing CSV log to reuse (default: simulate one)")
    ap.add_argument("--repeat", type=int, default=3, help="alternate read and diagnose N times, keep the best")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bgfdi-bench-") as tmp:
        for row in run(Path(tmp), a.log, a.repeat):
            print(f"{row[0]:<55s} {row[1]:>10.3f}   {row[2]}")

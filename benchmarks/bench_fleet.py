"""Benchmark of a fleet: 24 short logs diagnosed (report included) with ``-j 1``, ``-j 2`` and on a
Dask LocalCluster of two single-threaded worker processes.

The logs are the seven road sample logs (``sample_logs/*.csv.gz`` but the lift run, 78 s at
200 Hz, 15,601 rows each) decompressed to CSV and cycled to 24 files. Each way is one fresh
``bgfdi -q diagnose LOG... -o OUT`` process (interpreter, imports, the workers' start-up and
warm-up included), timed from before its imports to its exit; best of ``repeat``, the ways
interleaved so that they share the machine's load. Measured per way: wall time, processor time
(user + system of the command and of every worker process), the largest peak resident memory of
one process, and what the rest of the machine used meanwhile (``/proc/stat``: busy core-seconds
not ours, per second of wall time — the machine is shared).

The Dask cluster is started by the benchmark (its start is not timed: it is the infrastructure a
fleet runs on) with the environment the README gives ``dask worker`` (one BLAS thread, Arrow on
the system allocator, no statistical profiler). Two runs on it: the first, on freshly started workers (each pays its
imports and warm-up with its first log, as a ``-j`` worker does), and the next, on the same,
now warm workers. The outputs of every way are compared byte for byte with those of ``-j 1``.

The reference of the per-log ratios is the issue's: a fresh process that reads the same CSV with
pyarrow (interpreter and imports included, as bgfdi is timed), here summed over the 24 logs.

Targets: ``-j 2`` ≥ 1.7× the throughput of ``-j 1``; the cluster within 15 % of ``-j 2``.
"""

from __future__ import annotations

import gzip
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
N_LOGS = 24
ROAD = ("normal", "puncture_rl", "current_bias_rl", "friction_ramp_rl", "resistance_ramp_rl",
        "road_calibration", "speed_bias")
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "ARROW_DEFAULT_MEMORY_POOL": "system"}
#: the Dask configuration the README gives the workers: no statistical profiler (it samples the
#: task's stack every 10 ms: ~2 % of a core per idle worker here, and more while the report draws)
WORKER_CONFIG = {"distributed.worker.profile.enabled": False}

# the command in a fresh process: wall from before the imports; processor time of this process
# and of its waited-for children (the -j workers); peak memory of this process (VmHWM) and of its
# largest child (ru_maxrss of the children)
_CHILD = r"""
import json, os, resource, sys, time
t0 = time.perf_counter()
from bgfdi_cli.cli import main
code = main({args!r}, standalone_mode=False)
wall = time.perf_counter() - t0
cpu = sum(os.times()[:4])
own = sum(os.times()[:2])
hwm = [line for line in open("/proc/self/status") if line.startswith("VmHWM:")][0].split()[1]
child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
print(json.dumps({{"code": int(code), "wall": wall, "cpu": cpu, "own": own,
                  "maxrss_mib": max(int(hwm), child) / 1024}}))
"""

_FRESH_READ = r"""
import json, os, time
t0 = time.perf_counter()
os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", "system")
import pyarrow.csv
pyarrow.csv.read_csv({log!r})
print(json.dumps({{"wall": time.perf_counter() - t0, "cpu": sum(os.times()[:2])}}))
"""


def make_logs(folder: Path) -> list[Path]:
    """The 24 CSV logs of the module docstring."""
    folder.mkdir(parents=True, exist_ok=True)
    texts = [gzip.decompress((ROOT / "sample_logs" / f"{n}.csv.gz").read_bytes()) for n in ROAD]
    paths = []
    for k in range(N_LOGS):
        p = folder / f"fleet_{k:02d}.csv"
        p.write_bytes(texts[k % len(texts)])
        paths.append(p)
    return paths


def _busy() -> float:
    """Busy core-seconds of the whole machine since boot (``/proc/stat``: all but idle and iowait)."""
    with open("/proc/stat") as fh:
        fields = [int(x) for x in fh.readline().split()[1:]]
    return (sum(fields) - fields[3] - fields[4]) / os.sysconf("SC_CLK_TCK")


def _child(code: str) -> dict:
    cp = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    if cp.returncode != 0 and not cp.stdout.strip():
        raise RuntimeError(cp.stderr.strip()[-2000:])
    return json.loads(cp.stdout.strip().splitlines()[-1])


def _workers_cpu(client: object) -> dict[str, float]:
    """Processor time [s] of each worker process so far (user + system, its children included)."""
    def cpu() -> float:
        return sum(os.times()[:4])

    return client.run(cpu)  # type: ignore[attr-defined]


def _workers_hwm(client: object) -> float:
    def hwm() -> int:
        with open("/proc/self/status") as fh:
            return int(next(line for line in fh if line.startswith("VmHWM:")).split()[1])

    return max(client.run(hwm).values()) / 1024  # type: ignore[attr-defined]


def _diagnose(logs: list[Path], out: Path, extra: list[str], client: object | None = None) -> dict:
    """One fleet command in a fresh process; with ``client``, the cluster's workers' processor
    time is added to the command's."""
    args = ["-q", "diagnose", *map(str, logs), "-o", str(out), "--exit-zero", *extra]
    before = _workers_cpu(client) if client is not None else {}
    b0 = _busy()
    res = _child(_CHILD.format(args=args))
    busy = _busy() - b0
    if client is not None:
        after = _workers_cpu(client)
        res["cpu"] += sum(after[w] - before.get(w, 0.0) for w in after)
        res["maxrss_mib"] = max(res["maxrss_mib"], _workers_hwm(client))
    res["others"] = max(0.0, busy - res["cpu"]) / res["wall"]  # cores the rest of the machine used
    if res["code"] != 0:
        raise RuntimeError(f"bgfdi diagnose {' '.join(extra)} exited {res['code']}")
    return res


def _side_by_side(logs: list[Path], out: Path) -> dict:
    """The machine's own ceiling for two workers: two fresh ``-j 1`` commands, each with half the
    logs, run at the same time (no pool, no shared state): wall until both end, processor time of
    both. ``-j 2`` cannot beat it; what it loses to it is the pool's cost."""
    half = len(logs) // 2
    b0 = _busy()
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", _CHILD.format(
        args=["-q", "diagnose", *map(str, part), "-o", str(out / name), "--exit-zero", "-j", "1"])],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for name, part in (("a", logs[:half]), ("b", logs[half:]))]
    res = []
    for p in procs:
        stdout, stderr = p.communicate()
        if p.returncode != 0 and not stdout.strip():
            raise RuntimeError(stderr.strip()[-2000:])
        res.append(json.loads(stdout.strip().splitlines()[-1]))
    wall = time.perf_counter() - t0
    cpu = sum(r["cpu"] for r in res)
    return {"wall": wall, "cpu": cpu, "own": 0.0, "maxrss_mib": max(r["maxrss_mib"] for r in res),
            "others": max(0.0, _busy() - b0 - cpu) / wall, "code": max(r["code"] for r in res)}


def _same_bytes(a: Path, b: Path) -> tuple[bool, int]:
    """Whether the two output trees hold the same files with the same bytes; how many files."""
    fa = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    fb = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    return fa == fb and all((a / p).read_bytes() == (b / p).read_bytes() for p in fa), len(fa)


def _best(runs: list[dict]) -> dict:
    best = min(runs, key=lambda r: r["wall"])
    low = min(runs, key=lambda r: r["cpu"])
    return dict(best, cpu=low["cpu"], own=low["own"], others=sum(r["others"] for r in runs) / len(runs))


def _idle_wall(r: dict, workers: int) -> float:
    """The wall time the way would take with the machine's cores to itself, estimated from its
    processor time: the command's own part (imports, the warm-up before the fork, the results)
    runs alone, the workers' part spreads over ``workers`` cores (an upper bound of the speed-up:
    the logs are alike, so the two workers end within one log of each other)."""
    return r["own"] + (r["cpu"] - r["own"]) / workers


def run(workdir: Path, repeat: int = 2) -> list[tuple[str, float, str]]:
    """Measure; ``repeat`` rounds of the ways, interleaved, the best wall and processor time kept."""
    import dask
    from distributed import Client, LocalCluster

    logs = make_logs(workdir / "logs")
    fresh_read = sum(_child(_FRESH_READ.format(log=str(p)))["wall"] for p in logs)
    runs: dict[str, list[dict]] = {"j1": [], "j2": [], "dask": [], "dask warm": [], "side by side": []}
    same = True
    n_files = 0
    for k in range(max(1, repeat)):
        runs["j1"].append(_diagnose(logs, workdir / f"j1-{k}", ["-j", "1"]))
        runs["j2"].append(_diagnose(logs, workdir / f"j2-{k}", ["-j", "2"]))
        runs["side by side"].append(_side_by_side(logs, workdir / f"side-{k}"))
        with dask.config.set(WORKER_CONFIG), LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None, env=WORKER_ENV) as cluster, \
                Client(cluster, set_as_default=False) as client:
            address = cluster.scheduler_address
            runs["dask"].append(_diagnose(logs, workdir / f"dask-{k}", ["--dask", address], client))
            runs["dask warm"].append(_diagnose(logs, workdir / f"warm-{k}", ["--dask", address], client))
        for way in ("j2", "dask", "warm"):
            ok, n_files = _same_bytes(workdir / f"j1-{k}", workdir / f"{way}-{k}")
            same = same and ok
        print(f"# round {k + 1}: " + "; ".join(  # on stderr as it goes: a round takes minutes on a busy machine
            f"{w} wall {r[-1]['wall']:.1f} s, processor {r[-1]['cpu']:.1f} s, others {r[-1]['others']:.2f} cores"
            for w, r in runs.items()) + f"; same bytes {same}", file=sys.stderr, flush=True)
    j1, j2, dk, dw, sbs = (_best(runs[w]) for w in ("j1", "j2", "dask", "dask warm", "side by side"))
    rows: list[tuple[str, float, str]] = [
        ("fleet: 24 fresh pyarrow reads of the logs [s]", fresh_read,
         "one fresh process per log (imports + read_csv), summed: the per-log reference"),
    ]
    for name, r in (("-j 1", j1), ("-j 2", j2), ("Dask 2x1, fresh workers", dk), ("Dask 2x1, warm workers", dw)):
        rows.append((f"fleet: {name} wall [s]", r["wall"],
                     f"processor {r['cpu']:.1f} s, peak {r['maxrss_mib']:.0f} MiB/process, "
                     f"{r['wall'] / N_LOGS / (fresh_read / N_LOGS):.2f}× a fresh read per log, "
                     f"others used {r['others']:.2f} cores"))
    rows += [
        ("fleet: throughput -j 2 / -j 1", j1["wall"] / j2["wall"],
         f"target ≥ 1.7; processor time -j 2 / -j 1 = {j2['cpu'] / j1['cpu']:.2f}"),
        ("fleet: ceiling, two -j 1 of 12 logs side by side / -j 1", j1["wall"] / sbs["wall"],
         f"the machine's own speed-up for two processes on this work (processor time "
         f"{sbs['cpu'] / j1['cpu']:.2f}× -j 1's); -j 2 reaches {sbs['wall'] / j2['wall']:.2f} of it"),
        ("fleet: same, estimated for 2 idle cores", j1["cpu"] / _idle_wall(j2, 2),
         f"from processor time (-j 2: {j2['own']:.1f} s in the command, the rest over 2 workers)"),
        ("fleet: Dask (fresh workers) / -j 2, estimated for 2 idle cores",
         _idle_wall(j2, 2) / _idle_wall(dk, 2), f"warm workers: {_idle_wall(j2, 2) / _idle_wall(dw, 2):.2f}"),
        ("fleet: throughput Dask (fresh workers) / -j 2", j2["wall"] / dk["wall"],
         f"target ≥ 0.85; processor time ratio {dk['cpu'] / j2['cpu']:.2f}"),
        ("fleet: throughput Dask (warm workers) / -j 2", j2["wall"] / dw["wall"],
         f"processor time ratio {dw['cpu'] / j2['cpu']:.2f}"),
        ("fleet: outputs byte-identical to -j 1 (1 = yes)", float(same),
         f"{n_files} files per way, report.pdf included (-j 2, Dask fresh and warm)"),
    ]
    return rows


if __name__ == "__main__":
    import argparse
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="rounds of the ways, interleaved; keep the best")
    a = ap.parse_args()
    print(time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), f"load average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory(prefix="bgfdi-bench-") as tmp:
        for row in run(Path(tmp), a.repeat):
            print(f"{row[0]:<55s} {row[1]:>10.3f}   {row[2]}")

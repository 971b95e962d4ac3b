"""Benchmark of `bgfdi diagnose` (report included) on a 10,000,010-row CSV, read in blocks.

The 1M-row road drive of ``bench_diagnose.py`` (simulated into the work folder, under /tmp) is
copied ten times end to end (``_tile.tile_csv``: continuous in time, angle and twist) into a
2.2 GB CSV, which ``bgfdi diagnose`` reads in blocks (above ``STREAM_MIN_BYTES``). Measured, each
in a fresh process as ``bench_diagnose.py`` measures diagnose: wall and processor time and peak
resident memory (VmHWM) of

* diagnose of the 1M-row log, whole (the default at that size) and in blocks (``BGFDI_STREAM=1``);
* diagnose of the 10M-row log (in blocks);
* pyarrow reading each log in a fresh process (``bench_diagnose._FRESH_READ``).

Targets: 10M rows in ≤ 1.5 GiB, in ≤ 10× the 1M-row time. Processor time is the fairer
comparison on a shared machine (the ratio of wall times moves with the load).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from _tile import tile_csv
from bench_diagnose import _CHILD, _FRESH_READ, make_log


def _child(code: str, env: dict[str, str] | None = None) -> dict:
    cp = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False,
                        env={**os.environ, **(env or {})})
    if cp.returncode != 0:
        raise RuntimeError(cp.stderr.strip())
    return json.loads(cp.stdout.strip().splitlines()[-1])


def _diagnose(log: Path, out: Path, stream: str | None) -> dict:
    res = _child(_CHILD.format(args=["-q", "diagnose", str(log), "-o", str(out)]),
                 {"BGFDI_STREAM": stream} if stream is not None else None)
    if res["code"] not in (0, 1):
        raise RuntimeError(f"bgfdi diagnose exited {res['code']}")
    return res


def _fresh_read(log: Path) -> dict:
    code = _FRESH_READ.replace('print(json.dumps({{"wall": time.perf_counter() - t0}}))',
                               'print(json.dumps({{"wall": time.perf_counter() - t0, '
                               '"cpu": sum(os.times()[:2])}}))')
    return _child(code.format(log=str(log)))


def _best(runs: list[dict]) -> dict:
    return min(runs, key=lambda r: r["cpu"])


def run(workdir: Path, log: Path | None = None, repeat: int = 2) -> list[tuple[str, float, str]]:
    """Measure; ``log`` reuses an existing 1M-row CSV (else one is simulated into ``workdir``)."""
    from bgfdi_cli.params import load_params

    if log is None:
        log = workdir / "long.csv"
        make_log(log)
    big = workdir / "ten.csv"
    rows = tile_csv(log, big, 10, float(load_params(None).vehicle.N))
    whole = _best([_diagnose(log, workdir / f"w{k}", None) for k in range(repeat)])
    blocks = _best([_diagnose(log, workdir / f"b{k}", "1") for k in range(repeat)])
    ten = _diagnose(big, workdir / "ten", None)  # one run: ~1 min of processor time
    read1 = _best([_fresh_read(log) for _ in range(repeat)])
    read10 = _fresh_read(big)
    same = all((workdir / "w0" / f).read_bytes() == (workdir / "b0" / f).read_bytes()
               for f in ("alarms.csv", "residuals.parquet", "summary.json", "report.pdf"))
    big.unlink()
    return [
        ("stream: diagnose 1M rows whole, CPU [s]", whole["cpu"],
         f"wall {whole['wall']:.2f} s, peak {whole['maxrss_mib']:.0f} MiB (default below 256 MiB of CSV)"),
        ("stream: diagnose 1M rows in blocks, CPU [s]", blocks["cpu"],
         f"wall {blocks['wall']:.2f} s, peak {blocks['maxrss_mib']:.0f} MiB; outputs identical: {same}"),
        ("stream: diagnose 10M rows in blocks, CPU [s]", ten["cpu"],
         f"{rows:,} rows, wall {ten['wall']:.1f} s, exit {ten['code']}"),
        ("stream: diagnose 10M rows, peak resident memory [MiB]", ten["maxrss_mib"], "target ≤ 1536"),
        ("stream: 10M / 1M diagnose processor time", ten["cpu"] / whole["cpu"],
         f"target ≤ 10 (wall {ten['wall'] / whole['wall']:.1f})"),
        ("stream: 10M diagnose / fresh pyarrow read of it (CPU)", ten["cpu"] / read10["cpu"],
         f"read {read10['cpu']:.1f} s CPU, {read10['wall']:.1f} s wall"),
        ("stream: 1M diagnose / fresh pyarrow read of it (CPU)", whole["cpu"] / read1["cpu"],
         f"read {read1['cpu']:.2f} s CPU, {read1['wall']:.2f} s wall; wall ratio {whole['wall'] / read1['wall']:.2f}"),
    ]


if __name__ == "__main__":
    import argparse
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, default=None, help="existing 1M-row CSV log to reuse (default: simulate one)")
    ap.add_argument("--repeat", type=int, default=2, help="runs of the 1M-row measurements, best kept")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bgfdi-bench-") as tmp:
        for row in run(Path(tmp), a.log, a.repeat):
            print(f"{row[0]:<55s} {row[1]:>10.3f}   {row[2]}")

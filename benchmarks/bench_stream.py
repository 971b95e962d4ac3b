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
from collections.abc import Callable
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


#: the outputs compared between the whole-log and the block path
OUTPUTS = ("alarms.csv", "residuals.parquet", "summary.json", "report.pdf")


def same_outputs(a: Path, b: Path) -> bool:
    """Whether two diagnose output folders hold the same bytes in every file of :data:`OUTPUTS`."""
    return all((a / f).read_bytes() == (b / f).read_bytes() for f in OUTPUTS)


def common_rows(kind: str, unit: str, whole: dict, blocks: dict, ten: dict, same: bool, whole_note: str,
                ten_note: str) -> list[tuple[str, float, str]]:
    """The rows every streaming benchmark prints: 1M whole and in blocks, 10M in blocks and its peak."""
    return [
        (f"{kind}: diagnose 1M {unit} whole, CPU [s]", whole["cpu"],
         f"wall {whole['wall']:.2f} s, peak {whole['maxrss_mib']:.0f} MiB ({whole_note})"),
        (f"{kind}: diagnose 1M {unit} in blocks, CPU [s]", blocks["cpu"],
         f"wall {blocks['wall']:.2f} s, peak {blocks['maxrss_mib']:.0f} MiB; outputs identical: {same}"),
        (f"{kind}: diagnose 10M {unit} in blocks, CPU [s]", ten["cpu"],
         f"{ten_note}, wall {ten['wall']:.1f} s, exit {ten['code']}"),
        (f"{kind}: diagnose 10M {unit}, peak resident memory [MiB]", ten["maxrss_mib"], "target ≤ 1536"),
    ]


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
    same = same_outputs(workdir / "w0", workdir / "b0")
    big.unlink()
    return [
        *common_rows("stream", "rows", whole, blocks, ten, same, "default below 256 MiB of CSV", f"{rows:,} rows"),
        ("stream: 10M / 1M diagnose processor time", ten["cpu"] / whole["cpu"],
         f"target ≤ 10 (wall {ten['wall'] / whole['wall']:.1f})"),
        ("stream: 10M diagnose / fresh pyarrow read of it (CPU)", ten["cpu"] / read10["cpu"],
         f"read {read10['cpu']:.1f} s CPU, {read10['wall']:.1f} s wall"),
        ("stream: 1M diagnose / fresh pyarrow read of it (CPU)", whole["cpu"] / read1["cpu"],
         f"read {read1['cpu']:.2f} s CPU, {read1['wall']:.2f} s wall; wall ratio {whole['wall'] / read1['wall']:.2f}"),
    ]


def main_of(doc: str, kind: str, suffix: str, make: Callable[[Path, Path | None], tuple[Path, Path]],
            run: Callable[..., list[tuple[str, float, str]]]) -> None:
    """The command line of a benchmark of long logs of one format (``kind``, files ``*.suffix``):
    ``--{kind}1``/``--{kind}10`` reuse the 1M and 10M logs, ``--csv`` the 1M-row CSV they are made
    from, ``--keep DIR`` makes them there and keeps them; ``run(workdir, one, ten, repeat)``."""
    import argparse
    import tempfile

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument(f"--{kind}1", type=Path, default=None, help=f"existing 1M-sample .{suffix} to reuse")
    ap.add_argument(f"--{kind}10", type=Path, default=None, help=f"existing 10M-sample .{suffix} to reuse")
    ap.add_argument("--csv", type=Path, default=None, help="existing 1M-row CSV to make the logs from")
    ap.add_argument("--keep", type=Path, default=None, help="make the logs here and keep them")
    ap.add_argument("--repeat", type=int, default=2, help="runs of the 1M-sample measurements, best kept")
    a = vars(ap.parse_args())
    one, ten = a[f"{kind}1"], a[f"{kind}10"]
    if a["keep"] is not None and (one is None or ten is None):
        a["keep"].mkdir(parents=True, exist_ok=True)
        one, ten = make(a["keep"], a["csv"])
    print(f"load average {os.getloadavg()}", flush=True)
    with tempfile.TemporaryDirectory(prefix="bgfdi-bench-") as tmp:
        for row in run(Path(tmp), one, ten, a["repeat"]):
            print(f"{row[0]:<55s} {row[1]:>10.3f}   {row[2]}", flush=True)
    print(f"load average {os.getloadavg()}")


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

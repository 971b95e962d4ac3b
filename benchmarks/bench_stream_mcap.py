"""Benchmark of `bgfdi diagnose` (report included) on a 10,000,010-sample MCAP log, read in blocks.

The 1M-row road drive of ``bench_diagnose.py`` (simulated into the work folder) is written as
bgfdi's MCAP (``write_log``: four 1 kHz traction topics and /vehicle/state, JSON, zstd chunks),
and copied ten times end to end (``_tile.tile_csv``) into a 10M-row CSV that a child process reads
and writes as MCAP (~2 GB; the CSV is then deleted). Measured, each in a fresh process as
``bench_diagnose.py`` measures diagnose: wall and processor time and peak resident memory (VmHWM)
of

* diagnose of the 1M-sample MCAP whole (``BGFDI_STREAM=0``) and in blocks (the default over
  ``STREAM_MIN_SAMPLES``), outputs compared byte for byte;
* diagnose of the 10M-sample MCAP (in blocks);
* ``read_log`` of the 1M-sample MCAP alone in a fresh process (the decoding's share).

Targets: 10M samples in ≤ 1.5 GiB, in ≤ 10× the 1M-sample time. Processor time is the fairer
comparison on a shared machine. ``--mcap1``/``--mcap10`` reuse files made by an earlier run
(``--keep DIR`` keeps them).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from _tile import tile_csv
from bench_diagnose import make_log
from bench_stream import _best, _child, _diagnose, common_rows, main_of, same_outputs

# read_log alone in a fresh process, timed from before the imports as _CHILD times diagnose
_READ = r"""
import json, os, time
t0 = time.perf_counter()
from bgfdi_cli.logs import read_log
read_log({log!r})
hwm = [line for line in open("/proc/self/status") if line.startswith("VmHWM:")][0].split()[1]
print(json.dumps({{"wall": time.perf_counter() - t0, "cpu": sum(os.times()[:2]), "maxrss_mib": int(hwm) / 1024}}))
"""

_CONVERT = r"""
from bgfdi_cli.logs import read_log, write_log
write_log(read_log({src!r}), {dst!r})
"""


def make_mcaps(workdir: Path, csv: Path | None = None) -> tuple[Path, Path]:
    """The 1M-sample MCAP and the 10M-sample MCAP (from ``csv``, else a simulated 1M-row CSV)."""
    from bgfdi_cli.params import load_params

    if csv is None:
        csv = workdir / "long.csv"
        make_log(csv)
    one, ten = workdir / "one.mcap", workdir / "ten.mcap"
    subprocess.run([sys.executable, "-c", _CONVERT.format(src=str(csv), dst=str(one))], check=True)
    big = workdir / "ten.csv"
    tile_csv(csv, big, 10, float(load_params(None).vehicle.N))
    subprocess.run([sys.executable, "-c", _CONVERT.format(src=str(big), dst=str(ten))], check=True)
    big.unlink()
    return one, ten


def run(workdir: Path, mcap1: Path | None = None, mcap10: Path | None = None,
        repeat: int = 2) -> list[tuple[str, float, str]]:
    """Measure (the MCAP logs made in ``workdir`` unless both are given)."""
    if mcap1 is None or mcap10 is None:
        mcap1, mcap10 = make_mcaps(workdir)
    whole = _best([_diagnose(mcap1, workdir / f"w{k}", "0") for k in range(repeat)])
    blocks = _best([_diagnose(mcap1, workdir / f"b{k}", None) for k in range(repeat)])
    ten = _diagnose(mcap10, workdir / "ten", None)  # one run: a few minutes of processor time
    read1 = _best([_child(_READ.format(log=str(mcap1))) for _ in range(repeat)])
    same = same_outputs(workdir / "w0", workdir / "b0")
    size = mcap10.stat().st_size / 2**30
    return [
        *common_rows("mcap", "samples", whole, blocks, ten, same, "BGFDI_STREAM=0", f"{size:.2f} GiB file"),
        ("mcap: read_log of the 1M-sample MCAP alone, CPU [s]", read1["cpu"],
         f"wall {read1['wall']:.2f} s, peak {read1['maxrss_mib']:.0f} MiB"),
        ("mcap: 10M / 1M diagnose processor time (both in blocks)", ten["cpu"] / blocks["cpu"],
         f"target ≤ 10 (wall {ten['wall'] / blocks['wall']:.1f}); against 1M whole: {ten['cpu'] / whole['cpu']:.2f}"),
    ]


if __name__ == "__main__":
    main_of(__doc__, "mcap", "mcap", make_mcaps, run)

"""Benchmark of `bgfdi diagnose` (report included) on a 10,000,010-sample MDF4 log, read in blocks.

The 1M-row road drive of ``bench_diagnose.py`` (simulated into the work folder) is written by
asammdf's own writer as an MDF4 file of two channel groups, as a test-bench logger writes them:
the sixteen traction channels at 1 kHz (group 0) and the vehicle channels at 100 Hz (group 1),
under their canonical names and SI units (no map needed). The 10M-sample file is ten copies end
to end (``_tile.tile_steps``: time and angles continued), appended copy by copy (asammdf's
``extend``), so that it is never held whole. Measured, each in a fresh process as
``bench_diagnose.py`` measures diagnose: wall and processor time and peak resident memory of

* diagnose of the 1M-sample MDF whole (``BGFDI_STREAM=0``) and in blocks (the default over
  ``STREAM_MIN_SAMPLES``), outputs compared byte for byte;
* diagnose of the 10M-sample MDF (in blocks).

Targets (those of the CSV and MCAP logs): 10M samples in ≤ 1.5 GiB, in ≤ 10× the 1M-sample time.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from bench_diagnose import make_log
from bench_stream import _best, _diagnose, common_rows, main_of, same_outputs

HERE = Path(__file__).resolve().parent

# the MDF4 files from the CSV, in a child process (the CSV's table is not kept in the benchmark's)
_CONVERT = r"""
import sys
sys.path.insert(0, {here!r})
import numpy as np, pyarrow.csv as pacsv
from asammdf import MDF, Signal
from _tile import tile_steps
from bgfdi_cli.params import load_params

table = pacsv.read_csv({src!r})
span, step = tile_steps(table, float(load_params(None).vehicle.N))
t = table.column("time").to_numpy()
units = {{"voltage": "V", "current": "A", "motor_angle": "rad", "wheel_angle": "rad", "speed": "m/s",
          "yaw_rate": "rad/s", "heading": "rad"}}
traction = [c for c in table.column_names if c.rsplit("_", 1)[0] in ("voltage", "current", "motor_angle",
                                                                       "wheel_angle")]
vehicle = [c for c in table.column_names if c in ("speed", "yaw_rate", "heading")]
cols = {{c: table.column(c).to_numpy(zero_copy_only=False).astype(np.float64) for c in traction + vehicle}}
del table
for dst, copies in (({one!r}, 1), ({ten!r}, 10)):
    mdf = MDF(version="4.10")
    for k in range(copies):
        tk = t + k * span
        tr = [cols[c] + k * step.get(c, 0.0) for c in traction]
        ve = [cols[c][::10] for c in vehicle]
        if k == 0:
            mdf.append([Signal(v, tk, name=c, unit=units[c.rsplit("_", 1)[0] if c not in units else c])
                        for c, v in zip(traction, tr)], comment="traction")
            mdf.append([Signal(v, tk[::10], name=c, unit=units[c]) for c, v in zip(vehicle, ve)], comment="vehicle")
        else:
            mdf.extend(0, [(tk, None), *[(v, None) for v in tr]])
            mdf.extend(1, [(tk[::10], None), *[(v, None) for v in ve]])
    mdf.save(dst, overwrite=True)
    mdf.close()
"""


def make_mdfs(workdir: Path, csv: Path | None = None) -> tuple[Path, Path]:
    """The 1M-sample MDF4 and the 10M-sample MDF4 (from ``csv``, else a simulated 1M-row CSV)."""
    if csv is None:
        csv = workdir / "long.csv"
        make_log(csv)
    one, ten = workdir / "one.mf4", workdir / "ten.mf4"
    subprocess.run([sys.executable, "-c", _CONVERT.format(here=str(HERE), src=str(csv), one=str(one),
                                                          ten=str(ten))], check=True)
    return one, ten


def run(workdir: Path, mdf1: Path | None = None, mdf10: Path | None = None,
        repeat: int = 2) -> list[tuple[str, float, str]]:
    """Measure (the MDF logs made in ``workdir`` unless both are given)."""
    if mdf1 is None or mdf10 is None:
        mdf1, mdf10 = make_mdfs(workdir)
    whole = _best([_diagnose(mdf1, workdir / f"w{k}", "0") for k in range(repeat)])
    blocks = _best([_diagnose(mdf1, workdir / f"b{k}", None) for k in range(repeat)])
    ten = _diagnose(mdf10, workdir / "ten", None)
    same = same_outputs(workdir / "w0", workdir / "b0")
    size = mdf10.stat().st_size / 2**30
    return [
        *common_rows("mdf", "samples", whole, blocks, ten, same, "BGFDI_STREAM=0", f"{size:.2f} GiB file"),
        ("mdf: 10M / 1M diagnose processor time (both in blocks)", ten["cpu"] / blocks["cpu"],
         f"target ≤ 10 (wall {ten['wall'] / blocks['wall']:.1f}); against 1M whole: {ten['cpu'] / whole['cpu']:.2f}"),
    ]


if __name__ == "__main__":
    main_of(__doc__, "mdf", "mf4", make_mdfs, run)

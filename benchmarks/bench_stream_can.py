"""Benchmark of a CAN log read whole and in blocks: peak memory and time, each in a fresh process.

Two BLFs (by default 680,000 and 2,040,000 frames: drives of 80,000 and 240,000 samples at
1 kHz, the eight traction messages every sample and the vehicle message every second one, as the
tests' ``_support.field_logs.write_blf`` writes them with python-can's BLFWriter and a cantools
DBC), each read in a fresh process

* whole: ``uniform_time_base(read_log(path))`` (python-can's frames kept as Python objects, then
  decoded);
* in blocks: ``open_blocks(path)`` and every block of 65,536 rows (the frames read once, their
  payloads spilled to a temporary file);
* neither: the imports alone (the interpreter, numpy, python-can, cantools, bgfdi), the floor of
  both.

Measured: peak resident memory (VmHWM) and processor time of each; how the peak grows a frame
between the two logs (the blocks' fixed cost, batches of 65,536 rows, is reached by both); the
processor time in blocks over whole on the larger log. About 1.5 minutes on a 2-core machine.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))  # the CAN log writer the tests use

_CHILD = r"""
import json, os, time
t0 = time.perf_counter()
import can, cantools, numpy
from bgfdi_cli.config import load_config
from bgfdi_cli.logs import open_blocks, read_log, uniform_time_base
cfg = load_config({cfg!r})
what = {what!r}
rows = 0
if what == "whole":
    rows = uniform_time_base(read_log({log!r}, cfg)).n
elif what == "blocks":
    for b in open_blocks({log!r}, cfg).blocks(65536):
        rows += b.hi - b.lo
hwm = [line for line in open("/proc/self/status") if line.startswith("VmHWM:")][0].split()[1]
print(json.dumps({{"wall": time.perf_counter() - t0, "cpu": sum(os.times()[:2]), "maxrss_mib": int(hwm) / 1024,
                   "rows": rows}}))
"""


def make_blf(workdir: Path, samples: int = 40_000) -> tuple[Path, Path, int]:
    """The BLF, its configuration file (the reference's with ``[signals.can]``) and its frame count."""
    from _support.field_logs import DEFAULT_CONFIG, can_map, write_blf
    from _support.logs import synthetic_log

    blf = write_blf(synthetic_log(samples, seed=4), workdir / "drive.blf", workdir / "vehicle.dbc")
    lines = ["[signals.can]", 'dbc = "vehicle.dbc"'] + [
        f'{k} = {{ message = "{v["message"]}", signal = "{v["signal"]}" }}' for k, v in can_map().items() if k != "dbc"]
    conf = workdir / "vehicle.toml"
    conf.write_text(DEFAULT_CONFIG.read_text(encoding="utf-8") + "\n" + "\n".join(lines) + "\n", encoding="utf-8")
    return blf, conf, samples * 8 + (samples + 1) // 2


def _child(log: Path, cfg: Path, what: str) -> dict:
    cp = subprocess.run([sys.executable, "-c", _CHILD.format(log=str(log), cfg=str(cfg), what=what)],
                        capture_output=True, text=True, check=False)
    if cp.returncode != 0:
        raise RuntimeError(cp.stderr.strip())
    return json.loads(cp.stdout.strip().splitlines()[-1])


def run(workdir: Path, samples: int = 80_000, repeat: int = 1) -> list[tuple[str, float, str]]:
    """Measure on BLFs of ``samples`` and 3 × ``samples`` samples made in ``workdir`` (each
    measurement the best of ``repeat`` runs by processor time)."""

    def best(blf: Path, cfg: Path, what: str) -> dict:
        return min((_child(blf, cfg, what) for _ in range(repeat)), key=lambda r: r["cpu"])

    got = {}
    for k in (1, 3):
        (workdir / str(k)).mkdir()
        blf, cfg, frames = make_blf(workdir / str(k), k * samples)
        got[k] = {"frames": frames, "bytes": blf.stat().st_size,
                  **{what: best(blf, cfg, what) for what in ("none", "whole", "blocks")}}
        if got[k]["whole"]["rows"] != got[k]["blocks"]["rows"]:
            raise RuntimeError(f"whole {got[k]['whole']['rows']} rows, blocks {got[k]['blocks']['rows']}")
        blf.unlink()
    small, big = got[1], got[3]
    df = big["frames"] - small["frames"]
    slope = {w: (big[w]["maxrss_mib"] - small[w]["maxrss_mib"]) * 2**20 / df for w in ("whole", "blocks")}

    def cpu(w: str) -> float:
        return big[w]["cpu"] - big["none"]["cpu"]

    rows = [("can: BLF frames, larger log", float(big["frames"]),
             f"{big['bytes'] / 2**20:.1f} MiB, {big['bytes'] / big['frames']:.1f} bytes a frame; "
             f"smaller log {small['frames']} frames")]
    for w, what in (("whole", "read whole"), ("blocks", "read in blocks")):
        rows.append((f"can: {what}, peak [MiB], larger log", big[w]["maxrss_mib"],
                     f"smaller log {small[w]['maxrss_mib']:.0f} MiB; CPU {big[w]['cpu']:.2f} s, "
                     f"wall {big[w]['wall']:.2f} s"))
        rows.append((f"can: {what}, peak growth [bytes a frame]", slope[w], "between the two logs"))
    rows += [
        ("can: imports alone, peak [MiB]", big["none"]["maxrss_mib"], f"CPU {big['none']['cpu']:.2f} s"),
        ("can: blocks / whole, processor time", cpu("blocks") / cpu("whole"),
         f"larger log, above the imports' {big['none']['cpu']:.2f} s "
         f"(with them: {big['blocks']['cpu'] / big['whole']['cpu']:.2f})"),
    ]
    return rows


if __name__ == "__main__":
    import argparse
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=80_000, help="samples of the smaller drive (8.5 frames each)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each measurement, best kept")
    a = ap.parse_args()
    print(f"load average {os.getloadavg()}", flush=True)
    with tempfile.TemporaryDirectory(prefix="bgfdi-bench-") as tmp:
        for row in run(Path(tmp), a.samples, a.repeat):
            print(f"{row[0]:<48s} {row[1]:>12.3f}   {row[2]}", flush=True)
    print(f"load average {os.getloadavg()}")

"""Rewrite the measured table of ``sample_logs/README.md`` from a real run (``--check``: compare only).

Runs, as a user would (``python -m bgfdi_cli``): ``identify`` on the shipped lift and road
calibration logs, then one ``diagnose --json`` over every shipped road log (``.mcap``) with
those parameters, and writes the verdict, the residuals alarmed and the first alarm time per log
between the ``<!-- measured:begin -->`` and ``<!-- measured:end -->`` markers. With ``--check``
it writes nothing and exits 1 when the README differs from the run (the test suite does this).

    python scripts/sample_logs_table.py [--check]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _readme_block import update  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"
README = SAMPLES / "README.md"
BEGIN, END = "<!-- measured:begin -->", "<!-- measured:end -->"
#: road logs, in the README's order (the lift run is identification input, not diagnosed)
LOGS = ("road_calibration", "normal", "resistance_ramp_rl", "friction_ramp_rl", "puncture_rl",
        "current_bias_rl", "speed_bias", "field_drive")


def _bgfdi(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "SOURCE_DATE_EPOCH": "0"}
    return subprocess.run([sys.executable, "-m", "bgfdi_cli", *args], capture_output=True, text=True,
                          cwd=ROOT, env=env)


def measured_table(work: Path) -> str:
    """The table's Markdown, from identify + diagnose in ``work``."""
    params = work / "params.toml"
    cp = _bgfdi("identify", str(SAMPLES / "lift_calibration.csv.gz"), "--road",
                str(SAMPLES / "road_calibration.csv.gz"), "-o", str(params), "-q")
    if cp.returncode != 0:
        raise SystemExit(f"identify failed: {cp.stderr.strip()}")
    logs = [str(SAMPLES / f"{name}.mcap") for name in LOGS]
    cp = _bgfdi("diagnose", *logs, "-p", str(params), "-o", str(work / "out"), "--no-report", "--json",
                "--exit-zero", "-q")
    if cp.returncode != 0:
        raise SystemExit(f"diagnose failed: {cp.stderr.strip()}")
    rows = ["| log | verdict | residuals alarmed | first alarm |", "|---|---|---|---|"]
    for res in json.loads(cp.stdout):
        name = Path(res["log"]).name.removesuffix(".mcap")
        first = "—" if res["first_alarm_s"] is None else f"{res['first_alarm_s']:.2f} s"
        rows.append(f"| `{name}` | {res['verdict']} | {' '.join(res['residuals']) or '—'} | {first} |")
    return "\n".join(rows)


def main(argv: list[str]) -> int:
    check = "--check" in argv
    with tempfile.TemporaryDirectory(prefix="bgfdi-sample-table-") as tmp:
        table = measured_table(Path(tmp))
    code = update(README, BEGIN, END, table, check=check, what="the measured table")
    if not check:
        print(table)
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

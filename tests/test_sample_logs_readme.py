"""The measured table of sample_logs/README.md is what the commands give (scripts/sample_logs_table.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_sample_logs_readme_table_matches_a_real_run():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "sample_logs_table.py"), "--check"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    text = (ROOT / "sample_logs" / "README.md").read_text(encoding="utf-8")
    block = text.split("<!-- measured:begin -->")[1].split("<!-- measured:end -->")[0]
    rows = [r for r in block.strip().splitlines() if r.startswith("| `")]
    # every road log of the folder (the lift run is identification input), the friction ramp on r2
    assert len(rows) == 8 and any("| fault | r2_rl |" in r for r in rows)
    assert "| `field_drive` | healthy |" in block

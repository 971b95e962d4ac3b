"""The demo tables quoted in README.md are what `make demo`'s script prints (scripts/demo_table.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_readme_demo_tables_match_a_real_run():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "demo_table.py"), "--check"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text.split("<!-- demo:begin -->")[1].split("<!-- demo:end -->")[0]
    titles = [ln.strip() for ln in block.splitlines() if ln.startswith("    ") and ln.strip()[:1].isupper()]
    assert titles[0].startswith("Diagnosis of the shipped scenarios") and titles[1].startswith("What-if")
    rows = [ln.split() for ln in block.splitlines() if ln.startswith("    ") and ln.split()[:1] == ["normal"]]
    assert len(rows) == 2 and all(r[1] == "healthy" for r in rows)  # the healthy drive, diagnosed and injected


def test_rewrite_replaces_only_the_block():
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import demo_table
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    text = "a\n<!-- demo:begin -->\nold\n<!-- demo:end -->\nb\n"
    assert demo_table.rewrite(text, "T\n\nU") == "a\n<!-- demo:begin -->\n\n    T\n\n    U\n\n<!-- demo:end -->\nb\n"
    with pytest.raises(SystemExit):
        demo_table.rewrite("no markers", "T")

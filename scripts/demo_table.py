"""Rewrite the demo tables quoted in ``README.md`` from a real run of ``make demo``'s script
(``--check``: compare only).

Runs ``scripts/demo.py --no-report`` (the same identify, diagnose and inject calls as ``make
demo``, without the PDF reports and trajectory plots, which do not change the tables) into a
temporary folder, takes the two tables it prints with their titles, names the folder as ``make
demo`` does (``out/demo``), and writes them as an indented block between the
``<!-- demo:begin -->`` and ``<!-- demo:end -->`` markers. With ``--check`` it writes nothing and
exits 1 when the README differs from the run (the test suite does this).

    python scripts/demo_table.py [--check]
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _readme_block import replace_block, update  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BEGIN, END = "<!-- demo:begin -->", "<!-- demo:end -->"
FIRST_TITLE = "Diagnosis of the shipped scenarios"


def demo_tables(work: Path) -> str:
    """The tables ``scripts/demo.py`` prints (titles included), run into ``work``."""
    out = work / "demo"
    env = {**os.environ, "BGFDI_DEMO_OUT": str(out), "SOURCE_DATE_EPOCH": "0"}
    cp = subprocess.run([sys.executable, str(ROOT / "scripts" / "demo.py"), "--no-report"], capture_output=True,
                        text=True, cwd=ROOT, env=env)
    if cp.returncode != 0:
        raise SystemExit(f"scripts/demo.py failed (exit {cp.returncode}):\n{cp.stderr.strip()}")
    lines = cp.stdout.splitlines()
    start = next((k for k, line in enumerate(lines) if line.startswith(FIRST_TITLE)), None)
    if start is None:
        raise SystemExit(f"scripts/demo.py printed no table:\n{cp.stdout}")
    end = next(k for k in range(start, len(lines) + 1) if k == len(lines) or lines[k].startswith("outputs: "))
    block = "\n".join(lines[start:end]).strip("\n")
    return block.replace(str(out), "out/demo")


def _indented(tables: str) -> str:
    """The tables as the README's code block: indented 4 spaces, a blank line around."""
    body = "\n".join(("    " + line) if line else "" for line in tables.splitlines())
    return f"\n{body}\n"


def rewrite(text: str, tables: str) -> str:
    """``text`` with the block between the markers replaced by ``tables`` (indented 4 spaces)."""
    return replace_block(text, BEGIN, END, _indented(tables), README)


def main(argv: list[str]) -> int:
    check = "--check" in argv
    with tempfile.TemporaryDirectory(prefix="bgfdi-demo-table-") as tmp:
        tables = demo_tables(Path(tmp))
    code = update(README, BEGIN, END, _indented(tables), check=check,
                  what="the demo tables (from a run of scripts/demo.py)")
    if not check:
        print(tables)
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

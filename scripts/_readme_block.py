"""The generated blocks of the README files: the text between two HTML-comment markers is replaced
by a script's output (written, or only compared with ``--check``), so quoted numbers cannot drift.

Used by ``scripts/demo_table.py``, ``scripts/sample_logs_table.py`` and ``scripts/field_campaign.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path


def replace_block(text: str, begin: str, end: str, body: str, where: Path | str) -> str:
    """``text`` with what lies between the ``begin`` and ``end`` markers replaced by ``body``
    (one newline after ``begin`` and before ``end``); exits naming ``where`` when a marker is missing."""
    head, sep, rest = text.partition(begin)
    _, sep2, tail = rest.partition(end)
    if not sep or not sep2:
        raise SystemExit(f"{where}: the {begin} … {end} markers are missing")
    return f"{head}{begin}\n{body}\n{end}{tail}"


def update(path: Path, begin: str, end: str, body: str, *, check: bool, what: str, write: bool = True) -> int:
    """Write ``body`` into ``path``'s block (when ``write``), or with ``check`` only compare: exit
    status 1 (and a message on stderr naming ``what``) when the file's block differs, else 0."""
    old = path.read_text(encoding="utf-8")
    new = replace_block(old, begin, end, body, path)
    if check:
        if new != old:
            print(f"{path}: {what} differs from this run:\n{body}", file=sys.stderr)
            return 1
        return 0
    if write and new != old:
        path.write_text(new, encoding="utf-8")
    return 0

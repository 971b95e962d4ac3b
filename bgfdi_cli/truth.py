"""Ground-truth files: which fault is active when, written beside simulated and injected logs.

For a log ``runs/r1.csv.gz`` the ground truth is ``runs/r1.truth.json``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from bgfdi_cli._atomic import atomic_open
from bgfdi_cli.errors import LogError

_LOG_SUFFIXES = (".csv.gz", ".csv.zst", ".csv", ".mcap")


def log_stem(path: str | Path) -> str:
    """File name of a log without its format suffix (``r1.csv.gz`` → ``r1``)."""
    name = Path(path).name
    for suf in _LOG_SUFFIXES:
        if name.lower().endswith(suf):
            return name[: -len(suf)]
    return Path(name).stem


def truth_path(log_path: str | Path) -> Path:
    """Where the ground truth of ``log_path`` lives."""
    p = Path(log_path)
    return p.with_name(log_stem(p) + ".truth.json")


def write_truth(log_path: str | Path, doc: dict[str, Any]) -> Path:
    """Write the ground truth of ``log_path`` atomically (sorted keys, stable formatting)."""
    out = truth_path(log_path)
    with atomic_open(out, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=2, sort_keys=True, allow_nan=False)
        fh.write("\n")
    return out


def read_truth(log_path: str | Path) -> dict[str, Any] | None:
    """The ground truth beside ``log_path``, or None when there is none."""
    p = truth_path(log_path)
    if not p.exists():
        return None
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise LogError(f"ground truth is not valid JSON: {exc}", p) from None

"""Command-line inputs: files, folders and glob patterns expanded to a list of logs."""

from __future__ import annotations

import glob
import os
from collections.abc import Iterable
from pathlib import Path

from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._formats import FORMATS

_MAGIC = ("*", "?", "[")


def _is_log(name: str) -> bool:
    low = name.lower()
    return not low.startswith(".") and any(low.endswith("." + f) for f in FORMATS)


def expand_inputs(paths: Iterable[str | os.PathLike[str]]) -> tuple[str, ...]:
    """The logs named by ``paths``, in order, each once.

    A folder stands for every file directly in it whose name has a recognised suffix
    (:data:`~bgfdi_cli.logs.FORMATS`; hidden files left out), sorted by name; a pattern with
    ``*``, ``?`` or ``[…]`` that is not itself a file stands for the matching files with a recognised
    suffix (and the logs of matching folders), sorted; anything else is passed on as it is (a
    missing file is the reader's error, naming it).

    Raises
    ------
    LogError
        A folder that holds no log, or a pattern that matches none (named, with the suffixes).
    """
    out: list[str] = []
    seen: set[str] = set()

    def add(p: str) -> None:
        if p not in seen:
            seen.add(p)
            out.append(p)

    def folder(d: Path) -> list[str]:
        return sorted(str(f) for f in d.iterdir() if f.is_file() and _is_log(f.name))

    suffixes = ", ".join("." + f for f in FORMATS)
    for raw in paths:
        p = os.fspath(raw)
        if Path(p).is_dir():
            found = folder(Path(p))
            if not found:
                raise LogError(f"the folder holds no log (no file ending in {suffixes})", p)
            for f in found:
                add(f)
        elif any(c in p for c in _MAGIC) and not Path(p).exists():
            found = []
            for m in sorted(glob.glob(p)):  # noqa: PTH207 - a pattern with folders in it, as a shell expands it
                if Path(m).is_dir():
                    found += folder(Path(m))
                elif _is_log(Path(m).name):
                    found.append(m)
            if not found:
                raise LogError(f"no log matches the pattern (files ending in {suffixes})", p)
            for f in found:
                add(f)
        else:
            add(p)
    return tuple(out)

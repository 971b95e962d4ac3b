"""Guards shared by the commands: an output must never be one of the command's own inputs."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from bgfdi_cli.errors import BgfdiError

PathArg = str | os.PathLike[str] | None


def same_file(a: PathArg, b: PathArg) -> bool:
    """``a`` and ``b`` name one file: ``samefile`` (device and inode) when both exist (hard links, symlinks,
    ``..``), otherwise equal resolved paths; False when either is None."""
    if a is None or b is None:
        return False
    pa, pb = Path(a), Path(b)
    try:
        if pa.exists() and pb.exists():
            return pa.samefile(pb)
    except OSError:
        pass
    try:
        return pa.resolve() == pb.resolve()
    except (OSError, RuntimeError):
        return pa.absolute() == pb.absolute()


def refuse_overwrite(outputs: Iterable[PathArg], inputs: Iterable[PathArg],
                     error: type[BgfdiError] = BgfdiError) -> None:
    """Raise ``error`` (exit 2) when a file the command is about to write is one it reads, or
    when two of its outputs are the same file.

    Parameters
    ----------
    outputs : the files the command writes (``None`` entries are skipped)
    inputs : the files it reads (``None`` entries are skipped)
    error : the :class:`BgfdiError` subclass to raise

    The message is one line naming both files, e.g.
    ``lift.csv.gz: the output would overwrite the input lift.csv.gz (-o)``; the error's path is
    the output. Call it before reading or writing anything.
    """
    outs = [Path(p) for p in outputs if p is not None]
    ins = [Path(p) for p in inputs if p is not None]
    for k, out in enumerate(outs):
        for inp in ins:
            if same_file(out, inp):
                raise error(f"the output would overwrite the input {inp}; choose another output", out)
        for other in outs[:k]:
            if same_file(out, other):
                raise error(f"two outputs are the same file ({other} and {out}); choose another name", out)

"""Guards shared by the commands' outputs: an output is never one of the command's own inputs
(:func:`refuse_overwrite`), a failed run leaves no new file and restores the old ones
(:func:`restore_on_failure`). Write errors name the output file and a full disk is ``ENOSPC``
on it in :func:`bgfdi_cli._atomic.atomic_path`, which every output goes through."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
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


@contextlib.contextmanager
def restore_on_failure(paths: Iterable[PathArg]) -> Iterator[None]:
    """Around a command's writing of several files ``paths``: on any failure inside the block
    (an error, Ctrl-C), each file that existed before is put back as it was (from a hard-link
    backup beside it, or a copy where links are not supported) and each file the block created
    is removed — a failed run leaves no new output and never replaces an existing one. The
    backups are removed in every case. ``None`` entries are skipped.

    The block must replace the files (atomic rename, as :func:`bgfdi_cli._atomic.atomic_path`
    does), not write into them: a hard-link backup shares the old file's bytes."""
    targets = [Path(p) for p in paths if p is not None]
    backups: dict[Path, Path] = {}
    for p in targets:
        try:
            exists = p.is_file()
        except OSError as exc:  # e.g. a name too long to exist: say so about that file
            _drop(backups)
            raise OSError(exc.errno, exc.strerror, str(p)) from None
        if not exists:
            continue
        try:
            fd, b = tempfile.mkstemp(prefix=".bgfdi-", suffix=".bak", dir=p.parent)  # short: long names work
            os.close(fd)
            bak = Path(b)
            bak.unlink()
            try:
                bak.hardlink_to(p)
            except OSError:
                shutil.copy2(p, bak)
        except OSError as exc:
            _drop(backups)
            raise BgfdiError(f"cannot keep a backup of the existing output: {exc.strerror or exc}", p) from None
        backups[p] = bak
    try:
        yield
    except BaseException:
        for p in targets:
            with contextlib.suppress(OSError):
                if p in backups:
                    # the backup back in place; when the output was never replaced the backup is
                    # a second link of that same file, which rename leaves in place (POSIX):
                    # finally removes it then
                    backups[p].replace(p)
                else:
                    p.unlink(missing_ok=True)
        raise
    finally:
        _drop(backups)


def _drop(backups: dict[Path, Path]) -> None:
    for bak in backups.values():
        with contextlib.suppress(OSError):
            bak.unlink(missing_ok=True)

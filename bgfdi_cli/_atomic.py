"""Atomic file output: write to a temporary file in the destination folder, then rename."""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from bgfdi_cli.errors import BgfdiError, find_in_chain

#: prefix of every temporary name bgfdi creates in a destination folder (files and folders); the
#: CLI frame reports an error on such a name as an error on its folder
TEMP_PREFIX = ".bgfdi-"

_FULL = (errno.ENOSPC, errno.EDQUOT)


def _temp_name() -> str:
    """``.bgfdi-XXXXXXXX.tmp``: short and of fixed length, so any legal destination name works."""
    return f"{TEMP_PREFIX}{secrets.token_hex(4)}.tmp"


def _about(exc: OSError, names: set[str]) -> bool:
    """Whether ``exc`` names no file or one of ``names`` (the temporary file)."""
    return exc.filename is None or os.fsdecode(exc.filename) in names


def _on_destination(exc: OSError, dest: Path) -> OSError:
    """The same error, naming the destination the user asked for instead of the temporary file."""
    new = OSError(exc.errno, exc.strerror or str(exc), str(dest))  # the errno's subclass
    new.__cause__ = exc
    return new


def _disk_full(tmp: Path) -> int | None:
    """ENOSPC/EDQUOT when the file system of ``tmp`` (still ours) cannot take 1 MiB more, else None.

    Writers that compress (zlib in matplotlib's PDF backend) report a failed write as their own
    error (``Error -2 while flushing``); the file system is asked directly."""
    try:
        with open(tmp, "ab") as fh:  # noqa: PTH123
            block = bytes(1 << 16)
            for _ in range(16):
                fh.write(block)
                fh.flush()
    except OSError as exc:
        return exc.errno if exc.errno in _FULL else None
    return None


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    On any exception the temporary file is removed and ``path`` is left untouched. A file-system
    error on the temporary file (or naming no file) is re-raised as an ``OSError`` naming ``path``;
    a writer failing on a full file system in its own words is re-raised as ``ENOSPC`` on ``path``.
    """
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(100):  # a name already taken (1 in 4 billion): draw again
        tmp_path = dest.parent / _temp_name()
        try:
            fd = os.open(tmp_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            break
        except FileExistsError:
            continue
        except OSError as exc:
            raise _on_destination(exc, dest) from exc
    else:
        raise FileExistsError(errno.EEXIST, "no free temporary name", str(dest.parent))
    names = {str(tmp_path)}
    os.close(fd)
    try:
        yield tmp_path
        tmp_path.chmod(0o644)
        tmp_path.replace(dest)
    except OSError as exc:
        _remove(tmp_path)
        if _about(exc, names):
            raise _on_destination(exc, dest) from exc
        raise
    except Exception as exc:
        cause = _oserror_in_chain(exc, names)
        full = None if cause is not None or isinstance(exc, BgfdiError) else _disk_full(tmp_path)
        _remove(tmp_path)
        if cause is not None:
            raise _on_destination(cause, dest) from exc
        if full is not None:
            raise OSError(full, os.strerror(full), str(dest)) from exc
        raise
    except BaseException:
        _remove(tmp_path)
        raise


def _remove(tmp: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        tmp.unlink()


def _oserror_in_chain(exc: BaseException, names: set[str]) -> OSError | None:
    """An ``OSError`` about the temporary file (or no file) in the cause/context chain of ``exc``."""
    found = find_in_chain(exc, lambda e: isinstance(e, OSError) and _about(e, names))
    return found if isinstance(found, OSError) else None


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", **kwargs: object) -> Iterator[IO]:
    """Open a temporary file for writing; rename it onto ``path`` when the block succeeds."""
    with atomic_path(path) as tmp, open(tmp, mode, **kwargs) as fh:  # noqa: PTH123
        yield fh


def sha256_file(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 digest of a file's bytes."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:  # noqa: PTH123
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()

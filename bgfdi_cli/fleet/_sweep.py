"""What a worker killed outright leaves in an output folder: its staging folder, removed here.

A log's outputs are written into a staging folder ``.bgfdi-*`` inside the log's output folder and
renamed into place together (:func:`bgfdi_cli._atomic.staging_folder`). A worker process that is
killed (SIGKILL, the out-of-memory killer, a lost machine) runs no cleanup: its staging folder
stays, and so does the output folder it created for it. The command that submitted the log calls
:func:`sweep` once no job of its own can still be writing.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path

from bgfdi_cli._atomic import TEMP_PREFIX
from bgfdi_cli._guards import LOCK_NAME, folder_lock
from bgfdi_cli.errors import BgfdiError


def _leftovers(folder: Path) -> list[Path]:
    """The staging folders and temporary files of bgfdi directly inside ``folder``."""
    found = []
    with contextlib.suppress(OSError), os.scandir(folder) as it:
        for entry in it:
            if not entry.name.startswith(TEMP_PREFIX) or entry.name == LOCK_NAME:
                continue
            if entry.is_dir(follow_symlinks=False) or entry.name.endswith(".tmp"):
                found.append(Path(entry.path))
    return found


def _remove(paths: list[Path]) -> None:
    for p in paths:
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                p.unlink()


def sweep(folder: str | os.PathLike[str], *, fresh: bool, held: bool) -> bool:
    """Remove the staging folders and temporary files (``.bgfdi-*``) left in ``folder``.

    ``held``: the caller holds ``folder``'s lock (:func:`bgfdi_cli._guards.folder_lock`); else the
    lock is taken for the sweep, and a folder another bgfdi is writing into is left alone.
    ``fresh``: the folder did not exist before the command; it is removed when nothing else is in it.
    Returns whether ``folder`` still exists.
    """
    out = Path(folder)
    if not out.is_dir():
        return False
    if held:
        _remove(_leftovers(out))
    else:
        try:
            with folder_lock(out):
                _remove(_leftovers(out))
        except BgfdiError:  # another bgfdi writes there now: its temporary files are its own
            return True
    if fresh:
        with contextlib.suppress(OSError):
            out.rmdir()
    return out.is_dir()

"""Columns of a long diagnosis on disk: written block by block, read back as memory maps.

A streamed diagnosis (:mod:`._stream`) keeps the residuals, thresholds, masks and the log's
signals in files of one folder (removed with it): each column contiguous, in the layout of the
whole-log arrays (``r[:, k, w]`` and ``log.current[:, w]`` contiguous), so that a reader of one
column or of a window of rows (the ranking's windows, the writers' row groups, the report's plots)
touches only those pages. Blocks are written with ``os.pwrite`` (the page cache, not the
process's memory); :func:`release` drops the pages a reader has touched from the process's
resident set (they stay in the page cache).
"""

from __future__ import annotations

import mmap
import os
from pathlib import Path

import numpy as np


def _pwrite(fd: int, data: bytes, off: int) -> int:
    """``os.pwrite`` (seek and write where the platform has none, e.g. Windows)."""
    if hasattr(os, "pwrite"):
        return os.pwrite(fd, data, off)
    os.lseek(fd, off, os.SEEK_SET)
    return os.write(fd, data)


class Spill:
    """Arrays of ``n`` rows on disk, each made of ``cols`` contiguous columns.

    folder : where the files go (created; the caller removes it).
    """

    def __init__(self, folder: str | os.PathLike[str], n: int) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.n = n
        self._fd: dict[str, tuple[int, int, np.dtype]] = {}  # name → (fd, columns, dtype)

    def create(self, name: str, cols: int, dtype: type = np.float64) -> None:
        """A new array of ``cols`` columns of ``n`` rows, filled by :meth:`write`."""
        dt = np.dtype(dtype)
        fd = os.open(self.folder / f"{name}.bin", os.O_RDWR | os.O_CREAT | os.O_TRUNC | getattr(os, "O_BINARY", 0),
                     0o600)
        os.ftruncate(fd, max(1, cols * self.n * dt.itemsize))
        self._fd[name] = (fd, cols, dt)

    def write(self, name: str, lo: int, block: np.ndarray) -> None:
        """Rows [lo, lo + len(block)) of every column: ``block`` shape (m, cols) or (m,)."""
        fd, cols, dt = self._fd[name]
        b = np.asarray(block, dtype=dt).reshape(block.shape[0], cols)
        for c in range(cols):
            data = np.ascontiguousarray(b[:, c]).tobytes()
            off = (c * self.n + lo) * dt.itemsize
            while data:
                k = _pwrite(fd, data, off)
                data, off = data[k:], off + k

    def open(self, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
        """The array, read-only, as a memory map: shape (n,) for one column, (n, cols) or ``shape``
        = (n, a, b) with cols = a·b (column c = a-index · b + b-index)."""
        fd, cols, dt = self._fd[name]
        mm = np.memmap(self.folder / f"{name}.bin", dtype=dt, mode="r", shape=(cols, self.n))
        if shape is None:
            return mm[0] if cols == 1 else mm.T
        return mm.reshape(*shape[1:], self.n).transpose(len(shape) - 1, *range(len(shape) - 1))

    def close(self) -> None:
        """Close the files (the maps stay readable)."""
        for fd, _, _ in self._fd.values():
            os.close(fd)
        self._fd = {name: (-1, c, d) for name, (_, c, d) in self._fd.items()}


def release(*arrays: object) -> None:
    """Drop the pages of the memory maps behind ``arrays`` from the resident set (no-op for
    ordinary arrays)."""
    for a in arrays:
        base = a
        while base is not None and not isinstance(base, np.memmap):
            base = getattr(base, "base", None)
        mm = getattr(base, "_mmap", None)
        if isinstance(mm, mmap.mmap) and hasattr(mm, "madvise"):
            mm.madvise(mmap.MADV_DONTNEED)


def _libc_trim():  # noqa: ANN202 - the C function, or None
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        return libc.malloc_trim
    except (OSError, AttributeError):  # not glibc
        return None


_TRIM = _libc_trim()


def trim_heap() -> None:
    """Give the free memory of the C heap back to the system (glibc's ``malloc_trim(0)``; no-op
    elsewhere). A long log read in blocks frees each block's arrays while a few small ones (a
    batch's time stamps) stay: without this the freed pages between them stay resident."""
    if _TRIM is not None:
        _TRIM(0)

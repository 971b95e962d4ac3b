"""Process-wide memory settings for bgfdi's own processes (the CLI calls this once)."""

from __future__ import annotations


def no_hugepage_advice() -> None:
    """Stop numpy from asking for transparent huge pages for its large arrays (process-wide).

    With THP in ``madvise`` mode, every first touch of a freshly mapped 2 MiB region can stall in
    the kernel's direct compaction. Measured here: the first ``identify`` on a 10-min 500 Hz lift log
    6.6 s → 0.93 s; ~0.5 s of system time in the residual engine on a 10⁶-row log. Results do not
    depend on it. With a numpy that lacks the switch nothing happens. Only the CLI (which owns its
    process) and the benchmarks call it; the library never changes process state by itself.
    """
    try:
        from numpy._core import multiarray
    except ImportError:  # numpy < 2
        try:
            from numpy.core import multiarray
        except ImportError:
            return
    setter = getattr(multiarray, "_set_madvise_hugepage", None)
    if setter is not None:
        setter(False)


def arrow_system_pool() -> None:
    """Have pyarrow allocate with the C library's malloc instead of its bundled mimalloc.

    Measured on a 1,000,001-row, 22-column CSV in a fresh process: the first ``read_csv`` took
    3.1 s (4.7 s of system time: mimalloc's fresh arenas fault page by page) against 0.51 s with
    the system pool; later reads in the same process are alike (~0.45 s). bgfdi processes are
    short-lived and read one big file first, so the first read is what counts. Only takes effect
    before pyarrow is imported; a pool chosen by the user (``ARROW_DEFAULT_MEMORY_POOL``) is kept.
    """
    import os
    import sys

    if "pyarrow" not in sys.modules:
        os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", "system")


def single_thread_blas() -> None:
    """Keep OpenBLAS (numpy's and scipy's) to one thread in bgfdi's own processes.

    bgfdi's hot paths are compiled kernels and elementwise numpy, not BLAS; its BLAS calls are
    small solves and Gram products of a few columns. OpenBLAS still starts a thread per core when
    numpy (and again when scipy.linalg, which numba's start-up imports) is loaded, and those
    threads spin: measured on 2 cores, numpy + numba start-up 0.66 → 0.49 s of CPU (wall
    unchanged), ~0.15 s of CPU that the log's reading and the residual engine then have for
    themselves. Checked: every command's outputs are the same with 1 and 2 threads (the BLAS calls
    bgfdi makes split no reduction between threads; a threaded ``psi.T @ y`` over 300k+ rows would
    differ at ~1e-14 relative, so one thread is also the more reproducible setting). Only takes
    effect before numpy is imported (not for ``bgfdi fsm``, whose module loads numpy first; it does
    no BLAS work); a thread count chosen by the user (``OPENBLAS_NUM_THREADS``,
    ``GOTO_NUM_THREADS``, ``OMP_NUM_THREADS``) is kept.
    """
    import os
    import sys

    chosen = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")
    if "numpy" not in sys.modules and not any(k in os.environ for k in chosen):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


def release_free_heap() -> None:
    """Give the C heap's free pages back to the system (glibc's ``malloc_trim``; elsewhere nothing).

    Not a setting: nothing is allocated differently afterwards. Freed buffers of a large read
    (pyarrow's table on the system pool) otherwise stay resident, and so do the per-thread arenas'
    freed blocks. Measured before identifying a 3,000,001-row lift log in blocks: resident 1224 MiB
    after ``read_log`` (the log's arrays are 390 MiB of it) → 639 MiB, and the identification's
    peak 1406 → 844 MiB. Takes a few milliseconds.
    """
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    if name is None:
        return
    try:
        trim = ctypes.CDLL(name).malloc_trim
    except (OSError, AttributeError):  # not glibc
        return
    trim(0)

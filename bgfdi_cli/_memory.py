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

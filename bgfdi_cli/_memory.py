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

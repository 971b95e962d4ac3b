"""Timing helper shared by the benchmark modules."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_of(fn: Callable[[], object], repeat: int = 3) -> float:
    """Best wall time of ``repeat`` calls of ``fn`` [s]."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def pyarrow_read_time(path: object, repeat: int = 5) -> float:
    """The reference of every speed ratio: ``pyarrow.csv.read_csv(path)`` in steady state [s].

    Two untimed reads first, then the best of ``repeat``, with pyarrow's own default allocator
    (mimalloc) whatever pool this process uses (bench.py gives bgfdi's code the system pool, as
    the ``bgfdi`` command does): mimalloc makes the first reads of a process 2-7x slower (fresh
    arenas fault page by page), which would flatter every ratio, but once warm it is the fastest
    (here 0.404 s against 0.415 s system, 0.420 s jemalloc on the 1M-row log), so the reference is
    the smallest reading time and the ratios are conservative.
    """
    import pyarrow as pa
    import pyarrow.csv as pacsv

    try:
        pool = pa.mimalloc_memory_pool()
    except NotImplementedError:  # a pyarrow built without mimalloc
        pool = pa.default_memory_pool()
    for _ in range(2):
        pacsv.read_csv(path, memory_pool=pool)
    return best_of(lambda: pacsv.read_csv(path, memory_pool=pool), repeat)

"""The logs in this process, one after the other, or on local worker processes (``-j N``)."""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import TimeoutError as FuturesTimeout
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from bgfdi_cli import cancel

T = TypeVar("T")

#: a progress wrapper: (items, their number) → the same items, one at a time (the CLI's bar)
Track = Callable[[Sequence[Any], int], Iterable[Any]]

#: the time one wait for a worker's result lasts before the runner looks for a cancellation [s]
POLL_S = 0.05


def plain(items: Sequence[T], length: int) -> Iterator[T]:
    """No progress bar: the items, each after a cancellation checkpoint."""
    for item in items:
        cancel.checkpoint()
        yield item


def warm_once(fn: Callable[[], None]) -> Callable[[], None]:
    """``fn`` (a warm-up: imports, compiled kernels) made to run once per process.

    A worker process (a ``-j`` pool's or a Dask worker) keeps what the first log loaded: the
    later logs call the wrapper and return at once. A call that raised is tried again next time.
    A process forked after the warm-up inherits the loaded state and the record of it."""
    return functools.cache(fn)


def _worker_init(flag: cancel.SharedFlag) -> None:
    """Pool worker: follow the command's cancellation (a signal to either stops both at their
    next checkpoint) and record SIGINT/SIGTERM instead of dying of them, so the log at hand stops
    at a safe point, its temporary files are removed, and every log queued after it is skipped."""
    cancel.follow(flag)


def run_local(job: Callable[..., T], args: Sequence[tuple[Any, ...]], jobs: int = 1,
              track: Track = plain) -> list[T]:
    """``job(*a)`` for each ``a`` of ``args``, results in that order.

    ``jobs`` > 1 (and more than one log): on min(``jobs``, len(``args``)) worker processes, which
    live for the whole call, so each loads its imports and compiled kernels once. A cancellation
    (a signal here or in a worker) reaches every worker through a shared flag: each stops its log
    at its next checkpoint and skips the logs queued to it; this process waits for them (their
    temporary files are their own to remove), then raises the interrupt. Otherwise the jobs run
    here, one after the other. ``track`` wraps the iteration (a progress bar)."""
    if jobs <= 1 or len(args) <= 1:
        return [job(*a) for a in track(args, len(args))]
    results: list[T] = []
    flag = cancel.share()
    pool = ProcessPoolExecutor(max_workers=min(jobs, len(args)), initializer=_worker_init, initargs=(flag,))
    try:
        futures = [pool.submit(job, *a) for a in args]
        for f in track(futures, len(futures)):
            while True:
                try:
                    results.append(f.result(timeout=POLL_S))
                    break
                except FuturesTimeout:
                    cancel.checkpoint()
    except KeyboardInterrupt as exc:  # here, or a worker's (its own signal) passed on by its future
        cancel.request(cancel.signal_of(exc))  # the other workers stop too
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    except BrokenProcessPool:  # a worker ended at once: its second signal
        signum = cancel.requested()
        if signum is None:
            raise
        pool.shutdown(wait=True, cancel_futures=True)
        raise cancel.interrupt(signum) from None
    finally:
        pool.shutdown(wait=True)
        cancel.unshare()
    return results

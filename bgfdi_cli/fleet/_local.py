"""The logs in this process, one after the other, or on local worker processes (``-j N``)."""

from __future__ import annotations

import functools
import multiprocessing
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import TimeoutError as FuturesTimeout
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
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


@dataclass(frozen=True)
class Lost:
    """A log no worker brought back a result for: ``reason``, phrased for the user."""

    reason: str


def run_local(job: Callable[..., T], args: Sequence[tuple[Any, ...]], jobs: int = 1,
              track: Track = plain, warm: Callable[[], None] | None = None) -> list[T | Lost]:
    """``job(*a)`` for each ``a`` of ``args``, results in that order.

    ``jobs`` > 1 (and more than one log): on min(``jobs``, len(``args``)) worker processes, which
    live for the whole call, so each loads its imports and compiled kernels once. A cancellation
    (a signal here or in a worker) reaches every worker through a shared flag: each stops its log
    at its next checkpoint and skips the logs queued to it; this process waits for them (their
    temporary files are their own to remove), then raises the interrupt. A worker that dies
    without a signal (killed, out of memory) breaks the pool: the logs without a result are run
    once more on a new pool, and those it cannot bring back either are :class:`Lost`. Otherwise
    the jobs run here, one after the other. ``track`` wraps the iteration (a progress bar).

    ``warm`` (imports, compiled kernels; made idempotent with :func:`warm_once`) runs here before
    the workers are forked, where processes start by ``fork``: they inherit what it loaded
    (shared copy-on-write pages) instead of each loading it with its first log."""
    if jobs <= 1 or len(args) <= 1:
        return [job(*a) for a in track(args, len(args))]
    if warm is not None and multiprocessing.get_start_method() == "fork":
        warm()
    results: dict[int, T | Lost] = {}
    pending = list(range(len(args)))
    for attempt in range(2):
        pending = _pool(job, args, pending, jobs, results, track if attempt == 0 else plain)
        if not pending:
            break
    for k in pending:
        results[k] = Lost("the worker process diagnosing it died (twice); not diagnosed")
    return [results[k] for k in range(len(args))]


def _pool(job: Callable[..., T], args: Sequence[tuple[Any, ...]], todo: list[int], jobs: int,
          results: dict[int, T | Lost], track: Track) -> list[int]:
    """The jobs ``todo`` (indices into ``args``) on one pool, results into ``results``; returns the
    indices left without a result when a worker died (none when the pool ended normally)."""
    flag = cancel.share()
    pool = ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=multiprocessing.get_context(),
                               initializer=_worker_init, initargs=(flag,))
    futures = {}
    try:
        futures = {k: pool.submit(job, *args[k]) for k in todo}
        for k in track(todo, len(todo)):
            while True:
                try:
                    results[k] = futures[k].result(timeout=POLL_S)
                    break
                except FuturesTimeout:
                    cancel.checkpoint()
    except KeyboardInterrupt as exc:  # here, or a worker's (its own signal) passed on by its future
        cancel.request(cancel.signal_of(exc))  # the other workers stop too
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    except BrokenProcessPool:  # a worker ended at once: its second signal, or killed
        signum = cancel.requested()
        pool.shutdown(wait=True, cancel_futures=True)
        if signum is not None:
            raise cancel.interrupt(signum) from None
        for k, f in futures.items():  # the logs that finished before the pool broke keep their result
            if k not in results and f.done() and not f.cancelled() and f.exception() is None:
                results[k] = f.result()
        return [k for k in todo if k not in results]
    finally:
        pool.shutdown(wait=True)
        cancel.unshare()
    return []

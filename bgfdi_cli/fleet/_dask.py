"""The logs on a Dask cluster: one task per log, submitted to a ``distributed`` scheduler.

The workers run the same job as the local pool, on paths they can see (a shared file system):
each task reads its log and writes its output folder itself, through the staging folder, so a
worker that dies mid-log leaves nothing but that staging folder (removed by :func:`~bgfdi_cli.fleet.sweep`).
The scheduler moves a task whose worker died to another worker, up to its ``allowed-failures``
(``distributed.scheduler.allowed-failures``, 3 by default); a log whose every attempt died comes
back as :class:`Lost`, and so does one the cluster could not run (e.g. bgfdi missing on a worker).
``distributed`` is imported when :func:`run_dask` is called, never by a plain run.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

from bgfdi_cli import cancel
from bgfdi_cli.errors import BgfdiError
from bgfdi_cli.fleet._local import POLL_S, Lost, Track, plain

T = TypeVar("T")


def _client(address: str) -> Any:
    """A client of the scheduler at ``address`` (``tcp://host:8786``, ``host:8786``, or the JSON
    file ``dask scheduler --scheduler-file`` writes). Unreachable: :class:`BgfdiError` naming it."""
    try:
        from distributed import Client
    except ImportError as exc:
        raise BgfdiError(f"--dask needs the 'distributed' package ({exc})", address) from None
    by_file = address.endswith(".json") and Path(address).is_file()
    try:
        if by_file:
            return Client(scheduler_file=address, set_as_default=False)
        return Client(address, set_as_default=False)
    except (OSError, ValueError) as exc:  # refused, timed out, not an address
        raise BgfdiError(f"cannot reach the Dask scheduler: {exc}", address) from None


def _outcome(future: Any, ended: threading.Event, killed: type[BaseException]) -> Any:
    """The task's result, or :class:`Lost`: waits for the task to end (``ended``, set by the
    future's callback) in slices of :data:`POLL_S`, stopping at a requested cancellation between
    them, then fetches its result (no time limit: on a loaded machine that round trip alone can
    outlast a slice)."""
    while not ended.wait(POLL_S):
        cancel.checkpoint()
    try:
        return future.result()
    except killed as exc:
        n = getattr(exc, "allowed_failures", None)
        times = f"{n + 1} times" if isinstance(n, int) else "on every attempt"
        return Lost(f"the Dask workers diagnosing it died {times}; not diagnosed")
    except Exception:  # the task could not run there (unpicklable, bgfdi missing, cancelled)
        return _failed(future)


def _failed(future: Any) -> Lost:
    exc = future.exception() if future.status == "error" else None
    if exc is None:
        return Lost(f"the Dask cluster ended its task ({future.status})")
    return Lost(f"on the Dask cluster: {type(exc).__name__}: {exc}")


def version() -> str:
    """On a worker: the bgfdi it runs (its version)."""
    from bgfdi_cli import __version__

    return __version__


def _check_workers(client: Any, address: str) -> None:
    """Refuse a cluster whose workers cannot run bgfdi or run another version of it (its outputs
    would then differ from this version's, ``summary.json`` names the tool): :class:`BgfdiError`
    naming the workers. Workers that join later are not checked."""
    from bgfdi_cli import __version__

    found = client.run(version, on_error="return")
    other = {w: v for w, v in found.items() if v != __version__}
    if not other:
        return
    w, v = sorted(other.items())[0]
    what = (f"cannot run bgfdi ({type(v).__name__}: {v})" if isinstance(v, BaseException)
            else f"runs bgfdi {v}, this command {__version__}")
    more = f" (and {len(other) - 1} more)" if len(other) > 1 else ""
    raise BgfdiError(f"the Dask worker {w}{more} {what}; install the same bgfdi on every worker", address)


def running(token: str, dask_worker: Any) -> list[str]:
    """On a worker (``Client.run`` passes it): the keys of the tasks of the command ``token`` it
    is executing, those cancelled while they run included."""
    state = dask_worker.state
    return [str(ts.key) for ts in state.executing | state.long_running if str(ts.key).endswith(f"-{token}")]


def _wait_running(client: Any, token: str) -> None:
    """Until no worker executes a task of ``token`` (or the workers cannot be asked)."""
    while True:
        try:
            busy = client.run(running, token)
        except Exception:  # the scheduler or a worker is gone: nothing more to wait for
            return
        if not any(busy.values()):
            return
        time.sleep(POLL_S)


def run_dask(job: Callable[..., T], args: Sequence[tuple[Any, ...]], address: str,
             track: Track = plain) -> list[T | Lost]:
    """``job(*a)`` for each ``a`` of ``args`` as tasks of the Dask scheduler at ``address``;
    the results (or :class:`Lost`) in the order of ``args``.

    Every task is submitted at once (``pure=False``: each runs, none is taken from a cache) under
    the key ``bgfdi-diagnose-<k>-<token>`` (``k`` the log's index). On an interrupt every task is
    cancelled, and this call waits until no worker still runs one of them (distributed does not
    stop a running task: the log at hand is finished, its outputs whole), then raises the
    interrupt; a second signal ends the process at once, as always, and those logs then finish on
    their workers after it. ``track`` wraps the iteration (a progress bar)."""
    from distributed.scheduler import KilledWorker

    client = _client(address)
    try:
        _check_workers(client, address)
        token = secrets.token_hex(4)
        futures = [client.submit(job, *a, key=f"bgfdi-diagnose-{k}-{token}", pure=False)
                   for k, a in enumerate(args)]
        ended = [threading.Event() for _ in futures]
        for f, e in zip(futures, ended, strict=True):
            f.add_done_callback(lambda _f, e=e: e.set())
        try:
            return [_outcome(f, ended[k], KilledWorker) for k, f in enumerate(track(futures, len(futures)))]
        except KeyboardInterrupt:
            client.cancel(futures)
            _wait_running(client, token)
            raise
    finally:
        client.close()

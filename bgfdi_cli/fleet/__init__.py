"""Many logs, one job each: in this process, on local worker processes (``-j``) or on a Dask cluster.

Orchestration only, no computation: the caller passes the job (a picklable module-level function,
``job(*args) -> result``) and one argument tuple per log; every runner returns the results in the
order of the tuples, so the command's lines and JSON do not depend on where the logs ran.

* :func:`run_local` — in this process (one job at a time) or on ``jobs`` worker processes that
  follow this process's cancellation (:mod:`bgfdi_cli.cancel`); the logs of a worker that died
  are run once more, then come back as a :class:`Lost`;
* :func:`run_dask` — one task per log on a ``distributed`` scheduler (imported only when called);
  a log whose workers died on every attempt comes back as a :class:`Lost`;
* :func:`sweep` — the staging folders that a worker killed outright left in an output folder;
* :func:`warm_once` — a per-process warm-up (compiled kernels, imports) done once per worker.

Names are imported on first use (PEP 562), so that a plain run never imports ``distributed``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bgfdi_cli._lazy import lazy_attributes

_WHERE = {
    "Lost": "_local",
    "run_dask": "_dask",
    "run_local": "_local",
    "warm_once": "_local",
    "sweep": "_sweep",
}

if TYPE_CHECKING:
    from bgfdi_cli.fleet._dask import run_dask
    from bgfdi_cli.fleet._local import Lost, run_local, warm_once
    from bgfdi_cli.fleet._sweep import sweep


__getattr__, __dir__ = lazy_attributes(__name__, _WHERE, globals())


__all__ = ["Lost", "run_dask", "run_local", "sweep", "warm_once"]

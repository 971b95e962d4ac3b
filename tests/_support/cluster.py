"""A distributed LocalCluster on 127.0.0.1 for the Dask tests: two worker processes of one thread
each (the engine runs its wheels on threads already), no dashboard, single-threaded BLAS."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: the attempts the test clusters allow a task whose workers die: one retry
ALLOWED_FAILURES = 1


@contextmanager
def local_cluster(allowed_failures: int) -> Iterator[Any]:
    """The cluster, its scheduler retrying a task whose workers die ``allowed_failures`` times."""
    import distributed

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, scheduler_kwargs={"allowed_failures": allowed_failures},
                                  env={"OPENBLAS_NUM_THREADS": "1"}) as c:
        yield c

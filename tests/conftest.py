"""Shared fixtures. Support code that tests import lives in ``tests/_support/``."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from _support.logs import synthetic_log

from bgfdi_cli.logs import Log


@pytest.fixture
def make_log() -> Callable[..., Log]:
    """Factory fixture: ``make_log(n=400, rate=1000.0, seed=0, time=None, vehicle=..., **arrays)``."""
    return synthetic_log


@pytest.fixture
def restore_bgfdi_logger():
    """The ``bgfdi`` logger's handlers, level and propagation as they were before the test (the CLI
    configures them on every invocation)."""
    import logging

    logger = logging.getLogger("bgfdi")
    saved = logger.handlers[:], logger.level, logger.propagate
    yield
    logger.handlers[:], logger.level, logger.propagate = saved[0], saved[1], saved[2]


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster on 127.0.0.1 shared by one test module."""
    from _support.cluster import ALLOWED_FAILURES, local_cluster

    with local_cluster(ALLOWED_FAILURES) as c:
        yield c


@pytest.fixture
def doomed_cluster():
    """A cluster of its own for a test that SIGKILLs workers: distributed may close a nanny whose
    worker is killed again right after its restart, which must not leave the other tests with one
    worker."""
    from _support.cluster import ALLOWED_FAILURES, local_cluster

    with local_cluster(ALLOWED_FAILURES) as c:
        yield c

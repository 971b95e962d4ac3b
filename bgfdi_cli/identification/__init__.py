"""Identification of the traction chains from calibration runs (docs/design.md §5).

Public face:

* :func:`identify` (lift runs, optional road drives → :class:`IdentificationResult`), its
  :class:`IdentifySettings`, :data:`METHODS` and :data:`DEFAULT_PERSISTENCE_S`;
* :func:`open_lift_run` — a lift run from a file, read in blocks (:class:`BlockedRun`, bounded
  memory) when it is long, else whole;
* :func:`warm_up` — compile (or load from numba's cache) the kernels :func:`identify` runs;
* :func:`created_utc` — the timestamp written to the parameter file (``SOURCE_DATE_EPOCH``);
* the building blocks: :func:`lift_regressors`, :func:`smooth_derivatives`, :func:`least_squares`,
  :func:`rls_step` / :func:`rls_batch`, :func:`gradient_step` / :func:`gradient_batch`, the
  super-twisting observers :func:`sto1_step` / :func:`sto1_batch`, :func:`sto2_step` /
  :func:`sto2_batch`, :func:`observer_estimates`.

Modules: ``_results`` (settings and results), ``_regressors`` (the model's lift regressions,
filtered), ``_windows`` (a lift run's window statistics), ``_estimators`` (LS, RLS, gradient),
``_chain`` (Θ from the regressions), ``_structured`` and ``_recursive`` (structured bounds),
``_observer`` and ``_unstructured`` (super-twisting observers, unstructured bounds), ``_peaks``
(sustained peaks), ``_road`` (road calibration), ``_checks`` (input repairs and refusals),
``_identify`` (the pipeline), ``_streamed`` (long lift runs in blocks), ``_warmup`` (the kernels
compiled ahead).
"""

from __future__ import annotations

import os
import time

from bgfdi_cli.filters import gaussian_kernels, smooth_derivatives
from bgfdi_cli.identification._chain import MAX_REL_SE
from bgfdi_cli.identification._estimators import (
    LSFit,
    forgetting_factor,
    gradient_batch,
    gradient_gain,
    gradient_step,
    least_squares,
    rls_batch,
    rls_step,
)
from bgfdi_cli.identification._identify import identify
from bgfdi_cli.identification._observer import sto1_batch, sto1_step, sto2_batch, sto2_step, sto_gains
from bgfdi_cli.identification._peaks import sustained_peak
from bgfdi_cli.identification._regressors import EQ_COLUMNS, LiftRegressors, default_sigma, lift_regressors
from bgfdi_cli.identification._results import (
    DEFAULT_PERSISTENCE_S,
    METHODS,
    IdentificationResult,
    IdentifySettings,
    WheelResult,
)
from bgfdi_cli.identification._streamed import BlockedRun, open_lift_run
from bgfdi_cli.identification._structured import structured_bounds
from bgfdi_cli.identification._unstructured import observer_estimates, quantization_bounds
from bgfdi_cli.identification._warmup import warm_up


def created_utc() -> str:
    """ISO-8601 UTC timestamp for ``[meta] created_utc``: ``SOURCE_DATE_EPOCH`` when set (so that
    identical inputs give byte-identical parameter files), otherwise the current time."""
    sde = os.environ.get("SOURCE_DATE_EPOCH")
    t = int(sde) if sde and sde.strip().isdigit() else int(time.time())
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t))


__all__ = [
    "DEFAULT_PERSISTENCE_S",
    "BlockedRun",
    "EQ_COLUMNS",
    "MAX_REL_SE",
    "METHODS",
    "IdentificationResult",
    "IdentifySettings",
    "LSFit",
    "LiftRegressors",
    "WheelResult",
    "created_utc",
    "default_sigma",
    "forgetting_factor",
    "gaussian_kernels",
    "gradient_batch",
    "gradient_gain",
    "gradient_step",
    "identify",
    "least_squares",
    "lift_regressors",
    "observer_estimates",
    "open_lift_run",
    "quantization_bounds",
    "rls_batch",
    "rls_step",
    "smooth_derivatives",
    "sto1_batch",
    "sto1_step",
    "sto2_batch",
    "sto2_step",
    "sto_gains",
    "structured_bounds",
    "sustained_peak",
    "warm_up",
]

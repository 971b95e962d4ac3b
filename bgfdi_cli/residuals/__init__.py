"""Residual engine (docs/design.md §3): ARR residuals r1..r3 per wheel with adaptive thresholds a1..a3.

Public face: :func:`evaluate` → :class:`ResidualSet`; :func:`warm_up` (load the compiled kernels
ahead of the first call); the differentiators; :func:`runs` of a boolean mask.

The ARRs are :data:`bgfdi_cli.model.ARRS`; the engine evaluates them term by term as the model
declares them. Names are imported on first use (PEP 562), so that importing the package does not
pull in numba (the filters, the fused kernel and the tire term are compiled).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bgfdi_cli._lazy import lazy_attributes

_WHERE = {
    "DIFFERENTIATORS": "_differentiators",
    "Differentiator": "_differentiators",
    "default_filter_s": "_differentiators",
    "R1_SCALE": "_inputs",
    "Origins": "_inputs",
    "ResidualSet": "_result",
    "compensate_latency": "_latency",
    "evaluate": "_engine",
    "runs": "_masks",
    "warm_up": "_warm_up",
}

if TYPE_CHECKING:
    from bgfdi_cli.residuals._differentiators import DIFFERENTIATORS, Differentiator, default_filter_s
    from bgfdi_cli.residuals._engine import evaluate
    from bgfdi_cli.residuals._inputs import R1_SCALE, Origins
    from bgfdi_cli.residuals._latency import compensate_latency
    from bgfdi_cli.residuals._masks import runs
    from bgfdi_cli.residuals._result import ResidualSet
    from bgfdi_cli.residuals._warm_up import warm_up


__getattr__, __dir__ = lazy_attributes(__name__, _WHERE, globals())


__all__ = [
    "DIFFERENTIATORS",
    "R1_SCALE",
    "Differentiator",
    "Origins",
    "ResidualSet",
    "compensate_latency",
    "default_filter_s",
    "evaluate",
    "runs",
    "warm_up",
]

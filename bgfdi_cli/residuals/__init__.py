"""Residual engine (DESIGN §3): ARR residuals r1..r3 per wheel with adaptive thresholds a1..a3.

Public face: :func:`evaluate` → :class:`ResidualSet`; the differentiators; the tire model.

Names are imported on first use (PEP 562), so that the structure tables and the mask helpers do
not pull in numba (the differentiators and the tire model are compiled kernels).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bgfdi_cli._lazy import lazy_attributes
from bgfdi_cli.residuals._structure import ARR_PARAMETERS, ARR_SIGNALS, RESIDUALS, VEHICLE_LEVEL_SIGNALS

_WHERE = {
    "DIFFERENTIATORS": "_differentiators",
    "Differentiator": "_differentiators",
    "default_filter_s": "_differentiators",
    "ResidualSet": "_engine",
    "evaluate": "_engine",
    "friction": "_tire",
    "slip": "_tire",
    "tire_force": "_tire",
    "wheel_ground_speed": "_tire",
}

if TYPE_CHECKING:
    from bgfdi_cli.residuals._differentiators import DIFFERENTIATORS, Differentiator, default_filter_s
    from bgfdi_cli.residuals._engine import ResidualSet, evaluate
    from bgfdi_cli.residuals._tire import friction, slip, tire_force, wheel_ground_speed


__getattr__, __dir__ = lazy_attributes(__name__, _WHERE, globals())


__all__ = [
    "ARR_PARAMETERS",
    "ARR_SIGNALS",
    "DIFFERENTIATORS",
    "RESIDUALS",
    "VEHICLE_LEVEL_SIGNALS",
    "Differentiator",
    "ResidualSet",
    "default_filter_s",
    "evaluate",
    "friction",
    "slip",
    "tire_force",
    "wheel_ground_speed",
]

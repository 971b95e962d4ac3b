"""Residual engine (DESIGN §3): ARR residuals r1..r3 per wheel with adaptive thresholds a1..a3.

Public face: :func:`evaluate` → :class:`ResidualSet`; the differentiators; the tire model.
"""

from bgfdi_cli.residuals._differentiators import DIFFERENTIATORS, Differentiator, default_filter_s
from bgfdi_cli.residuals._engine import ResidualSet, evaluate
from bgfdi_cli.residuals._structure import ARR_PARAMETERS, ARR_SIGNALS, RESIDUALS, VEHICLE_LEVEL_SIGNALS
from bgfdi_cli.residuals._tire import friction, slip, tire_force, wheel_ground_speed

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

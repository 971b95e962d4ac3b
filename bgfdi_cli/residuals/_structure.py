"""Structure of the three ARRs of one wheel (DESIGN §3): which parameters and signals each contains.

The fault signature matrix (``bgfdi_cli.isolation``) is derived from this table, so it must follow
the residual code in ``bgfdi_cli.residuals``:

    r1 = u − Ln·di/dt − Rn·i − ken·θ̇e                          (ARR1, electrical part)
    r2 = ken·i − Jen·θ̈e − fen·θ̇e − Kn·Δθ                       (ARR2, motor mechanics)
    r3 = N·Kn·Δθ − Jsn·θ̈s − fsn·θ̇s − ρn·Fx(ρn, speed, yaw_rate) (ARR3, wheel side)

with Δθ = θe − N·θs. Signals are named as in DESIGN §1 without the wheel suffix; ``speed`` and
``yaw_rate`` are vehicle-level (shared by the r3 of every wheel).
"""

from __future__ import annotations

from types import MappingProxyType

#: residual → parameters of the chain it contains (``rho`` and external ``Fx`` for r3).
ARR_PARAMETERS = MappingProxyType({
    "r1": frozenset({"L", "R", "ke"}),
    "r2": frozenset({"ke", "Je", "fe", "K"}),
    "r3": frozenset({"K", "Js", "fs", "rho", "Fx"}),
})

#: residual → measured signals it contains.
ARR_SIGNALS = MappingProxyType({
    "r1": frozenset({"voltage", "current", "motor_angle"}),
    "r2": frozenset({"current", "motor_angle", "wheel_angle"}),
    "r3": frozenset({"motor_angle", "wheel_angle", "speed", "yaw_rate"}),
})

#: vehicle-level signals: a fault on one of them affects that residual on every wheel.
VEHICLE_LEVEL_SIGNALS = frozenset({"speed", "yaw_rate"})

RESIDUALS: tuple[str, ...] = ("r1", "r2", "r3")

"""What an identification takes and gives: :class:`IdentifySettings`, :class:`WheelResult`,
:class:`IdentificationResult` (docs/design.md §5)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bgfdi_cli import WHEELS, __version__
from bgfdi_cli.config import ChainParams, VehicleConfig
from bgfdi_cli.params import ParameterSet, WheelModel

#: the estimators of ``IdentifySettings.method``
METHODS: tuple[str, ...] = ("ls", "rls", "gradient")

#: alarm persistence [s] the unstructured bounds are sized for when the settings give none: the
#: default persistence of ``bgfdi diagnose`` (docs/design.md §3; a test keeps the two equal)
DEFAULT_PERSISTENCE_S = 0.2


@dataclass(frozen=True)
class IdentifySettings:
    """Options of one identification (see :func:`~bgfdi_cli.identification.identify`).

    method : ``"ls"``, ``"rls"`` or ``"gradient"`` (:data:`METHODS`)
    sigma_s : Gaussian filter σ of the regressions [s]; None: ``default_sigma(dt)``
    windows : windows per run for the structured bounds; None: one per 5 s, 2 to 8
    margin : safety factor on w̄, δ̄ρ and δv
    rls_memory_s : RLS forgetting memory [s];  gradient_gamma : γ of the gradient's gain
    sto_tau_s : low-pass time constant of the super-twisting injection [s]
    max_lift_speed : largest 99th-percentile speed of a lift run [m/s]
    max_unexplained : largest relative RMS residual of the wheel-side regression on the lift
    persistence_s : alarm persistence the w̄ are sized for [s]; None: :data:`DEFAULT_PERSISTENCE_S`
    block_rows : rows per block of the lift runs identified in blocks (bounded memory,
        docs/design.md §8); None: runs over a million rows, in blocks of 65,536 rows; 0: none
    """

    method: str = "ls"
    sigma_s: float | None = None
    windows: int | None = None
    margin: float = 1.5
    rls_memory_s: float = 30.0
    gradient_gamma: float = 100.0
    sto_tau_s: float = 0.02
    max_lift_speed: float = 0.1
    max_unexplained: float = 0.2
    persistence_s: float | None = None
    block_rows: int | None = None

    @property
    def persistence(self) -> float:
        """The alarm persistence the w̄ are sized for [s]."""
        return float(DEFAULT_PERSISTENCE_S if self.persistence_s is None else self.persistence_s)


@dataclass(frozen=True)
class WheelResult:
    """Identification of one wheel.

    params : nominal Θ;  delta : relative bounds δ̄;  rel_se : relative standard errors (LS)
    window_estimates, window_rel_se : ndarray (n_windows, 8) — the window estimates behind δ̄ and
        their relative standard errors
    unstructured : (w̄1 [V], w̄2 [N·m], w̄3 [N·m])
    w_observer, w_residual, w_quantization : the candidates behind w̄ (observer, residual engine,
        encoder resolution)
    rho, delta_rho : road-calibrated rolling radius [m] and its relative bound (None: no road)
    window_in_delta : ndarray (n_windows, 8) bool — the window estimates that entered δ̄ of each
        parameter (:func:`~._structured.windows_in_bounds`); the others were excluded (standard
        error above ``window_rel_se_limit``, or fewer than two windows resolve the parameter, when
        δ̄ comes from three standard errors of the whole estimate). None: not recorded
    window_rel_se_limit : ChainParams — the largest relative standard error of a window that
        enters δ̄ (RESOLVE × the configuration's floor); None: not recorded
    """

    params: ChainParams
    delta: ChainParams
    rel_se: ChainParams
    window_estimates: np.ndarray
    window_rel_se: np.ndarray
    unstructured: tuple[float, float, float]
    w_observer: tuple[float, float, float]
    w_residual: tuple[float, float, float]
    w_quantization: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rho: float | None = None
    delta_rho: float | None = None
    window_in_delta: np.ndarray | None = None
    window_rel_se_limit: ChainParams | None = None


@dataclass(frozen=True)
class IdentificationResult:
    """Everything :func:`~bgfdi_cli.identification.identify` found, and the traces the report draws.

    traces[wheel] holds: ``trajectory`` (time (m,), theta (m, 8)) of the recursive estimator
    (physical units, scaled by the final ke and K; absent for ``ls``), ``fit`` per regression
    (time, y, ŷ) of the first run, and ``observer`` (time, d̂ (n, 3)) of the first log.
    """

    wheels: dict[str, WheelResult]
    method: str
    sigma_s: float
    sources: tuple[tuple[str, str, str], ...]  # (role, path, sha256)
    speed_uncertainty: float | None
    settings: IdentifySettings
    traces: dict[str, dict[str, Any]] = field(default_factory=dict)
    notes: tuple[str, ...] = ()  # runs left out for a wheel, and why
    persistence_s: float = DEFAULT_PERSISTENCE_S  # the alarm persistence the w̄ were sized for [s]
    rate_hz: float | None = None  # sample rate of the runs (w̄ depend on it: diagnose warns on another)
    speed_latency: float | None = None  # latency of the speed source from the road drives [s]

    def to_parameter_set(self, cfg: VehicleConfig, created_utc: str) -> ParameterSet:
        """The parameter file contents (docs/design.md §5)."""
        base = ParameterSet.from_config(cfg)
        wheels = {w: WheelModel(params=r.params, delta=r.delta, unstructured=r.unstructured,
                                rho=r.rho, delta_rho=r.delta_rho) for w, r in self.wheels.items()}
        meta = {
            "tool": "bgfdi",
            "version": __version__,
            "method": self.method,
            "filter_sigma_s": float(self.sigma_s),
            "margin": float(self.settings.margin),
            "persistence_s": float(self.persistence_s),
            **({"rate_hz": float(self.rate_hz)} if self.rate_hz else {}),
            "config": cfg.name,
            "created_utc": created_utc,
            "sources": [{"role": role, "path": p, "sha256": h} for role, p, h in self.sources],
        }
        if self.notes:
            meta["notes"] = list(self.notes)
        return dataclasses.replace(
            base, wheels=wheels, meta=meta, origin={"source": "identified", "configuration": cfg.name},
            speed_uncertainty=(self.speed_uncertainty if self.speed_uncertainty is not None
                               else base.speed_uncertainty),
            speed_latency=self.speed_latency,
        )


def parameter_set(cfg: VehicleConfig, wheels: dict[str, WheelResult], dv: float | None = None,
                  w: np.ndarray | None = None) -> ParameterSet:
    """The configuration's parameter set with the wheels' identified chains and radii, δv when
    given, and the unstructured bounds ``w`` (4, 3) in place of the wheels' when given."""
    base = ParameterSet.from_config(cfg)
    models = {}
    for j, name in enumerate(WHEELS):
        r = wheels[name]
        un = tuple(float(x) for x in w[j]) if w is not None else r.unstructured
        models[name] = WheelModel(params=r.params, delta=r.delta, unstructured=un,  # type: ignore[arg-type]
                                  rho=r.rho, delta_rho=r.delta_rho)
    return dataclasses.replace(base, wheels=models,
                               speed_uncertainty=dv if dv is not None else base.speed_uncertainty)

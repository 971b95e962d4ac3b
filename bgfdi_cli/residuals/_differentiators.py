"""Differentiators for the residuals: the smoothed signal and its first two derivatives.

Every term of one residual goes through the same differentiator with the same time scale, so all
terms share one filter (and one lag):

* ``gaussian`` (default): g*x, g'*x, g''*x with a Gaussian kernel g of standard deviation σ,
  sampled on ±5σ, zero-phase and consistent, each kernel exact on polynomials of degree ≤ 2
  (:func:`bgfdi_cli.filters.smooth_derivatives`);
* ``savgol``: Savitzky–Golay (scipy.signal.savgol_filter, polynomial order 3) with deriv=0/1/2, the
  same window (2·⌈3σ/dt⌉+1 samples) for all terms; zero-phase, consistent only up to the fit error;
* ``super-twisting``: causal; Levant's robust exact differentiator behind a common pre-filter
  (:func:`bgfdi_cli.filters.super_twisting_derivatives`). On noisy data its residuals are several
  times those of ``gaussian``, so w̄ must be identified with it (``bgfdi identify`` uses the
  Gaussian); meant for on-line use.

Default time scale (:func:`default_filter_s`): σ = 5 ms at 1 kHz with a 16384 counts/rev motor
encoder. Quantization noise (step q, rate 1/dt) through g'' has standard deviation ∝ q·√dt/σ^2.5,
so σ is scaled as σ = 5 ms·(q/q_ref)^0.4·(dt/1 ms)^0.2, floored at 2.5 samples and capped at
50 ms. At the reference rate this keeps 82 % of the 20 Hz shaft mode (gain exp(−(2π·20·σ)²/2))
while the quantization noise of Je·θ̈e is ~2 mN·m and of Js·θ̈s ~0.05 N·m — well below w̄2, w̄3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bgfdi_cli.filters import edge, prefilter_lag, smooth_derivatives, super_twisting_derivatives

DIFFERENTIATORS: tuple[str, ...] = ("gaussian", "savgol", "super-twisting")

_SIGMA_REF = 5e-3  # s, at dt = 1 ms and 16384 counts/rev
_Q_REF = 2.0 * math.pi / 16384.0  # rad


def default_filter_s(dt: float, motor_counts_per_rev: int = 16384) -> float:
    """Default differentiator time scale σ [s] for sample period ``dt`` [s] and encoder resolution."""
    q = 2.0 * math.pi / float(motor_counts_per_rev)
    sigma = _SIGMA_REF * (q / _Q_REF) ** 0.4 * (dt / 1e-3) ** 0.2
    return float(min(max(sigma, 2.5 * dt), 0.05))


@dataclass(frozen=True)
class Differentiator:
    """A differentiator with a time scale.

    name : one of :data:`DIFFERENTIATORS`; dt : sample period [s]; filter_s : time scale σ [s].
    """

    name: str
    dt: float
    filter_s: float

    def __post_init__(self) -> None:
        if self.name not in DIFFERENTIATORS:
            raise ValueError(f"unknown differentiator {self.name!r}; choose from {', '.join(DIFFERENTIATORS)}")
        if not (self.filter_s > 0 and math.isfinite(self.filter_s)):
            raise ValueError(f"filter time scale must be > 0 s, got {self.filter_s}")
        if self.filter_s < 0.5 * self.dt:
            raise ValueError(f"filter time scale {self.filter_s} s is below half a sample period ({self.dt} s)")

    @property
    def window(self) -> int:
        """Savitzky–Golay window length [samples] (odd)."""
        return 2 * max(2, math.ceil(3.0 * self.filter_s / self.dt)) + 1

    @property
    def support(self) -> int:
        """Samples at each end (and around each gap) that the filter's support reaches.

        Gaussian: 5σ; Savitzky–Golay: half a window; super-twisting: a settling time of
        max(40σ, 0.25 s).
        """
        if self.name == "gaussian":
            return max(1, edge(self.dt, self.filter_s))
        if self.name == "savgol":
            return self.window // 2
        return int(math.ceil(max(40.0 * self.filter_s, 0.25) / self.dt))

    @property
    def lag_s(self) -> float:
        """Low-frequency delay common to every output [s]: 0 for the zero-phase filters; for the
        super-twisting option the group delay of its causal pre-filter (≈ σ − dt), plus the
        differentiator's own small, signal-dependent lag."""
        if self.name != "super-twisting":
            return 0.0
        return prefilter_lag(self.dt, self.filter_s)

    def apply(self, x: np.ndarray, orders: tuple[int, ...] = (0, 1, 2), *,
              origin: float | None = None) -> tuple[np.ndarray, ...]:
        """Filtered signal and derivatives ``dᵏx/dtᵏ`` for k in ``orders`` (k ≤ 2).

        x : shape (n,) or (n, m), uniformly sampled with period ``dt``; each output has x's shape
        [unit of x / sᵏ]. origin : gaussian, x of shape (n,): the value the FIR subtracts first
        (default x[0]; see :func:`bgfdi_cli.filters.smooth_derivatives`).
        """
        x = np.asarray(x, dtype=float)
        if self.name == "gaussian":
            return smooth_derivatives(x, self.dt, self.filter_s, orders, origin=origin)
        if self.name == "savgol":
            from scipy.signal import savgol_filter  # lazy: scipy.signal costs ~1 s to import

            w = min(self.window, x.shape[0] - (1 - x.shape[0] % 2))
            return tuple(
                savgol_filter(x, w, 3, deriv=k, delta=self.dt, axis=0, mode="interp") for k in orders
            )
        return super_twisting_derivatives(x, self.dt, self.filter_s, orders)

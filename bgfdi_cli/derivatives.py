"""Consistent derivatives of sampled signals.

A residual such as ``u − L·di/dt − R·i − ke·θ̇e`` is exact only when every term has seen the same
linear filtering: filter F applied to u and i, F' (the derivative of F) to i and θe. With a
Gaussian kernel g, ``g * x``, ``g' * x`` and ``g'' * x`` are exactly the smoothed signal and its
first two derivatives (d/dt (g * x) = g' * x), zero-phase, so all terms share one (zero) lag.
``scipy.ndimage.gaussian_filter1d(order=k)`` computes these convolutions.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d


def gaussian_derivatives(
    x: np.ndarray, dt: float, sigma_s: float, orders: tuple[int, ...] = (0, 1, 2)
) -> tuple[np.ndarray, ...]:
    """Gaussian-smoothed signal and derivatives, consistent with one another.

    Parameters
    ----------
    x : ndarray, shape (n,) or (n, m)
        Uniformly sampled signal(s), time along axis 0.
    dt : float
        Sample period [s].
    sigma_s : float
        Standard deviation of the Gaussian kernel [s]; the filter's gain at frequency f is
        ``exp(-(2π f σ)² / 2)`` (−3 dB at f ≈ 0.1325/σ).
    orders : tuple of int
        Derivative orders wanted (0 = smoothed signal).

    Returns
    -------
    tuple of ndarray, each the shape of ``x``
        ``d^k/dt^k (g * x)`` for each k in ``orders`` [unit of x / s^k]. Edges use reflection; the
        first and last ~4σ are less accurate (callers mask them).
    """
    x = np.asarray(x, dtype=float)
    sigma_n = sigma_s / dt
    if sigma_n < 0.5:
        raise ValueError(f"sigma_s={sigma_s} s is below half a sample period ({dt} s)")
    return tuple(
        gaussian_filter1d(x, sigma_n, axis=0, order=k, mode="nearest", truncate=4.0) / dt**k
        for k in orders
    )


def edge_samples(dt: float, sigma_s: float) -> int:
    """Number of samples at each end affected by the Gaussian kernel's support (4σ)."""
    return int(np.ceil(4.0 * sigma_s / dt))

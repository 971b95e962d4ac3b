"""Differentiators for the residuals: the smoothed signal and its first two derivatives.

Every term of one residual goes through the same differentiator with the same time scale, so all
terms share one filter (and one lag):

* ``gaussian`` (default): g*x, g'*x, g''*x with a Gaussian kernel g of standard deviation σ,
  sampled on ±5σ, zero-phase and consistent (d/dt(g*x) = g'*x up to the kernel's sampling error,
  ~1e-10). The sampled kernels are moment-corrected so that they are exact on polynomials of degree
  ≤ 2 (Σh0 = 1; Σh1 = 0, Σk·h1 = −1; Σh2 = 0, Σk²·h2 = 2). Without that correction (as in
  ``scipy.ndimage.gaussian_filter1d(order=k)``,
  truncated at 4σ) the second-derivative kernel does not sum to zero, and an unwrapped encoder angle
  of a few hundred rad picks up an error of thousands of rad/s²; a linear ARR evaluated on
  noise-free model data is then far from zero. With it, it is zero to rounding.
* ``savgol``: Savitzky–Golay (scipy.signal.savgol_filter, polynomial order 3) with deriv=0/1/2, the
  same window (2·⌈3σ/dt⌉+1 samples) for all terms; zero-phase, consistent only up to the fit error.
* ``super-twisting``: causal. Every signal goes through the same cascade: a linear pre-filter
  (two first-order lags of time constant σ/2: one common lag for all terms, no quantization steps
  or white noise left for the sliding mode to chatter on), then Levant's second-order robust exact
  differentiator (Levant 2003, compiled kernel) with a Lipschitz constant L scaled to that signal
  (a robust bound of its third derivative), so its own small lag is alike across signals. It is
  not exactly consistent: on noisy data its residuals are several times those of ``gaussian``, so
  w̄ must be identified with it (``bgfdi identify`` uses the Gaussian); meant for on-line use.

Default time scale (``default_filter_s``): σ = 5 ms at 1 kHz with a 16384 counts/rev motor encoder.
Quantization noise (step q, rate 1/dt) through g'' has standard deviation ∝ q·√dt/σ^2.5, so σ is
scaled as σ = 5 ms·(q/q_ref)^0.4·(dt/1 ms)^0.2, floored at 2.5 samples and capped at 50 ms. At the
reference rate this keeps 82 % of the 20 Hz shaft mode (gain exp(−(2π·20·σ)²/2)) while the
quantization noise of Je·θ̈e is ~2 mN·m and of Js·θ̈s ~0.05 N·m — well below w̄2, w̄3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

DIFFERENTIATORS: tuple[str, ...] = ("gaussian", "savgol", "super-twisting")

_SIGMA_REF = 5e-3  # s, at dt = 1 ms and 16384 counts/rev
_Q_REF = 2.0 * math.pi / 16384.0  # rad


def default_filter_s(dt: float, motor_counts_per_rev: int = 16384) -> float:
    """Default differentiator time scale σ [s] for sample period ``dt`` [s] and encoder resolution."""
    q = 2.0 * math.pi / float(motor_counts_per_rev)
    sigma = _SIGMA_REF * (q / _Q_REF) ** 0.4 * (dt / 1e-3) ** 0.2
    return float(min(max(sigma, 2.5 * dt), 0.05))


_TRUNCATE = 5.0  # kernel half-width [σ]


def gaussian_kernels(sigma_n: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sampled Gaussian kernels h0, h1, h2 (smoothing, 1st and 2nd derivative) on ±5σ.

    sigma_n : standard deviation [samples]. Returns kernels indexed k = −R..R for
    ``y[n] = Σ h[k]·x[n − k]``, in per-sample units (divide h1 by dt and h2 by dt²), each corrected
    to be exact on polynomials of degree ≤ 2.
    """
    R = max(1, int(math.ceil(_TRUNCATE * sigma_n)))
    k = np.arange(-R, R + 1, dtype=float)
    phi = np.exp(-0.5 * (k / sigma_n) ** 2)
    h0 = phi / phi.sum()
    h1 = -k * h0  # ∝ g'(k)
    h1 /= -(k * h1).sum()  # Σ k·h1 = −1  → exact on ramps
    e = k**2 * h0  # g''(k) ∝ (k²/σ⁴ − 1/σ²)·g: fit a·k²·h0 − b·h0 with Σh2 = 0, Σk²·h2 = 2
    A, B, C, D = e.sum(), h0.sum(), (k**2 * e).sum(), e.sum()
    a, b = np.linalg.solve(np.array([[A, -B], [C, -D]]), np.array([0.0, 2.0]))
    h2 = a * e - b * h0
    return h0, h1, h2


# Convolution kernels. The interior of the signal goes in blocks of B samples (the accumulator stays
# in L1 cache) with the kernel taps taken four at a time (one load and store of the accumulator per
# four taps; the inner loop over samples vectorizes); every output sample sums its taps in the same
# order k = 0, 1, …, R. ``contract`` lets LLVM fuse each multiply-add (FMA where the CPU has it:
# ~1.5× faster, rounding at the last bit may differ from separate operations; results are the same
# for the same machine and inputs).
_B = 1024
_FM = {"contract"}


@njit(cache=True, nogil=True, fastmath=_FM)
def _conv_sym(x: np.ndarray, h: np.ndarray, sign: float, scale: float, offset: float) -> np.ndarray:
    """``y[t] = scale·(h[0]·x[t] + Σ_{k=1..R} h[k]·(x[t − k] + sign·x[t + k])) + offset``.

    A symmetric (sign = +1) or antisymmetric (sign = −1, h[0] = 0) kernel of half-width R given for
    k = 0..R, i.e. ``Σ_k h[k]·x[t − k]`` over k = −R..R; x is held at its end values beyond the
    edges (as ``convolve1d(mode="nearest")``). x : shape (n,). Releases the GIL.
    """
    n = x.shape[0]
    R = h.shape[0] - 1
    y = np.empty(n)
    acc = np.empty(_B)
    for b0 in range(0, n, _B):
        b1 = min(b0 + _B, n)
        m = b1 - b0
        for t in range(m):
            acc[t] = h[0] * x[b0 + t]
        if b0 >= R and b1 <= n - R:
            k = 1
            while k + 3 <= R:
                h1 = h[k]
                h2 = h[k + 1]
                h3 = h[k + 2]
                h4 = h[k + 3]
                # views (not x[b0 + t − k]): unsigned offsets, so the loop vectorizes
                l1 = x[b0 - k:b1 - k]
                u1 = x[b0 + k:b1 + k]
                l2 = x[b0 - k - 1:b1 - k - 1]
                u2 = x[b0 + k + 1:b1 + k + 1]
                l3 = x[b0 - k - 2:b1 - k - 2]
                u3 = x[b0 + k + 2:b1 + k + 2]
                l4 = x[b0 - k - 3:b1 - k - 3]
                u4 = x[b0 + k + 3:b1 + k + 3]
                for t in range(m):
                    s = acc[t]
                    s = s + h1 * (l1[t] + sign * u1[t])
                    s = s + h2 * (l2[t] + sign * u2[t])
                    s = s + h3 * (l3[t] + sign * u3[t])
                    s = s + h4 * (l4[t] + sign * u4[t])
                    acc[t] = s
                k += 4
            while k <= R:
                hk = h[k]
                lo = x[b0 - k:b1 - k]
                hi = x[b0 + k:b1 + k]
                for t in range(m):
                    acc[t] += hk * (lo[t] + sign * hi[t])
                k += 1
        else:
            for k in range(1, R + 1):
                hk = h[k]
                for t in range(m):
                    tt = b0 + t
                    acc[t] += hk * (x[max(tt - k, 0)] + sign * x[min(tt + k, n - 1)])
        for t in range(m):
            y[b0 + t] = scale * acc[t] + offset
    return y


@njit(cache=True, nogil=True, fastmath=_FM)
def _conv_sym2(x: np.ndarray, ha: np.ndarray, hb: np.ndarray, sign_a: float, sign_b: float,
               scale_a: float, scale_b: float, offset_a: float, offset_b: float) -> tuple[np.ndarray, np.ndarray]:
    """Two kernels of the same half-width on one signal in one pass: the same operations in the
    same order for each output as :func:`_conv_sym`, with the loads of x shared."""
    n = x.shape[0]
    R = ha.shape[0] - 1
    ya = np.empty(n)
    yb = np.empty(n)
    acc_a = np.empty(_B)
    acc_b = np.empty(_B)
    for b0 in range(0, n, _B):
        b1 = min(b0 + _B, n)
        m = b1 - b0
        for t in range(m):
            acc_a[t] = ha[0] * x[b0 + t]
            acc_b[t] = hb[0] * x[b0 + t]
        if b0 >= R and b1 <= n - R:
            k = 1
            while k + 1 <= R:
                a1 = ha[k]
                a2 = ha[k + 1]
                c1 = hb[k]
                c2 = hb[k + 1]
                l1 = x[b0 - k:b1 - k]
                u1 = x[b0 + k:b1 + k]
                l2 = x[b0 - k - 1:b1 - k - 1]
                u2 = x[b0 + k + 1:b1 + k + 1]
                for t in range(m):
                    lo1 = l1[t]
                    hi1 = u1[t]
                    lo2 = l2[t]
                    hi2 = u2[t]
                    sa = acc_a[t]
                    sb = acc_b[t]
                    sa = sa + a1 * (lo1 + sign_a * hi1)
                    sb = sb + c1 * (lo1 + sign_b * hi1)
                    sa = sa + a2 * (lo2 + sign_a * hi2)
                    sb = sb + c2 * (lo2 + sign_b * hi2)
                    acc_a[t] = sa
                    acc_b[t] = sb
                k += 2
            while k <= R:
                a1 = ha[k]
                c1 = hb[k]
                l1 = x[b0 - k:b1 - k]
                u1 = x[b0 + k:b1 + k]
                for t in range(m):
                    lo1 = l1[t]
                    hi1 = u1[t]
                    acc_a[t] += a1 * (lo1 + sign_a * hi1)
                    acc_b[t] += c1 * (lo1 + sign_b * hi1)
                k += 1
        else:
            for k in range(1, R + 1):
                hka = ha[k]
                hkb = hb[k]
                for t in range(m):
                    tt = b0 + t
                    lo1 = x[max(tt - k, 0)]
                    hi1 = x[min(tt + k, n - 1)]
                    acc_a[t] += hka * (lo1 + sign_a * hi1)
                    acc_b[t] += hkb * (lo1 + sign_b * hi1)
        for t in range(m):
            ya[b0 + t] = scale_a * acc_a[t] + offset_a
            yb[b0 + t] = scale_b * acc_b[t] + offset_b
    return ya, yb


def _gaussian(x: np.ndarray, dt: float, sigma_s: float, orders: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    h = gaussian_kernels(sigma_s / dt)
    R = h[0].size // 2
    half = [hk[R:].copy() for hk in h]
    x2 = np.asarray(x, dtype=float).reshape(x.shape[0], -1)
    sign = [1.0, -1.0, 1.0]
    cols: list[list[np.ndarray]] = [[] for _ in orders]
    for j in range(x2.shape[1]):
        col = np.ascontiguousarray(x2[:, j])
        x0 = float(col[0])
        if x0 != 0.0 or math.copysign(1.0, x0) < 0.0:  # x − (+0.0) is x, bit for bit
            col = col - x0  # remove the offset (unwrapped angles) before filtering, for rounding
        # orders in pairs through the fused kernel (one pass over x for two outputs)
        for o in range(0, len(orders) - 1, 2):
            ka, kb = orders[o], orders[o + 1]
            ya, yb = _conv_sym2(col, half[ka], half[kb], sign[ka], sign[kb], 1.0 / dt**ka, 1.0 / dt**kb,
                                x0 if ka == 0 else 0.0, x0 if kb == 0 else 0.0)
            cols[o].append(ya)
            cols[o + 1].append(yb)
        if len(orders) % 2:
            k = orders[-1]
            cols[-1].append(_conv_sym(col, half[k], sign[k], 1.0 / dt**k, x0 if k == 0 else 0.0))
    if x2.shape[1] == 1:  # one column: the kernel's output is the result (no copy)
        return tuple(c[0].reshape(x.shape) for c in cols)
    return tuple(np.stack(c, axis=1).reshape(x.shape) for c in cols)


@njit(cache=True, nogil=True)
def _levant2(f: np.ndarray, dt: float, lip: np.ndarray) -> np.ndarray:
    """Levant's 2nd-order robust exact differentiator, explicit Euler (Levant 2003).

        ż0 = v0,  v0 = −2·L^(1/3)·|z0 − f|^(2/3)·sign(z0 − f) + z1
        ż1 = v1,  v1 = −1.5·L^(1/2)·|z1 − v0|^(1/2)·sign(z1 − v0) + z2
        ż2 = −1.1·L·sign(z2 − v1)

    f : shape (n, m); lip : L per column, shape (m,). Returns z, shape (3, n, m): f, f', f'' estimates.
    """
    n, m = f.shape
    z = np.empty((3, n, m))
    for j in range(m):
        L = lip[j]
        k0 = 2.0 * L ** (1.0 / 3.0)
        k1 = 1.5 * L ** 0.5
        k2 = 1.1 * L
        z0 = f[0, j]
        z1 = (f[min(2, n - 1), j] - f[0, j]) / (dt * min(2, n - 1)) if n > 1 else 0.0
        z2 = 0.0
        for t in range(n):
            z[0, t, j] = z0
            z[1, t, j] = z1
            z[2, t, j] = z2
            e0 = z0 - f[t, j]
            v0 = -k0 * abs(e0) ** (2.0 / 3.0) * np.sign(e0) + z1
            e1 = z1 - v0
            v1 = -k1 * abs(e1) ** 0.5 * np.sign(e1) + z2
            z0 += dt * v0
            z1 += dt * v1
            z2 += dt * (-k2 * np.sign(z2 - v1))
    return z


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
            return max(1, int(math.ceil(_TRUNCATE * self.filter_s / self.dt)))
        if self.name == "savgol":
            return self.window // 2
        return int(math.ceil(max(40.0 * self.filter_s, 0.25) / self.dt))

    @property
    def lag_s(self) -> float:
        """Low-frequency delay common to every output [s]: 0 for the zero-phase filters; for the
        super-twisting option the group delay of its causal pre-filter, 2·a/(1 − a)·dt with
        a = exp(−2·dt/σ) (≈ σ − dt), plus the differentiator's own small, signal-dependent lag."""
        if self.name != "super-twisting":
            return 0.0
        a = math.exp(-2.0 * self.dt / self.filter_s)
        return 2.0 * a / (1.0 - a) * self.dt

    def apply(self, x: np.ndarray, orders: tuple[int, ...] = (0, 1, 2)) -> tuple[np.ndarray, ...]:
        """Filtered signal and derivatives ``d^k x/dt^k`` for k in ``orders`` (k ≤ 2).

        x : shape (n,) or (n, m), uniformly sampled with period ``dt``; each output has x's shape
        [unit of x / s^k].
        """
        x = np.asarray(x, dtype=float)
        if self.name == "gaussian":
            return _gaussian(x, self.dt, self.filter_s, orders)
        from scipy.signal import lfilter, savgol_filter  # lazy: scipy.signal costs ~1 s to import

        if self.name == "savgol":
            w = min(self.window, x.shape[0] - (1 - x.shape[0] % 2))
            return tuple(
                savgol_filter(x, w, 3, deriv=k, delta=self.dt, axis=0, mode="interp") for k in orders
            )
        x2 = x.reshape(x.shape[0], -1)
        x0 = x2[:1].copy()
        # causal pre-filter, the same for every signal: two first-order lags of time constant σ/2
        # (unit DC gain, started at rest on the first sample), so that the sliding-mode
        # differentiator sees neither quantization steps nor white noise; its lag (σ at low
        # frequency) is common to every term of a residual.
        a = math.exp(-2.0 * self.dt / self.filter_s)
        x2 = lfilter([1.0 - a], [1.0, -a], lfilter([1.0 - a], [1.0, -a], x2 - x0, axis=0), axis=0)
        # L: a robust bound of |x'''|, from the Gaussian third derivative at the same time scale.
        (d2,) = _gaussian(x2, self.dt, self.filter_s, (2,))
        d3 = np.gradient(d2, self.dt, axis=0)
        e = int(math.ceil(_TRUNCATE * self.filter_s / self.dt)) + 1  # the 'nearest' edges are not data
        d3 = d3[e:-e] if d3.shape[0] > 4 * e else d3
        lip = 2.0 * np.quantile(np.abs(d3), 0.999, axis=0) + 1e-9
        z = _levant2(np.ascontiguousarray(x2), float(self.dt), np.ascontiguousarray(lip))
        z[0] += x0
        return tuple(z[k].reshape(x.shape) for k in orders)

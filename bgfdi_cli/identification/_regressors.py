"""Filtered linear-in-parameter regressions of one lift run (docs/design.md §5).

The regressions are the model's (:data:`bgfdi_cli.model.REGRESSIONS`, the ARRs on the lift with
Fx = 0, each divided by its left-hand side's coefficient); every column and left-hand side below
is taken from their term lists. Every term of one equation sees the same Gaussian filter ``g``
(its derivatives for derivative terms, :mod:`bgfdi_cli.filters`), so each equation holds exactly for the
filtered signals (subscript f):

    eq1   u_f        = L·i'_f + R·i_f + ke·θ̇e_f + c1                  Θ1 = [L, R, ke], c1
    eq2   i_f        = (Je/ke)·θ̈e_f + (fe/ke)·θ̇e_f + (K/ke)·Δθ_f + c2  Θ2 = [Je, fe, K]/ke, c2
    eq3   N·Δθ_f     = (Js/K)·θ̈s_f + (fs/K)·θ̇s_f + c3                  Θ3 = [Js, fs]/K, c3

(Δθ = θe − N·θs.) The chain is solved in sequence: ke from eq1 scales eq2, K from eq2 scales eq3.
The intercepts c1, c2, c3 absorb voltage- and current-sensor offsets and a twist offset of the
encoder zeros (an unknown pre-twist of the shaft at power-on); they are nuisance parameters.
Keeping the noisy current on the left of eq2 and the fine wheel encoder on the right of eq3 keeps
errors-in-variables small: only quantization noise of θe (through θ̈e_f) and current noise in
eq1 (through i'_f) are in regressors.

Measured (exact zero-order-hold lift runs, the tests' oracle; 2 × 30 s at 1 kHz, each wheel ±10 %
off the reference; 16384/65536 counts/rev, σ_i = σ_u = 0.05): noise-free, every parameter within
0.01 % at σ = 1–10 ms; with noise and quantization at σ = 5 ms, L, R, ke, Je, K, Js within 0.1 %
and fe, fs within 0.3 % (σ = 1 ms: Je −20 %, K +12 %, fs +13 %, the θ̈e quantization noise;
σ = 2 ms: under 1 %). The same regressions with Savitzky–Golay smoothing/derivatives (cubic, 31 / 51
samples at 1 kHz, not consistent with each other) give Je +13 / +27 %, K and Js −12 / −25 %; scipy's
``gaussian_filter1d(order=2)`` kernel (not moment-exact) gives Je −99.9 % on unwrapped angles.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numba import njit

from bgfdi_cli.filters import edge, smooth_derivatives
from bgfdi_cli.logs import Log
from bgfdi_cli.model import ARRS, DERIVED, REGRESSIONS, Term

#: parameter names of each regression's columns: ("L", "R", "ke", "c1"), ("Je/ke", …), …
EQ_COLUMNS: tuple[tuple[str, ...], ...] = tuple(r.names for r in REGRESSIONS)


def _filtered_orders() -> dict[str, tuple[int, ...]]:
    """Signal → the derivative orders identification reads filtered: those of every linear term
    of the ARRs (regressions, residual peaks, road calibration) and the wheel speed θ̇s the tire
    term is computed from (observers on road drives), in the order the ARRs name them."""
    need: dict[str, set[int]] = {}
    for a in ARRS:
        for t in a.terms:
            if isinstance(t, Term):
                need.setdefault(t.signal, set()).add(t.order)
            else:  # the tire term: Fx(ρ, θ̇s, vw), its order is the wheel angle's
                need.setdefault("wheel_angle", set()).add(t.order)
    return {s: tuple(sorted(o)) for s, o in need.items()}


#: signal → filtered derivative orders (voltage (0,), current (0, 1), motor_angle (1, 2), …)
FILTERED: Mapping[str, tuple[int, ...]] = MappingProxyType(_filtered_orders())
if set(DERIVED) != {"twist"}:  # _twist_rows and raw_signal compute the one derived signal
    raise AssertionError(f"identification computes the twist only, the model derives {sorted(DERIVED)}")


@dataclass(frozen=True)
class LiftRegressors:
    """The filtered regressions of one run, all four wheels, stacked.

    Attributes
    ----------
    time : ndarray, shape (m,) — time of the kept samples [s]
    psi : tuple of ndarrays, one per regression, shapes (4, m, p_k) — regressors Ψ, wheel-major
    y : tuple of ndarrays, one per regression, shapes (4, m) — left-hand sides Υ (V, A, rad)
    dt : float — sample period [s]
    sigma_s : float — Gaussian filter standard deviation [s]
    corr_samples : float — correlation length of filtered noise [samples], 2√π·σ/dt
    """

    time: np.ndarray
    psi: tuple[np.ndarray, ...]
    y: tuple[np.ndarray, ...]
    dt: float
    sigma_s: float
    corr_samples: float

    @property
    def m(self) -> int:
        """Number of kept samples."""
        return int(self.time.shape[0])


def kept_samples(valid: np.ndarray, margin: int) -> np.ndarray:
    """Boolean mask, shape (n,): valid samples at least ``margin`` samples from any invalid sample
    and from both ends of the run."""
    n = valid.shape[0]
    bad = np.ones(n + 2 * margin, dtype=bool)
    bad[margin:margin + n] = ~valid
    # distance to the nearest bad sample ≤ margin ⇔ a bad sample inside the window [k−m, k+m]
    c = np.concatenate([[0], np.cumsum(bad)])
    w = 2 * margin + 1
    count = c[w:] - c[:-w]
    return count[:n] == 0


@dataclass(frozen=True)
class FilteredSignals:
    """Gaussian-filtered signals of one log and their derivatives: ``f(signal, order)`` is
    dᵏ(g * signal)/dtᵏ, shape (4, n) (wheel-major), for the (signal, order) pairs of
    :data:`FILTERED`; the twist Δθ = θe − N·θs is filtered as one signal (cheaper, and no
    cancellation of two large unwrapped angles)."""

    x: Mapping[tuple[str, int], np.ndarray]
    sigma_s: float

    def __call__(self, signal: str, order: int) -> np.ndarray:
        return self.x[(signal, order)]

    def wheel(self, j: int) -> Callable[[str, int], np.ndarray]:
        """The filtered inputs of wheel j: ``(signal, order)`` → shape (n,) (a contiguous row)."""
        return lambda signal, order: self.x[(signal, order)][j]


def raw_signal(log: Log, signal: str, N: float, j: int) -> np.ndarray:
    """Wheel j's measured signal of ``log``, or its twist Δθ = θe − N·θs [rad], shape (n,)."""
    if signal == "twist":
        return np.asarray(log.motor_angle, dtype=float)[:, j] - N * np.asarray(log.wheel_angle, dtype=float)[:, j]
    return np.asarray(getattr(log, signal), dtype=float)[:, j]


def _thread_jobs() -> tuple[tuple[tuple[str, tuple[int, ...]], ...], ...]:
    """The filtering jobs of :data:`FILTERED` split over two threads, about equal in outputs
    (largest first, each to the less loaded thread)."""
    loads, jobs = [0, 0], ([], [])  # type: ignore[var-annotated]
    for name, orders in sorted(FILTERED.items(), key=lambda kv: -len(kv[1])):
        k = 0 if loads[0] <= loads[1] else 1
        jobs[k].append((name, orders))
        loads[k] += len(orders)
    return tuple(tuple(j) for j in jobs)


def _wheel_major(log: Log, name: str, N: float) -> np.ndarray:
    """Signal ``name`` of ``log`` (or the twist Δθ = θe − N·θs), wheel-major (4, n), contiguous."""
    if name == "twist":  # Δθ = θe − N·θs, wheel-major, in one compiled pass
        x = np.empty((log.motor_angle.shape[1], log.n))
        _twist_rows(np.asarray(log.motor_angle, dtype=float), np.asarray(log.wheel_angle, dtype=float), float(N), x)
        return x
    return np.ascontiguousarray(np.asarray(getattr(log, name), dtype=float).T)


def filter_origins(log: Log, N: float) -> dict[str, np.ndarray]:
    """Signal of :data:`FILTERED` → its first sample per wheel (4,): what :func:`filter_signals`
    subtracts before filtering (of the whole log: pass a block holding its first row). The twist's
    is θe − N·θs of that row, the operations of ``_twist_rows``."""
    first = {s: np.asarray(getattr(log, s), dtype=float)[0].copy() for s in FILTERED if s != "twist"}
    if "twist" in FILTERED:
        first["twist"] = (np.asarray(log.motor_angle, dtype=float)[0]
                          - float(N) * np.asarray(log.wheel_angle, dtype=float)[0])
    return first


def filter_signals(log: Log, sigma_s: float, N: float,
                   origins: Mapping[str, np.ndarray] | None = None) -> FilteredSignals:
    """Filter every signal of ``log`` by the same Gaussian (σ = ``sigma_s`` [s]) once; N gear ratio.

    ``origins`` (:func:`filter_origins` of the whole log): filter a block of a longer log as the
    whole log is filtered, bit for bit at least :func:`~bgfdi_cli.filters.edge` samples from
    the block's ends (default: the block's own first samples)."""
    dt = log.dt

    def run(jobs: tuple[tuple[str, tuple[int, ...]], ...]) -> dict[tuple[str, int], np.ndarray]:
        out = {}
        for name, orders in jobs:
            x = _wheel_major(log, name, N)
            org = None if origins is None else origins[name]
            out.update(zip(((name, o) for o in orders),
                           smooth_derivatives(x, dt, sigma_s, orders, axis=-1, origin=org), strict=True))
        return out

    # the compiled filters release the GIL: two threads of about equal work
    with ThreadPoolExecutor(2) as pool:
        parts = list(pool.map(run, _thread_jobs()))
    return FilteredSignals(MappingProxyType({**parts[0], **parts[1]}), sigma_s)


def kept_selection(log: Log, sigma_s: float) -> tuple[np.ndarray, np.ndarray, slice | np.ndarray]:
    """(keep mask (n,), kept indices (m,), selector): the selector is a slice (views) when the kept
    samples are contiguous, else the mask."""
    keep = kept_samples(np.asarray(log.valid, dtype=bool), edge(log.dt, sigma_s))
    idx = np.flatnonzero(keep)
    contiguous = bool(idx.size and idx[-1] - idx[0] + 1 == idx.size)
    return keep, idx, (slice(int(idx[0]), int(idx[-1]) + 1) if contiguous else keep)


def lift_regressors(log: Log, N: float, sigma_s: float,
                    filtered: FilteredSignals | None = None) -> LiftRegressors:
    """Build the filtered regressions of :data:`~bgfdi_cli.model.REGRESSIONS` for all wheels of
    one lift run, stacked.

    Parameters
    ----------
    log : Log — signals shape (n, 4); samples with ``log.valid`` False are excluded with a margin
    N : float — gear ratio
    sigma_s : float — Gaussian filter standard deviation [s] (same for every term)
    filtered : FilteredSignals, optional — ``filter_signals(log, sigma_s, N)`` if already computed
    """
    f = filtered if filtered is not None else filter_signals(log, sigma_s, N)
    keep, _, sel = kept_selection(log, sigma_s)
    psi, ys = [], []
    for reg in REGRESSIONS:
        cols = [f(t.signal, t.order)[:, sel] for t in reg.columns]  # (4, m) each
        psi.append(np.stack([*cols, np.ones_like(cols[0])], axis=-1))
        y = f(reg.lhs.signal, reg.lhs.order)[:, sel]
        ys.append(N * y if reg.lhs.geared else y)
    return LiftRegressors(time=log.time[keep], psi=tuple(psi), y=tuple(ys), dt=log.dt, sigma_s=sigma_s,
                          corr_samples=2.0 * np.sqrt(np.pi) * sigma_s / log.dt)


def default_sigma(dt: float) -> float:
    """Default filter σ [s]: 5 ms, and never under 2.5 samples.

    5 ms passes the 20 Hz shaft resonance at 95 % (gain exp(−(2π·20·0.005)²/2)) while cutting
    quantization noise of θ̈e by (σ/1 ms)^2.5 ≈ 56 against 1 ms.
    """
    return max(5e-3, 2.5 * dt)


@njit(cache=True, nogil=True)
def _twist_rows(te: np.ndarray, ts: np.ndarray, N: float, out: np.ndarray) -> None:
    """out[j, k] = te[k, j] − N·ts[k, j] (Δθ = θe − N·θs, as ``te.T − N * ts.T``)."""
    for k in range(te.shape[0]):
        for j in range(te.shape[1]):
            out[j, k] = te[k, j] - N * ts[k, j]

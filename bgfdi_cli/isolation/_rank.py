"""Fault estimates: one magnitude per candidate fault, fitted to the residuals of an alarm window.

For a candidate f and its magnitude m, r(m) is the residual its hypothesis leaves
(:class:`._signatures.Stretch`); with e(m) = r(m)/a, normalised by the envelope (docs/design.md §4),
the estimate minimises

    J(m) = Σ_j Σ_t e_j(t; m)²     over the residuals j of the wheels involved, alarmed or not

so that a candidate which would move a residual still inside its envelope pays for it. A fault
that enters linearly (every one but ρ, the speed and the yaw rate) gives r(m) = r(0) + m·s with
s = (r(h) − r(0))/h exactly, and m̂ = −⟨e(0), s/a⟩/⟨s/a, s/a⟩; the others are fitted by a few
Gauss–Newton steps of the same form. From the fit:

* the interval m̂ ± Δ, where Δ moves the alarmed residuals by one envelope width (RMS over the
  window): Δ = (n_P / Σ_P (s/a)²)^½ — magnitudes in it cannot be told apart within the envelopes;
* ``explained`` = 1 − Σ_P e(m̂)² / Σ_P e(0)², the fraction of the alarmed residuals' energy
  (normalised by a) the candidate explains, in [0, 1];
* candidates are ordered by J(m̂), least first (ties: in the FSM's order).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from bgfdi_cli import WHEELS, model
from bgfdi_cli.isolation._names import split_fault
from bgfdi_cli.isolation._signatures import Stretch
from bgfdi_cli.model import faults as fault_model

#: Gauss–Newton steps at most for a fault entering the tire term (ρ, speed, yaw rate).
_GN_STEPS = 8
#: Points of the scan that starts the fit of a nonlinear entry.
_SCAN = 25


@dataclass(frozen=True)
class Estimate:
    """One candidate fault fitted to an alarm window.

    fault : its name (``rho_rl``); magnitude, low, high : m̂ (its mean over the window) and the
    interval [SI, unit of the target: Ω, m, A, m/s …]; slope : its drift over the window [unit/s];
    explained : fraction of the alarmed residuals' energy it explains;
    cost : J(m̂) over the residuals of the fit [1] (normalised by the envelopes; lower is better);
    unit : of the magnitude
    """

    fault: str
    magnitude: float
    low: float
    high: float
    explained: float
    cost: float
    unit: str
    slope: float = 0.0
    base: float = float("nan")  # J(0): the cost of the same residuals without the fault [1]


def residual_index(name: str) -> tuple[int, int]:
    """``"r3_rl"`` → (ARR index, wheel index) in the (n, 3, 4) residual arrays."""
    r, _, w = name.partition("_")
    return model.RESIDUALS.index(r), WHEELS.index(w)


def _mask(idx: Sequence[tuple[int, int]], shape: tuple[int, ...]) -> np.ndarray:
    m = np.zeros(shape[1:], dtype=bool)
    for k, w in idx:
        m[k, w] = True
    return m


class Fitter:
    """Fits the candidates of one alarm window (:class:`Stretch`) against the alarmed residuals
    ``alarmed`` and the cost set ``involved`` (residual names; the alarmed ones among them)."""

    def __init__(self, stretch: Stretch, alarmed: Iterable[str], involved: Iterable[str]) -> None:
        self.s = stretch
        shape = stretch.r0.shape
        inv = sorted({residual_index(n) for n in involved} | {residual_index(n) for n in alarmed})
        self.sel = stretch.ok & _mask(inv, shape)[None]  # (n, 3, 4): the samples of the cost
        self.alarmed = stretch.ok & _mask([residual_index(n) for n in alarmed], shape)[None]
        self.inv_a = np.where(stretch.ok, 1.0 / np.where(stretch.ok, stretch.a, 1.0), 0.0)
        self._inv_sel = np.where(self.sel, self.inv_a, 0.0)
        self.e0 = self._e(stretch.r0)
        t = stretch.log.time[stretch.window]
        self.tau = (t - 0.5 * (t[0] + t[-1]))[:, None, None]  # [s] from the window's centre

    def _e(self, r: np.ndarray) -> np.ndarray:
        """r/a on the cost's samples, 0 elsewhere (NaN and ±inf of r as by ``nan_to_num``)."""
        with np.errstate(invalid="ignore", over="ignore"):
            e = r * self._inv_sel  # 1/a on the cost's samples, 0 elsewhere
        e += 0.0  # −0.0 (a negative r times 0) is +0.0, as np.where's 0.0 was
        bad = ~np.isfinite(e)
        if bad.any():  # NaN residuals outside the cost (unavailable, masked), or an overflow
            if (bad & self.sel).any():
                return np.where(self.sel, np.nan_to_num(r) * self.inv_a, 0.0)
            e[bad] = 0.0
        return e

    def _slope(self, fault: str, m: float, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(e(m), de/dm at m) by a forward difference of step h (exact for a linear entry)."""
        em = self._e(self.s.residuals(fault, m))
        eh = self._e(self.s.residuals(fault, m + h))
        return em, (eh - em) / h

    def signature(self, fault: str, m: float = 0.0) -> np.ndarray:
        """de/dm at m, shape (n, 3, 4) (zero outside the cost's residuals)."""
        return self._slope(fault, m, self._probe(fault))[1]

    def _probe(self, fault: str) -> float:
        return fault_model.probe(split_fault(fault)[0], self.s.theta(fault))

    def _cost(self, fault: str, m: float) -> tuple[float, np.ndarray]:
        e = self._e(self.s.residuals(fault, m))
        return float(np.sum(e * e)), e

    def fit(self, fault: str) -> Estimate:
        """The least-squares magnitude of ``fault`` and its interval, explained share and cost."""
        target = split_fault(fault)[0]
        eff = fault_model.effect(target)
        lo_m, hi_m = fault_model.magnitude_bounds(target, self.s.theta(fault))
        lo_m = lo_m * 0.99 if np.isfinite(lo_m) else lo_m  # keep θ + m > 0
        h = self._probe(fault)
        e, g = self._slope(fault, 0.0, h)
        gg = float(np.sum(g * g))
        if not gg > 0.0:
            return self._estimate(fault, 0.0, e, g, eff.unit)
        m = float(np.clip(-float(np.sum(e * g)) / gg, lo_m, hi_m))
        if eff.linear:  # exact: e is linear in m
            est = self._with_drift(fault, 0.0, e, g, eff.unit)
            if lo_m <= est.magnitude <= hi_m:
                return est
            m = float(np.clip(est.magnitude, lo_m, hi_m))  # not physical: held at the bound
            return self._estimate(fault, m, e + m * g, g, eff.unit)
        # a nonlinear entry (the tire term): the best of a scan over its search range and the
        # linear estimate, then Gauss–Newton steps, each halved until the cost decreases
        span = fault_model.search_range(target, self.s.theta(fault))
        assert span is not None
        starts = [0.0, m, *np.linspace(max(span[0], lo_m), min(span[1], hi_m), _SCAN)]
        costs = [self._cost(fault, float(x))[0] for x in starts]
        j = int(np.argmin(costs))
        m_best, best = float(starts[j]), costs[j]
        for _ in range(_GN_STEPS):
            e, g = self._slope(fault, m_best, h)
            gg = float(np.sum(g * g))
            if not gg > 0.0:
                break
            step = -float(np.sum(e * g)) / gg
            for _ in range(12):
                trial = float(np.clip(m_best + step, lo_m, hi_m))
                c = self._cost(fault, trial)[0]
                if c < best:
                    break
                step *= 0.5
            else:
                break
            moved = abs(trial - m_best)
            m_best, best = trial, c
            if moved <= 1e-4 * max(abs(m_best), h):
                break
        e, g = self._slope(fault, m_best, h)
        return self._with_drift(fault, m_best, e, g, eff.unit)

    def _with_drift(self, fault: str, m: float, e: np.ndarray, g: np.ndarray, unit: str) -> Estimate:
        """The magnitude m + d0 + d1·τ (τ: time from the window's centre) that best explains e(m),
        linearised at m (exact for a linear entry): a fault may grow over the window (a ramp)."""
        tg = g * self.tau
        A = np.stack([g.reshape(-1), tg.reshape(-1)], axis=1)
        (d0, d1), *_ = np.linalg.lstsq(A, -e.reshape(-1), rcond=None)
        res = e + d0 * g + d1 * tg
        return self._estimate(fault, m + float(d0), res, g, unit, float(d1))

    def _estimate(self, fault: str, m: float, e: np.ndarray, g: np.ndarray, unit: str,
                  slope: float = 0.0) -> Estimate:
        p = self.alarmed
        n_p = int(p.sum())
        gp = float(np.sum(g[p] ** 2))
        delta = float(np.sqrt(n_p / gp)) if gp > 0 and n_p else np.inf
        e0p = float(np.sum(self.e0[p] ** 2))
        explained = float(np.clip(1.0 - float(np.sum(e[p] ** 2)) / e0p, 0.0, 1.0)) if e0p > 0 else 0.0
        return Estimate(fault, m, m - delta, m + delta, explained, float(np.sum(e * e)), unit, slope,
                        float(np.sum(self.e0 * self.e0)))

    def fit_joint(self, faults: Sequence[str], start: Sequence[Estimate]) -> tuple[tuple[float, ...], float, float]:
        """One magnitude per fault of a multiple-fault diagnosis, jointly (linearised at each
        fault's own estimate): (magnitudes, cost J, explained share of the alarmed residuals)."""
        e = self._e(self.s.r0)
        cols, ms = [], []
        for f, est in zip(faults, start, strict=True):
            g = self.signature(f, est.magnitude)
            r_m = self._e(self.s.residuals(f, est.magnitude))
            e = e + (r_m - self.e0) - est.magnitude * g  # the offset of a nonlinear entry at m̂
            cols.append(g.reshape(-1))
            ms.append(est.magnitude)
        A = np.stack(cols, axis=1)
        b = -e.reshape(-1)
        sol, *_ = np.linalg.lstsq(A, b, rcond=None)
        res = e.reshape(-1) + A @ sol
        p = self.alarmed.reshape(-1)
        e0p = float(np.sum(self.e0.reshape(-1)[p] ** 2))
        explained = float(np.clip(1.0 - float(np.sum(res[p] ** 2)) / e0p, 0.0, 1.0)) if e0p > 0 else 0.0
        return tuple(float(x) for x in sol), float(np.sum(res * res)), explained


#: Candidates whose cost is within this fraction of the best one's are not told apart by the
#: data (at a steady operating point a resistance and a voltage bias, a friction and an encoder
#: bias, a radius and an external force each give a constant offset): they keep the FSM's order,
#: exact signatures first.
TIE = 0.25


def tied(e: Estimate, best: Estimate) -> bool:
    """Whether the data cannot tell ``e`` from ``best`` (the least-cost estimate of the same fit):
    its cost is within :data:`TIE` of the best one's, and it removes at least 1 − TIE of the cost
    the best one removes, J(0) − J(m̂). The second condition matters only when the best candidate
    leaves more than half of J(0) unexplained — residuals of the cost that are not in alarm but
    noisy (a time base from jittered receive stamps) — where costs within TIE of each other would
    tie a candidate that explains nothing with the one that explains the alarm."""
    if e.cost > best.cost * (1.0 + TIE) + 1e-12:
        return False
    gain = best.base - best.cost
    return not gain > 0.0 or e.base - e.cost >= (1.0 - TIE) * gain - 1e-12


#: A candidate that explains at least this share of the alarmed residuals' energy explains the
#: alarm; such candidates lead over those that only lower the cost elsewhere (by fitting the noise
#: of residuals that are not in alarm).
EXPLAINS = 0.5


def leading(est: Sequence[Estimate]) -> list[int]:
    """The indices of the estimates that lead: those :func:`tied` with the least-cost one among
    the candidates that explain the alarm (``explained`` ≥ :data:`EXPLAINS`; every candidate when
    none does)."""
    pool = [k for k, e in enumerate(est) if e.explained >= EXPLAINS] or list(range(len(est)))
    best = est[min(pool, key=lambda k: est[k].cost)]
    return [k for k in pool if tied(est[k], best)]


def rank(fitter: Fitter, candidates: Sequence[str], exact: Iterable[str] = ()) -> tuple[Estimate, ...]:
    """Every candidate fitted, most likely first: the :func:`leading` ones in the order given
    (``exact``: the candidates whose signature equals the alarm pattern, before the others), then
    those that explain the alarm by least cost J(m̂), then the others by least cost."""
    est = [fitter.fit(f) for f in candidates]
    if not est:
        return ()
    lead = set(leading(est))
    exact = set(exact)

    def key(i: int) -> tuple:
        e = est[i]
        if i in lead:
            return (0, e.fault not in exact, i, 0.0)
        return (1, e.explained < EXPLAINS, 0, e.cost, i)

    return tuple(est[i] for i in sorted(range(len(est)), key=key))


#: Step times tried at most when a sensor fault is fitted on its onset.
_STEP_GRID = 25


def onset_cost(fitter: Fitter, fault: str, step_times: np.ndarray, m_hat: float = 0.0) -> float:
    """J of a fault fitted as a step on the onset window of ``fitter``, the least over the step
    times tried (a coarse grid of at most :data:`_STEP_GRID` times, then every sample around its
    best). A sensor's step goes through the filters with the signal (a wheel-encoder step moves
    θ̇s, hence the slip, at once; a motor-encoder step moves θ̈e; a motor-encoder bias −N·b giving
    the same twist as a wheel-encoder bias b does neither of the other's); a parameter's or a
    force's change, taken at its steady estimate ``m_hat`` (exact there) and linearised around
    it, starts at the step time."""
    h = fitter._probe(fault)
    e0 = fitter.e0
    sensor = fault_model.effect(split_fault(fault)[0]).kind == "sensor"
    if not sensor:
        d = fitter._e(fitter.s.residuals(fault, m_hat)) - e0 if m_hat else np.zeros_like(e0)
        g = (fitter._e(fitter.s.residuals(fault, m_hat + h)) - e0 - d) / h
        t = fitter.s.log.time

    def fit(base: np.ndarray, g: np.ndarray) -> float:
        gg = float(np.sum(g * g))
        if not gg > 0.0:
            return float(np.sum(base ** 2))
        r = base - (float(np.sum(base * g)) / gg) * g
        return float(np.sum(r * r))

    def cost(ts: float) -> float:
        if sensor:
            return fit(e0, (fitter._e(fitter.s.residuals(fault, h, float(ts))) - e0) / h)
        on = fitter.s.smoothed_step(t >= ts)[fitter.s.window]  # (n, 3, 1): each ARR's filter
        return fit(e0 + on * d, on * g)

    times = np.asarray(step_times, dtype=float)
    stride = max(1, int(np.ceil(times.size / _STEP_GRID)))
    costs = {j: cost(times[j]) for j in range(0, times.size, stride)}
    best = min(costs, key=costs.__getitem__)
    for j in range(max(0, best - stride + 1), min(times.size, best + stride)):
        if j not in costs:
            costs[j] = cost(times[j])
    return min(costs.values())

"""Fault signatures by the engine itself: the residuals a fault hypothesis leaves on a stretch of log.

For a candidate fault and a magnitude m, :class:`Stretch` re-evaluates the residual engine
(:func:`bgfdi_cli.residuals.evaluate`) on the stretch of the log around the alarm window, with the
inputs corrected as the model says the fault enters them (:mod:`bgfdi_cli.model.faults`): a
parameter θ + m, a sensor signal − m, an external force through the tire term. The result r(m) is
what the residuals would be if the hypothesis were true: zero-mean (inside the envelopes) when it
is. r(0) is the diagnosis's own residual (the stretch carries a margin of the filters' support on
both sides, so the window's samples see the same filter taps as in the whole log).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from bgfdi_cli import WHEELS, model
from bgfdi_cli.config import VehicleConfig
from bgfdi_cli.isolation._names import split_fault
from bgfdi_cli.logs import Log
from bgfdi_cli.model import faults as fault_model
from bgfdi_cli.params import ParameterSet


def crop_log(log: Log, lo: int, hi: int) -> Log:
    """The samples ``lo:hi`` of a log (every per-sample array sliced; masked intervals dropped)."""
    sl = slice(lo, hi)
    return dataclasses.replace(
        log, time=log.time[sl], voltage=log.voltage[sl], current=log.current[sl],
        motor_angle=log.motor_angle[sl], wheel_angle=log.wheel_angle[sl],
        vehicle={k: v[sl] for k, v in log.vehicle.items()}, valid=log.valid[sl], masked=(),
        vehicle_valid={k: v[sl] for k, v in log.vehicle_valid.items()})


def wheel_theta(params: ParameterSet, wheel: str) -> dict[str, float]:
    """The chain parameters and ``rho`` of one wheel (the values the model's corrections use)."""
    w = WHEELS.index(wheel)
    theta = {k: float(params.nominal(k)[w]) for k in model.CHAIN_KEYS}
    theta["rho"] = float(params.rho()[w])
    return theta


class Stretch:
    """The residual engine on samples ``[lo − margin, hi + margin)`` of a log, read on ``[lo, hi)``.

    log : the diagnosed log (uniform time base); params, cfg : as diagnosed; differentiator,
    filter_s : the diagnosis's (the same filters); lo, hi : the fit window [samples];
    margin : samples on each side (≥ the widest filter support).
    """

    def __init__(self, log: Log, params: ParameterSet, cfg: VehicleConfig, differentiator: str,
                 filter_s: float, lo: int, hi: int, margin: int) -> None:
        from bgfdi_cli.residuals import evaluate

        self._evaluate = evaluate
        self.c0 = max(0, lo - margin)
        c1 = min(log.n, hi + margin)
        self.log = crop_log(log, self.c0, c1)
        self.params = params
        self.cfg = cfg
        self.differentiator = differentiator
        self.filter_s = filter_s
        self.window = slice(lo - self.c0, hi - self.c0)
        base = self._run(self.log, params)
        self.r0 = base.r[self.window]
        self.a = base.a[self.window]
        self.ok = ~base.masked[self.window] & np.isfinite(self.r0) & np.isfinite(self.a) & (self.a > 0)
        self._cache: dict[tuple[str, float], np.ndarray] = {}

    def _run(self, log: Log, params: ParameterSet, wheels: tuple[int, ...] | None = None):  # noqa: ANN202
        return self._evaluate(log, params, self.cfg, differentiator=self.differentiator,
                              filter_s=self.filter_s, structured=False, wheels=wheels)

    def _one_wheel(self, log: Log, params: ParameterSet, w: int) -> np.ndarray:
        """r on the window with only wheel ``w`` re-evaluated (a hypothesis on that wheel's
        parameters or sensors changes no other wheel's residuals): the full run's bits."""
        out = np.array(self.r0, copy=True)
        out[:, :, w] = self._run(log, params, (w,)).r[self.window][:, :, w]
        return out

    def smoothed_step(self, on: np.ndarray) -> np.ndarray:
        """A step (``on``: bool, shape (n_stretch,)) as each ARR's filter sees it, shape
        (n_stretch, 3, 1): r1's E₀ (R1_SCALE·σ), r2's F₀, r3's F₀ applied twice — the time scales
        of :attr:`bgfdi_cli.residuals.ResidualSet.time_scales` (a parameter that changes at once
        moves its term's product θ·x at once, which the residual sees filtered)."""
        from bgfdi_cli.residuals import R1_SCALE, Differentiator

        dt = self.log.dt
        F = Differentiator(self.differentiator, dt, self.filter_s)
        E = Differentiator(self.differentiator, dt, R1_SCALE * self.filter_s)
        x = np.asarray(on, dtype=float)
        (f0,) = F.apply(x, (0,))
        (e0,) = E.apply(x, (0,))
        (g0,) = F.apply(f0, (0,))
        levels = {"r1": e0, "r2": f0, "r3": g0}
        return np.stack([levels[a.name] for a in model.ARRS], axis=1)[:, :, None]

    def theta(self, fault: str) -> Mapping[str, float]:
        """The parameters of the fault's wheel (the first wheel for a vehicle-level fault)."""
        wheel = split_fault(fault)[1]
        return wheel_theta(self.params, wheel or WHEELS[0])

    def residuals(self, fault: str, m: float, step_s: float | None = None) -> np.ndarray:
        """r(m) on the window, shape (n_window, 3, 4): the residuals under the hypothesis
        "``fault`` has magnitude m" (m = 0: the diagnosis's residuals). ``step_s``: a sensor
        fault that starts at that time [s] (a step: its transient through the filters is in r(m));
        None: present over the whole stretch."""
        if m == 0.0:
            return self.r0
        key = (fault, float(m), step_s)
        got = self._cache.get(key)
        if got is None:
            got = self._cache[key] = self._corrected(fault, float(m), step_s)
        return got

    def _corrected(self, fault: str, m: float, step_s: float | None = None) -> np.ndarray:
        target, wheel = split_fault(fault)
        eff = fault_model.effect(target)
        log, params = self.log, self.params
        if eff.kind == "force":
            assert wheel is not None
            w = WHEELS.index(wheel)
            out = np.array(self.r0, copy=True)
            for name, change in fault_model.force_change(float(params.rho()[w]), m).items():
                out[:, model.RESIDUALS.index(name), w] += change
            return out
        if eff.kind == "parameter":
            assert wheel is not None
            theta = fault_model.corrected_parameter(wheel_theta(params, wheel), target, m)
            wm = params.wheels[wheel]
            if target == "rho":
                wm = dataclasses.replace(wm, rho=theta["rho"])
            else:
                wm = dataclasses.replace(wm, params=wm.params.replace(**{target: theta[target]}))
            return self._one_wheel(log, params.with_wheel(wheel, wm), WHEELS.index(wheel))
        else:
            on = log.time >= step_s if step_s is not None else np.ones(log.n, dtype=bool)
            if eff.vehicle:
                v = np.array(log.vehicle[target], dtype=float, copy=True)
                v[on] = fault_model.corrected_signal(v[on], target, m)
                log = dataclasses.replace(log, vehicle={**log.vehicle, target: v})
            else:
                assert wheel is not None
                w = WHEELS.index(wheel)
                x = np.array(getattr(log, target), dtype=float, copy=True)
                x[on, w] = fault_model.corrected_signal(x[on, w], target, m)
                return self._one_wheel(dataclasses.replace(log, **{target: x}), params, w)
        return self._run(log, params).r[self.window]

"""The recursive estimators of identification: RLS with forgetting (memory 30 s) or the paper's
normalized gradient (eq. (11), Λ = γ·(ΨᵀΨ/n)⁻¹, γ = 100) on each regression of one wheel,
through its runs in order, from the configured chain; the final value is the estimate and the
converged second half of the trajectory widens the structured bounds (docs/design.md §5).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bgfdi_cli.config import CHAIN_KEYS
from bgfdi_cli.identification._estimators import (
    _gradient3,
    _gradient4,
    _mean_squares,
    _scaled_columns,
    forgetting_factor,
    gradient_gain,
)
from bgfdi_cli.identification._regressors import EQ_COLUMNS
from bgfdi_cli.identification._results import IdentifySettings
from bgfdi_cli.identification._rls_unrolled import rls3_columns, rls4_columns
from bgfdi_cli.identification._structured import WheelFit, structured_bounds
from bgfdi_cli.identification._windows import LiftRun
from bgfdi_cli.model import REGRESSIONS

#: the kernels unrolled for the regressions' sizes (regressor columns + intercept)
_GRADIENT = {4: _gradient4, 3: _gradient3}
_RLS = {4: rls4_columns, 3: rls3_columns}


def _columns(regs: Sequence[LiftRun], eq: int, j: int) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """The columns of Ψ (contiguous, (m,) each) and Υ of regression eq for wheel j over the runs,
    in order."""
    p = len(EQ_COLUMNS[eq])
    if len(regs) == 1:
        r = regs[0]
        return (tuple(np.ascontiguousarray(r.column(eq, c, j)) for c in range(p)),
                np.ascontiguousarray(r.lhs(eq, j)))
    cols = tuple(np.concatenate([r.column(eq, c, j) for r in regs]) for c in range(p))
    return cols, np.concatenate([r.lhs(eq, j) for r in regs])


def recursive_regression(cols: tuple[np.ndarray, ...], y: np.ndarray, theta0: np.ndarray, method: str,
                         dt: float, st: IdentifySettings) -> tuple[np.ndarray, np.ndarray]:
    """The recursive estimator on one regression, columns c of Ψ RMS-normalized (c / s): returns
    (trajectory (p, n) in normalized coordinates, s (p,)); trajectory / s[:, None] is the estimate.

    The operations of :func:`rls_batch` / :func:`gradient_batch` on ``psi / s`` with
    ``s = sqrt(mean(psi², axis=0))`` of the stacked Ψ (bit for bit)."""
    p = len(cols)
    ms = np.empty(p)
    _mean_squares(cols, ms)
    scale = np.sqrt(ms)
    scale = np.where(scale > 0, scale, 1.0)
    th0 = theta0 * scale
    if p not in _GRADIENT:
        raise AssertionError(f"the recursive kernels are unrolled for {sorted(_GRADIENT)} parameters, "
                             f"a regression of the model has {p}")
    out = np.empty((p, y.shape[0]))  # parameter-major: the callers read it by parameter
    if method == "rls":
        P0 = np.eye(p) * 1e3 * np.mean(y * y)
        _RLS[p](*cols, scale, y, th0, P0, forgetting_factor(dt, st.rls_memory_s), out)
        return out, scale
    A = np.empty((y.shape[0], p))
    _scaled_columns(cols, scale, A)
    _GRADIENT[p](A, y, th0, dt, gradient_gain(A, st.gradient_gamma), out)
    return out, scale


def recursive_wheel(j: int, fit: WheelFit, init: Sequence[np.ndarray], st: IdentifySettings, dt: float,
                    floors: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Wheel j's recursive estimate Θ (8,), its structured bounds δ̄ (8,) and the trajectory trace
    (time (k,), Θ (k, 8), at most about 4000 points)."""
    traj = [recursive_regression(*_columns(fit.runs, eq, j), init[eq], st.method, dt, st)
            for eq in range(len(REGRESSIONS))]
    n_tr = traj[0][0].shape[1]
    # physical trajectories with the final normalizers (ke, K: the ratios converge individually):
    # θ = (ratio trajectory / s)·θn,final, only for the rows needed
    final: dict[str, float] = {}
    for reg, (T, S) in zip(REGRESSIONS, traj, strict=True):
        for c, p in enumerate(reg.parameters):
            final[p] = T[c, -1] / S[c] if reg.normalizer is None else T[c, -1] / S[c] * final[reg.normalizer]

    def phys(rows: slice) -> np.ndarray:
        # column-major: structured_bounds reduces it column by column
        h = len(range(*rows.indices(n_tr)))
        out = np.empty((h, 8), order="F")
        for reg, (T, S) in zip(REGRESSIONS, traj, strict=True):
            for c, p in enumerate(reg.parameters):
                col = out[:, CHAIN_KEYS.index(p)]
                np.divide(T[c, rows], S[c], out=col)
                if reg.normalizer is not None:
                    np.multiply(col, final[reg.normalizer], out=col)
        return out

    theta = phys(slice(n_tr - 1, n_tr))[0]
    offsets = np.cumsum([0.0] + [r.time[-1] - r.time[0] + dt for r in fit.runs[:-1]])
    tt = np.concatenate([r.time - r.time[0] + o for r, o in zip(fit.runs, offsets, strict=True)])
    step = max(1, n_tr // 4000)
    trace = (tt[::step], phys(slice(None, None, step)))
    delta = structured_bounds(theta, fit.rel, fit.windows, fit.windows_rel, phys(slice(n_tr // 2, None)),
                              floors)
    return theta, delta, trace

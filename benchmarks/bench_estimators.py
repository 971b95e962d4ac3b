"""Estimator kernels of identification on the production workload: the columns of one wheel of a
10-minute, 500 Hz lift log (the package's simulator, filtered as ``identify`` filters it).

Each fixed-shape kernel kept beside a general one is timed against it (ratio general / kept, the
reason it is kept: ≥ 1.5×):

* the window statistics ``_window_grams`` (three regressions of 3, 3, 2 columns fused in one pass)
  against a general kernel over the model's term lists (columns and accumulators in arrays,
  written here), and against ``ls_stats`` (the general Gram kernel) on the stacked Ψ of each
  window; and the fused kernel in blocks of 65,536 samples, its sums continued from block to
  block (identify's path for long runs), against one pass over the run;
* the normalized gradient unrolled for p = 4 and p = 3 against ``gradient_batch``;
* RLS unrolled for p = 4 and p = 3 straight from the columns (``_rls_unrolled``) against what
  identify would run without them: the normalized copy of Ψ, ``rls_batch``, the trajectory by
  parameter.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from numba import njit


def _best(fn, repeat: int = 5) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


@njit(cache=False, nogil=True)
def general_window_grams(src, cols, npar, lhs, gain, whole, idx, bounds, G, b, yy):  # noqa: ANN001
    """The window statistics over any regressions: src a tuple of (n,) columns, cols (E, P) the
    source of each regressor column (−1: the intercept), npar (E,), lhs (E,), gain (E,),
    whole (E,) also summed over the whole run (row nw). Same sums, same order."""
    E, P = cols.shape
    nw = bounds.shape[0] - 1
    x = np.empty(P)
    aG = np.zeros((E, P, P))
    ab = np.zeros((E, P))
    ay = np.zeros(E)
    fG = np.zeros((E, P, P))
    fb = np.zeros((E, P))
    fy = np.zeros(E)
    for w in range(nw):
        aG[:] = 0.0
        ab[:] = 0.0
        ay[:] = 0.0
        for q in range(bounds[w], bounds[w + 1]):
            k = idx[q]
            for e in range(E):
                p = npar[e]
                for a in range(p):
                    c = cols[e, a]
                    x[a] = src[c][k] if c >= 0 else 1.0
                y = gain[e] * src[lhs[e]][k]
                ay[e] += y * y
                for a in range(p):
                    ab[e, a] += x[a] * y
                    for c in range(a, p):
                        aG[e, a, c] += x[a] * x[c]
                if whole[e]:
                    fy[e] += y * y
                    for a in range(p):
                        fb[e, a] += x[a] * y
                        for c in range(a, p):
                            fG[e, a, c] += x[a] * x[c]
        for e in range(E):
            for a in range(npar[e]):
                b[w, e, a] = ab[e, a]
                for c in range(a, npar[e]):
                    G[w, e, a, c] = aG[e, a, c]
                    G[w, e, c, a] = aG[e, a, c]
            yy[w, e] = ay[e]
    for e in range(E):
        if whole[e]:
            for a in range(npar[e]):
                b[nw, e, a] = fb[e, a]
                for c in range(a, npar[e]):
                    G[nw, e, a, c] = fG[e, a, c]
                    G[nw, e, c, a] = fG[e, a, c]
            yy[nw, e] = fy[e]


def run(workdir: Path) -> list[tuple[str, float, str]]:
    import dataclasses

    from bgfdi_cli import WHEELS, model
    from bgfdi_cli.config import load_config
    from bgfdi_cli.identification._estimators import (
        _gradient3,
        _gradient4,
        _mean_squares,
        _scaled_columns,
        gradient_batch,
        gradient_gain,
        ls_stats,
        rls_batch,
    )
    from bgfdi_cli.identification._recursive import _columns
    from bgfdi_cli.identification._regressors import default_sigma, filter_signals, kept_selection
    from bgfdi_cli.identification._rls_unrolled import rls3_columns, rls4_columns
    from bgfdi_cli.identification._windows import _window_grams, lift_run_stats
    from bgfdi_cli.params import ParameterSet
    from bgfdi_cli.simulation import measure, simulate

    cfg = load_config()
    rng = np.random.default_rng(2024)
    ps = ParameterSet.from_config(cfg)
    for w in WHEELS:
        p = cfg.chain.from_array(cfg.chain.as_array() * (1 + rng.uniform(-0.1, 0.1, 8)))
        ps = ps.with_wheel(w, dataclasses.replace(ps.wheels[w], params=p))
    log = measure(simulate(ps, "lift", duration=600.0, rate=500.0, seed=1), cfg.sensors, seed=1, lift=True)
    N, sigma = float(cfg.vehicle.N), default_sigma(log.dt)
    f = filter_signals(log, sigma, N)
    nw = 8
    run_ = lift_run_stats(log, N, sigma, f, lambda m: nw)
    _, idx, _ = kept_selection(log, sigma)
    m = idx.size
    bounds = np.linspace(0, m, nw + 1).astype(np.int64)
    rows: list[tuple[str, float, str]] = []
    where = f"wheel fl of a 10 min 500 Hz lift run ({m} samples), best of 5"

    # window statistics: the fused kernel, the general kernel, ls_stats on stacked Ψ
    x = f.wheel(0)
    regs = model.REGRESSIONS
    gains = np.array([N if r.lhs.geared else 1.0 for r in regs])
    ys = tuple(x(r.lhs.signal, r.lhs.order) for r in regs)
    cols = [tuple(x(t.signal, t.order) for t in r.columns) for r in regs]
    G = np.zeros((nw + 1, 3, 4, 4))
    b = np.zeros((nw + 1, 3, 4))
    yy = np.zeros((nw + 1, 3))
    def fused() -> None:  # the sums continue from G, b, yy: from zeros for one pass over the run
        for a in (G, b, yy):
            a.fill(0.0)
        _window_grams(ys, gains, *cols, idx, bounds, G, b, yy)

    t_fused = _best(fused)

    # the same sums in blocks of 65,536 kept samples, continued from block to block (identify's
    # path for long runs): the same bits, the cost of the cuts
    Gk, bk, yk = np.zeros_like(G), np.zeros_like(b), np.zeros_like(yy)

    def in_blocks() -> None:
        for a in (Gk, bk, yk):
            a.fill(0.0)
        for q0 in range(0, m, 1 << 16):
            part = idx[q0:q0 + (1 << 16)]
            _window_grams(ys, gains, *cols, part, np.clip(bounds - q0, 0, part.size), Gk, bk, yk)

    in_blocks()  # compile the slice signature
    t_blocks = _best(in_blocks)
    same_blocks = np.array_equal(G, Gk) and np.array_equal(b, bk) and np.array_equal(yy, yk)
    keys = sorted({(t.signal, t.order) for r in regs for t in (r.lhs, *r.columns)})
    src = tuple(x(*k) for k in keys)
    P = max(len(r.columns) for r in regs) + 1
    gcols = np.full((len(regs), P), -1, dtype=np.int64)
    for e, r in enumerate(regs):
        gcols[e, :len(r.columns)] = [keys.index((t.signal, t.order)) for t in r.columns]
    npar = np.array([len(r.columns) + 1 for r in regs])
    lhs = np.array([keys.index((r.lhs.signal, r.lhs.order)) for r in regs])
    whole = np.array([a.tire is not None for a in model.ARRS])
    G2, b2, y2 = np.zeros_like(G), np.zeros_like(b), np.zeros_like(yy)
    general_window_grams(src, gcols, npar, lhs, gains, whole, idx, bounds, G2, b2, y2)  # compile
    t_general = _best(lambda: general_window_grams(src, gcols, npar, lhs, gains, whole, idx, bounds, G2, b2, y2))
    same = np.array_equal(G, G2) and np.array_equal(b, b2) and np.array_equal(yy, y2)

    def stacked() -> None:
        for eq in range(len(regs)):
            psi, y = run_.psi(eq, 0), run_.lhs(eq, 0)
            for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
                ls_stats(psi[lo:hi], y[lo:hi])
            if whole[eq]:
                ls_stats(psi, y)

    stacked()
    t_stacked = _best(stacked)
    rows.append(("estimators: window Gram, general / fused kernel", t_general / t_fused,
                 f"fused {1e3 * t_fused:.1f} ms, general {1e3 * t_general:.1f} ms (bit-identical: {same}); "
                 f"{where}; kept if ≥ 1.5"))
    rows.append(("estimators: window Gram in blocks of 65,536 / whole run", t_blocks / t_fused,
                 f"blocks {1e3 * t_blocks:.1f} ms, whole {1e3 * t_fused:.1f} ms (bit-identical: {same_blocks})"))
    rows.append(("estimators: window Gram, ls_stats on stacked Ψ / fused", t_stacked / t_fused,
                 f"stacking Ψ and the general Gram kernel per window {1e3 * t_stacked:.1f} ms"))

    # recursive estimators on the RMS-scaled stacked Ψ, as identify runs them
    for eq in (0, 2):
        c, y = _columns([run_], eq, 0)
        p = len(c)
        ms = np.empty(p)
        _mean_squares(c, ms)
        s = np.sqrt(ms)
        A = np.empty((y.size, p))
        _scaled_columns(c, s, A)
        th0 = np.ones(p)
        Lam = gradient_gain(A, 100.0)
        out = np.empty((p, y.size))
        unrolled = _gradient4 if p == 4 else _gradient3
        t_un = _best(lambda A=A, y=y, th0=th0, Lam=Lam, out=out, un=unrolled: un(A, y, th0, log.dt, Lam, out))
        t_gen = _best(lambda A=A, y=y, th0=th0, Lam=Lam: gradient_batch(A, y, th0, log.dt, Lam, 1))
        rows.append((f"estimators: gradient p = {p}, gradient_batch / unrolled", t_gen / t_un,
                     f"unrolled {1e3 * t_un:.1f} ms, gradient_batch {1e3 * t_gen:.1f} ms; {where}; kept if ≥ 1.5"))
        P0 = np.eye(p) * 1e3 * np.mean(y * y)
        rls_un = rls4_columns if p == 4 else rls3_columns

        def general(c=c, s=s, y=y, th0=th0, P0=P0, p=p):
            # what identify would run without the unrolled kernels: the normalized copy of Ψ,
            # the general recursion, the trajectory read by parameter
            A = np.empty((y.size, p))
            _scaled_columns(c, s, A)
            return np.ascontiguousarray(rls_batch(A, y, th0, P0, 0.9999)[0].T)

        t_gen = _best(general)
        t_un = _best(lambda c=c, s=s, y=y, th0=th0, P0=P0, out=out, un=rls_un: un(*c, s, y, th0, P0, 0.9999, out))
        same = bool(np.array_equal(general(), out))
        rows.append((f"estimators: rls p = {p}, rls_batch on Ψ/s / unrolled from the columns", t_gen / t_un,
                     f"unrolled {1e3 * t_un:.1f} ms, general {1e3 * t_gen:.1f} ms (bit-identical: {same}); "
                     f"{where}; kept if ≥ 1.5"))
    return rows

"""The identification report's comparison with a ground truth: each identified parameter against
the simulated plant's true value, its error and whether the ±δ̄ band of the identification
covers it."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.model import CHAIN_KEYS
from bgfdi_cli.report._draw import text_block
from bgfdi_cli.report._style import A4_LANDSCAPE, C_ALARM, C_RES

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from bgfdi_cli.identification import IdentificationResult


def truth_rows(res: IdentificationResult, true: Mapping[str, Mapping[str, float]]
               ) -> list[tuple[str, str, float, float, float, float]]:
    """(wheel, parameter, identified, true, error [%], δ̄ [%]) of each parameter that has a true
    value, wheels and parameters in their fixed order (ρ after the chain's eight when both sides
    give it)."""
    rows = []
    for w in WHEELS:
        r = res.wheels.get(w)
        tw = true.get(w)
        if r is None or tw is None:
            continue
        pairs = [(k, float(getattr(r.params, k)), float(getattr(r.delta, k))) for k in CHAIN_KEYS]
        if r.rho is not None:
            pairs.append(("rho", float(r.rho), float(r.delta_rho or 0.0)))
        for k, est, d in pairs:
            if k in tw and tw[k] != 0:
                rows.append((w, k, est, float(tw[k]), 100.0 * (est - tw[k]) / abs(tw[k]), 100.0 * d))
    return rows


def page_truth(res: IdentificationResult, true: Mapping[str, Mapping[str, float]], source: str) -> Figure:
    """Identified against true values: the error of each parameter relative to its δ̄ (inside the
    band: |error| ≤ δ̄), and the table of numbers."""
    from matplotlib.figure import Figure

    rows = truth_rows(res, true)
    fig = Figure(figsize=A4_LANDSCAPE)
    fig.suptitle("Comparison with the ground truth", fontsize=11, weight="bold", x=0.04, ha="left")
    fig.text(0.04, 0.915, f"true parameters of the simulated plant from {source}", fontsize=7)
    ax = fig.add_axes((0.06, 0.12, 0.4, 0.74))
    keys = list(dict.fromkeys(k for _, k, *_ in rows))
    markers = dict(zip(WHEELS, ("o", "s", "^", "D"), strict=True))
    for w in WHEELS:
        sel = [(keys.index(k), e / d if d > 0 else np.nan) for ww, k, _, _, e, d in rows if ww == w]
        if sel:
            xs, ys = zip(*sel, strict=True)
            ax.plot(np.asarray(xs) + 0.12 * (WHEELS.index(w) - 1.5), ys, markers[w], ms=4, label=w,
                    color=C_RES, markerfacecolor="none" if w in ("fr", "rr") else C_RES)
    ax.axhspan(-1.0, 1.0, color="C1", alpha=0.2, label="inside ±δ̄")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xticks(range(len(keys)), keys)
    ax.set_xlim(-0.6, len(keys) - 0.4)
    ax.set_ylabel("(identified − true) / (δ̄ · true)")
    ax.set_title("error of each parameter in units of its δ̄", loc="left")
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.04), ncol=5, frameon=False)
    outside = [f"{k}_{w}" for w, k, _, _, e, d in rows if abs(e) > d]
    lines = [f"{'wheel':5} {'param':5} {'identified':>12} {'true':>12} {'error %':>9} {'δ̄ %':>7}  band"]
    lines += [f"{w:5} {k:5} {est:12.5g} {tv:12.5g} {e:9.3f} {d:7.3f}  {'inside' if abs(e) <= d else 'OUTSIDE'}"
              for w, k, est, tv, e, d in rows]
    text_block(fig, 0.52, 0.87, lines, font={"size": 6.2})
    verdict = (f"{len(rows) - len(outside)} of {len(rows)} true values inside their ±δ̄ band"
               + (f"; outside: {', '.join(outside[:8])}{' …' if len(outside) > 8 else ''}" if outside else ""))
    fig.text(0.04, 0.04, verdict, fontsize=8, color=C_ALARM if outside else "k")
    return fig

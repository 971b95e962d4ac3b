"""The identification report's road-calibration page (``identify --road``): the rolling radius of
each wheel with its bound, the speed uncertainty δv and the speed source's latency, each with what
it was estimated from."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.report._draw import text_block
from bgfdi_cli.report._style import C_RES, C_TRUTH

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from bgfdi_cli.identification import IdentificationResult


def has_road(res: IdentificationResult) -> bool:
    """Whether ``res`` holds a road calibration (a road drive among its sources)."""
    return any(role == "road" for role, _p, _h in res.sources)


def page_road(res: IdentificationResult, true: Mapping[str, Mapping[str, float]] | None) -> Figure:
    """ρw ± δ̄ρ per wheel (the true radius marked when a ground truth gives it), and the text of
    the road estimates with their sources and methods."""
    from matplotlib.figure import Figure

    from bgfdi_cli.report._style import A4_LANDSCAPE

    fig = Figure(figsize=A4_LANDSCAPE)
    fig.suptitle("Road calibration", fontsize=11, weight="bold", x=0.04, ha="left")
    ax = fig.add_axes((0.07, 0.12, 0.36, 0.72))
    rho = [(j, res.wheels[w].rho, res.wheels[w].delta_rho or 0.0) for j, w in enumerate(WHEELS)
           if w in res.wheels and res.wheels[w].rho is not None]
    if rho:
        j, r, d = (np.asarray(v, float) for v in zip(*rho, strict=True))
        ax.errorbar(j, 1e3 * r, yerr=1e3 * r * d, fmt="o", color=C_RES, capsize=4, ms=4, label="ρw ± δ̄ρ·ρw")
        if true is not None:
            tj = [(k, true[w]["rho"]) for k, w in enumerate(WHEELS) if "rho" in true.get(w, {})]
            if tj:
                ax.plot(*zip(*((k, 1e3 * v) for k, v in tj), strict=True), "x", color=C_TRUTH, ms=7,
                        label="true ρ (ground truth)")
        ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.01), ncol=2, frameon=False)
    else:
        ax.text(0.5, 0.5, "no rolling radius was calibrated", ha="center", transform=ax.transAxes)
    ax.set_xticks(range(len(WHEELS)), WHEELS)
    ax.set_xlim(-0.5, len(WHEELS) - 0.5)
    ax.set_ylabel("rolling radius ρ [mm]")
    ax.margins(y=0.25)
    roads = [Path(p).name + f"  sha256 {h[:12]}…" for role, p, h in res.sources if role == "road"]
    lines = ["from the road drive(s):", *(f"  {s}" for s in roads), ""]
    for w in WHEELS:
        r = res.wheels.get(w)
        if r is not None and r.rho is not None:
            tv = true.get(w, {}).get("rho") if true is not None else None
            extra = f"   true {1e3 * tv:.3f} mm, error {100 * (r.rho - tv) / tv:+.3f} %" if tv else ""
            lines.append(f"  ρ_{w} = {1e3 * r.rho:.3f} mm  ± {100 * (r.delta_rho or 0):.2f} %{extra}")
    lines += ["", "  ρw: median over cruise samples (|vw| > 1 m/s, |θ̇s| > 1 rad/s, |λ| < 0.005) of",
              "  vw/(θ̇s·(1 − λ)), vw the logged speed at the wheel, λ the slip the tire force needs",
              "  (force from the identified wheel-side equation, slip from the linear Burckhardt part);",
              "  δ̄ρ: margin × the largest deviation of a part's median from it (at least 0.2 %)", ""]
    if res.speed_uncertainty is not None:
        lines += [f"  speed uncertainty δv = {res.speed_uncertainty:.4f} m/s",
                  "    margin × the 99.9 % quantile of |vw − ρw·θ̇s·(1 − λ)| over those samples",
                  "    (at least the configured one)", ""]
    else:
        lines += ["  speed uncertainty δv: not estimated", ""]
    lat = getattr(res, "speed_latency", None)
    if lat is not None:
        lines += [f"  speed latency L = {1e3 * lat:.1f} ms (diagnose compensates it)",
                  "    the lag of the peak cross-correlation of the logged speed's and the wheels'",
                  "    mean ground speed's accelerations (above 1 m/s, refined below one sample)"]
    else:
        lines += ["  speed latency: not estimated"]
    text_block(fig, 0.5, 0.86, lines, font={"size": 7})
    return fig

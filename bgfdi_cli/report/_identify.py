"""PDF report of an identification (``bgfdi identify --report``); reads the result object only.

Pages: (1) summary — the sources, a table of the parameters with units per wheel (value, δ̄,
relative standard error), w̄ and their candidates, δ̄ as a heat map, the road estimates, notes;
(2–5) one page per wheel — convergence of the recursive estimate of each parameter (method
``rls`` or ``gradient``; the window estimates for ``ls``, those outside ±δ̄ and those excluded
from δ̄ marked), the fit of
each equation (Υ against Ψ·Θ̂ on the first run), and the super-twisting observer's unknown-input
estimates d̂1..d̂3 with ±w̄; then with road drives the road calibration (ρw ± δ̄ρ, δv, the speed
latency and what each came from), and with a ground truth that gives the simulated plant's true
parameters each identified value against its true one. Written atomically with fixed metadata
(no dates).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.model import CHAIN_KEYS
from bgfdi_cli.report._style import A4_LANDSCAPE, IDENTIFY_RC, PDF_METADATA

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from bgfdi_cli.identification import IdentificationResult
    from bgfdi_cli.truth import GroundTruth

_UNITS = {"L": "H", "R": "Ω", "ke": "V·s/rad", "Je": "kg·m²", "fe": "N·m·s/rad", "K": "N·m/rad",
          "Js": "kg·m²", "fs": "N·m·s/rad"}
_EQ = ("eq1  u = L·i' + R·i + ke·θ̇e  [V]", "eq2  i = (Je·θ̈e + fe·θ̇e + K·Δθ)/ke + c2  [A]",
       "eq3  N·Δθ = (Js·θ̈s + fs·θ̇s)/K + c3  [rad]")


def _summary(res: IdentificationResult) -> Figure:
    """Page 1: how the run was made, the parameters per wheel with units, δ̄ and standard errors
    as a table, δ̄ as a heat map, the unstructured bounds, the road estimates and the notes."""
    import textwrap

    from matplotlib.figure import Figure

    from bgfdi_cli.report._draw import text_block

    fig = Figure(figsize=A4_LANDSCAPE)
    fig.suptitle(f"bgfdi identify — method {res.method}, filter σ = {1e3 * res.sigma_s:.1f} ms, "
                 f"margin {res.settings.margin:g}", fontsize=11, weight="bold", x=0.04, ha="left")
    head = [f"{role}: {Path(p).name}  sha256 {h[:16]}…" for role, p, h in res.sources]
    wheels = [w for w in WHEELS if w in res.wheels]
    table = [f"{'':4}{'unit':>10}" + "".join(f"{w:>27}" for w in wheels), ""]
    for k in CHAIN_KEYS:
        cells = "".join(f"{getattr(res.wheels[w].params, k):>11.5g} ±{100 * getattr(res.wheels[w].delta, k):5.2f}%"
                        f" ({100 * getattr(res.wheels[w].rel_se, k):.2f})".rjust(27) for w in wheels)
        table.append(f"{k:4}{_UNITS.get(k, ''):>10}{cells}")
    if any(res.wheels[w].rho is not None for w in wheels):
        table.append(f"{'ρ':4}{'m':>10}" + "".join(
            (f"{res.wheels[w].rho:>11.5g} ±{100 * (res.wheels[w].delta_rho or 0):5.2f}%" if res.wheels[w].rho
             is not None else "—").rjust(27) for w in wheels))
    table += ["", "value ±δ̄ (relative standard error, %)", ""]
    for n, unit in enumerate(("V", "N·m", "N·m")):
        # "w̄" is two code points, one column wide: pad to the 14 columns of the labels above
        table.append(f"w̄{n + 1} [{unit}]".ljust(15) + "".join(f"{res.wheels[w].unstructured[n]:>27.4g}" for w in wheels))
    table.append("  candidates per wheel (observer, residual engine, encoders):")
    for w in wheels:
        r = res.wheels[w]
        table.append(f"  {w}: " + "; ".join(", ".join(f"{x:.3g}" for x in c)
                                           for c in (r.w_observer, r.w_residual, r.w_quantization)))
    text_block(fig, 0.04, 0.93, head, font={"size": 7})
    text_block(fig, 0.04, 0.86, table, font={"size": 7})
    ax = fig.add_axes((0.72, 0.5, 0.24, 0.36))
    dmat = np.array([[100 * getattr(res.wheels[w].delta, k) for w in wheels] for k in CHAIN_KEYS])
    ax.imshow(dmat, cmap="Oranges", aspect="auto", vmin=0.0)
    for (a, b), v in np.ndenumerate(dmat):
        ax.text(b, a, f"{v:.2f}", ha="center", va="center", fontsize=6.5,
                color="white" if v > 0.6 * dmat.max() else "k")
    ax.set_xticks(range(len(wheels)), wheels)
    ax.set_yticks(range(len(CHAIN_KEYS)), CHAIN_KEYS)
    ax.set_title("structured bounds δ̄ [%]", loc="left")
    extra: list[str] = []
    if res.speed_uncertainty is not None:
        extra.append(f"speed uncertainty δv = {res.speed_uncertainty:.4f} m/s (road calibration)")
    if getattr(res, "speed_latency", None) is not None:
        extra.append(f"speed latency L = {1000 * res.speed_latency:.1f} ms (road calibration; diagnose compensates it)")
    if res.notes:
        extra += ["", "notes:"] + [ln for n in res.notes for ln in textwrap.wrap(n, 150, initial_indent="- ",
                                                                                 subsequent_indent="  ")]
    text_block(fig, 0.04, 0.4, extra[:24], font={"size": 7})
    return fig


def _wheel_page(res: IdentificationResult, w: str) -> Figure:
    from matplotlib.figure import Figure

    r = res.wheels[w]
    tr = res.traces.get(w, {})
    fig = Figure(figsize=A4_LANDSCAPE)
    outer = fig.add_gridspec(2, 1, hspace=0.28, left=0.06, right=0.98, top=0.91, bottom=0.07,
                             height_ratios=(1.0, 1.0))
    top = outer[0].subgridspec(2, 4, hspace=0.75, wspace=0.35)
    low = outer[1].subgridspec(2, 3, hspace=0.75, wspace=0.25)
    fig.suptitle(f"wheel {w}: estimates, fits and unknown inputs", fontsize=11, weight="bold", x=0.04, ha="left")
    for k, key in enumerate(CHAIN_KEYS):
        ax = fig.add_subplot(top[k // 4, k % 4])
        nominal = getattr(r.params, key)
        if "trajectory" in tr:
            t, th = tr["trajectory"]
            ax.plot(t, th[:, k], lw=0.6, color="C0", label=res.method)
            ax.set_xlabel("time [s]")
        d = getattr(r.delta, key)
        lo, hi = sorted((nominal * (1 - 4 * d), nominal * (1 + 4 * d)))
        if "trajectory" not in tr:
            used = None if r.window_in_delta is None else r.window_in_delta[:, k]
            limit = None if r.window_rel_se_limit is None else getattr(r.window_rel_se_limit, key)
            _windows(ax, r.window_estimates[:, k], nominal, d, (lo, hi), used, limit)
            ax.set_xlabel("window")
        ax.axhline(nominal, color="k", lw=0.6)
        ax.axhspan(nominal * (1 - d), nominal * (1 + d), color="C1", alpha=0.2, label="±δ̄")
        ax.set_ylim(lo, hi)
        ax.set_title(f"{key} = {nominal:.4g} {_UNITS.get(key, '')}")
        ax.set_ylabel(_UNITS.get(key, ""))
    for eq, item in enumerate(tr.get("fit", [])):
        t, y, yh = item
        ax = fig.add_subplot(low[0, eq])
        ax.plot(t, y, lw=0.5, color="k", label="Υ")
        ax.plot(t, yh, lw=0.5, color="C3", ls="--", label="Ψ·Θ̂")
        ax.set_title(_EQ[eq])
        ax.set_xlabel("time [s]")
    if "observer" in tr:
        t, d = tr["observer"]
        for k, unit in enumerate(("V", "N·m", "N·m")):
            ax = fig.add_subplot(low[1, k])
            ax.plot(t, d[:, k], lw=0.5, color="C2")
            wk = r.unstructured[k]
            ax.axhline(wk, color="C3", lw=0.6)
            ax.axhline(-wk, color="C3", lw=0.6)
            ax.set_title(f"super-twisting d̂{k + 1} [{unit}], ±w̄{k + 1} = {wk:.3g}")
            ax.set_xlabel("time [s]")
    # one legend for the page, above the axes: none over the data
    seen: dict[str, object] = {}
    for a in fig.axes:
        for h, lab in zip(*a.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="upper right", bbox_to_anchor=(0.98, 0.995), ncol=len(seen),
                   frameon=False, fontsize=6.5)
    return fig


def _windows(ax: Any, est: np.ndarray, nominal: float, d: float, ylim: tuple[float, float],
             used: np.ndarray | None = None, limit: float | None = None) -> None:
    """Window estimates: those that entered δ̄ (``used``, shape (m,) bool; None: all) filled
    inside the ±δ̄ band, hollow red outside it; those excluded from δ̄ (their standard error is
    above ``limit``, relative, or too few windows resolve the parameter) grey crosses; beyond the
    axis drawn at its edge as a triangle pointing out (none lost, none clipped)."""
    x = np.arange(est.shape[0])
    used = np.ones(est.shape[0], dtype=bool) if used is None else np.asarray(used, dtype=bool)
    inside = np.abs(est - nominal) <= abs(d * nominal) * (1 + 1e-12)
    beyond = (est < ylim[0]) | (est > ylim[1])
    shown = ~beyond
    ax.plot(x[inside & used & shown], est[inside & used & shown], "o", ms=3, color="C0",
            label="window LS, inside ±δ̄")
    out = ~inside & used & shown
    if out.any():
        ax.plot(x[out], est[out], "o", ms=4, color="C3", markerfacecolor="none", label="window outside ±δ̄")
    excluded = ~used & shown
    if excluded.any():
        ax.plot(x[excluded], est[excluded], "x", ms=4, color="0.45", label="window excluded from δ̄")
    if not used.all():
        se = "" if limit is None else f"SE ≤ {100 * limit:.2g} %"
        note = (f"{int((~used).sum())} of {used.size} excluded (SE > {100 * limit:.2g} %)" if used.any() and se
                else f"{int((~used).sum())} of {used.size} excluded" if used.any()
                else f"no window in δ̄ (two with {se or 'a small SE'} needed):\nδ̄ from 3 SE or the floor")
        ax.text(0.99, 0.03, note, transform=ax.transAxes, ha="right", va="bottom", fontsize=5.5, color="0.35")
    for sel, y, m in ((beyond & (est > ylim[1]), ylim[1], "^"), (beyond & (est < ylim[0]), ylim[0], "v")):
        for group, color, label in ((sel & used, "C3", "window outside ±δ̄, beyond the axis"),
                                    (sel & ~used, "0.45", "window excluded from δ̄, beyond the axis")):
            if group.any():
                ax.plot(x[group], np.full(int(group.sum()), y), m, ms=4, color=color, clip_on=False, label=label)
    ax.set_xlim(-0.5, max(est.shape[0] - 0.5, 0.5))


def write_identify_report(res: IdentificationResult, path: str | os.PathLike[str], *,
                          truth: GroundTruth | None = None, truth_source: str = "") -> None:
    """Write the identification report of ``res`` to the PDF ``path`` atomically (deterministic
    bytes): a summary page, one page per wheel, and when ``truth`` (read from the file
    ``truth_source``) carries the simulated plant's true parameters, their comparison with the
    identified ones."""
    import matplotlib

    from bgfdi_cli._atomic import atomic_path
    from bgfdi_cli.report._fonts import lean_font_subsets

    with matplotlib.rc_context(IDENTIFY_RC), lean_font_subsets():
        from matplotlib.backends.backend_pdf import PdfPages

        from bgfdi_cli.report._draw import pin_empty_axis_labels
        from bgfdi_cli.report._identify_road import has_road, page_road

        with atomic_path(Path(path)) as tmp:
            with PdfPages(tmp, metadata=PDF_METADATA) as pdf:
                pages = [lambda: _summary(res)] + [lambda w=w: _wheel_page(res, w) for w in WHEELS]
                true = truth.true_parameters if truth is not None else None
                if has_road(res):
                    pages.append(lambda: page_road(res, true))
                if truth is not None and truth.true_parameters:
                    from bgfdi_cli.report._identify_truth import page_truth

                    pages.append(lambda: page_truth(res, true or {},
                                                    truth_source or "the ground truth"))
                for make in pages:
                    pdf.savefig(pin_empty_axis_labels(make()))

"""Pages 2–5 of the report: r1, r2, r3 of one wheel inside their ±a envelopes (paper Figs. 8–13),
alarm spans as bands along the time axis, masked spans hatched, ground-truth onsets marked.

The y-limits come from the envelope: an excursion far outside it (a large fault) is clipped at
the plot's edge and marked there, so the envelope is never squashed into a sliver. Beside each
residual, an inset zooms on its first alarm (the excursion's onset, the persistence until the
alarm is raised) or, without alarm, on its closest approach to the threshold."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from bgfdi_cli import WHEELS
from bgfdi_cli.model import RESIDUALS
from bgfdi_cli.report._binning import Binned, alarm_spans, mask_spans, pixel
from bgfdi_cli.report._downsample import interleave, max_downsample, minmax_downsample
from bgfdi_cli.report._draw import axes, fmt
from bgfdi_cli.report._marks import truth_in_log
from bgfdi_cli.report._style import C_ALARM, C_ENV, C_MASK, C_RES, C_TRUTH, NICE_STEPS, PAGE_SIZE

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import Diagnosis

UNITS = {"r1": "V", "r2": "N·m", "r3": "N·m"}
ARR_TITLES = {"r1": "r1 — electrical part (ARR1)", "r2": "r2 — motor mechanics (ARR2)",
              "r3": "r3 — wheel side (ARR3)"}


class WheelCanvas:
    """One Figure with the three residual axes, drawn again for each wheel page.

    Building a page's figure, axes and ticks costs more than drawing its data (each tick is a
    few artists), so the four wheel pages share one: the fixed parts (axes, labels, titles,
    locators, legends) are made once, and :func:`page_wheel` removes the data artists of the
    previous wheel before drawing the next one. A page drawn on a used canvas is the same as one
    drawn on a fresh canvas.
    """

    def __init__(self) -> None:
        fig = Figure(figsize=PAGE_SIZE)
        self.fig = fig
        self.title = fig.suptitle("", fontsize=13, weight="bold", x=0.04, ha="left")
        self.note = fig.text(0.04, 0.895, "", fontsize=7.5)
        gs = fig.add_gridspec(3, 2, width_ratios=(3.4, 1.0), hspace=0.35, wspace=0.14, left=0.07, right=0.98,
                              top=0.85, bottom=0.07)

        def make() -> list[Any]:
            main: list[Any] = []
            for k in range(3):
                main.append(fig.add_subplot(gs[k, 0], sharex=main[0] if main else None))
            for ax in main[:-1]:
                ax.tick_params(labelbottom=False)
            return main

        self.axes = axes(make)
        self.insets = axes(lambda: [fig.add_subplot(gs[k, 1]) for k in range(3)])
        for ax in self.insets:
            ax.tick_params(labelsize=6)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            ax.yaxis.set_major_locator(MaxNLocator(4))
        for ax, rk in zip(self.axes, RESIDUALS, strict=True):
            ax.set_ylabel(f"{rk} [{UNITS[rk]}]")
            ax.set_title(ARR_TITLES[rk], fontsize=9, loc="left")
        self.axes[-1].set_xlabel("time [s]")
        self.axes[-1].xaxis.set_major_locator(MaxNLocator(8, steps=NICE_STEPS))
        # one legend with and one without the fault-onset entry; the page shows one of them
        self.legends = {truth: fig.legend(handles=_legend_handles(truth), loc="upper left", ncol=7,
                                          frameon=False, fontsize=7, bbox_to_anchor=(0.035, 0.945))
                        for truth in (False, True)}
        self.drawn: list[Any] = []  # the data artists of the current page

    def clear(self) -> None:
        """Remove the previous page's data artists."""
        for artist in self.drawn:
            artist.remove()
        self.drawn.clear()
        for ax in self.insets:  # kept with their ticks (re-making them costs more than the data)
            ax.set_axis_on()
            ax.set_title("", loc="left")


def page_wheel(diag: Diagnosis, w_idx: int, b: Binned, canvas: WheelCanvas | None = None) -> Figure:
    """r1, r2, r3 of one wheel inside their ±a envelopes (paper Figs. 8–13), alarm bands, insets.

    ``canvas``: a :class:`WheelCanvas` to draw on (its previous page is cleared); a new one
    when None. Returns the canvas's Figure.
    """
    wheel = WHEELS[w_idx]
    cv = WheelCanvas() if canvas is None else canvas
    cv.clear()
    fig, axs, drawn = cv.fig, cv.axes, cv.drawn
    cv.title.set_text(f"Wheel {wheel}: residuals inside their adaptive envelopes ±a")
    mine = [a for a in diag.alarms if a.wheel == wheel]
    if mine:
        n_ep = {rk: sum(1 for a in mine if a.residual == rk) for rk in RESIDUALS}
        firsts = [min((a for a in mine if a.residual == rk), key=lambda a: a.start_s)
                  for rk in RESIDUALS if n_ep[rk]]
        note = "   ".join(f"{a.residual}: {n_ep[a.residual]} alarm(s), first at {fmt(a.start_s, 2)} s -> "
                           f"{' '.join(a.candidates) or '—'}" for a in firsts)
    else:
        note = "no alarm on this wheel"
    cv.note.set_text(note)
    cv.note.set_color(C_ALARM if mine else "k")
    t = diag.time
    t_end, t_bin = b.t_end, b.t_bin
    r_min, r_max = b.r_min[:, :, w_idx], b.r_max[:, :, w_idx]
    a_max, m_bins = b.a_max[:, :, w_idx], b.masked[:, :, w_idx]
    unavailable = {u.residual: u.reason for u in diag.unavailable}
    # this wheel's faults and the vehicle-level ones (no wheel)
    truth = [(n, s) for n, s, w in truth_in_log(diag) if w in (wheel, None)]
    for k, (ax, rk) in enumerate(zip(axs, RESIDUALS, strict=True)):
        name = f"{rk}_{wheel}"
        if t.size == 0 or np.isnan(r_min[:, k]).all():
            drawn.append(ax.text(0.5, 0.5, f"{name} unavailable: {unavailable.get(name, 'not computed')}",
                                 transform=ax.transAxes, ha="center", va="center", color=C_MASK))
            ax.set_yticks([])
            ax.set_ylim(0.0, 1.0)
            continue
        env = _hold_unmasked(a_max[:, k], m_bins[:, k])  # a ≥ 0, the max of a over each column
        drawn += _envelope(ax, t_bin, t_end, env)
        # masked columns (differentiator edges, standstill) are hatched, not drawn: their
        # transients would spike at the plot's edges
        lo_k = np.where(m_bins[:, k], np.nan, r_min[:, k])
        hi_k = np.where(m_bins[:, k], np.nan, r_max[:, k])
        x, y = interleave(t_bin, lo_k, hi_k, t_end)
        drawn += ax.plot(x, y, color=C_RES, linewidth=0.6)
        alarms = [e for e in diag.alarms if e.wheel == wheel and e.residual == rk]
        if alarms:
            drawn.append(ax.broken_barh(alarm_spans(alarms, t_end, pixel(b, float(t[0]))), (0, 0.05),
                                        transform=ax.get_xaxis_transform(), facecolor=C_ALARM, alpha=0.85))
        spans = mask_spans(t_bin, t_end, m_bins[:, k])
        if spans:
            drawn.append(ax.broken_barh(spans, (0, 1), transform=ax.get_xaxis_transform(), facecolor="none",
                                        edgecolor=C_MASK, hatch="///", linewidth=0))
        for _fname, onset in truth:
            drawn.append(ax.axvline(onset, color=C_TRUTH, linestyle="--", linewidth=1.0))
        bot, top = _ylim(r_min[:, k], r_max[:, k], env, m_bins[:, k])
        ax.set_ylim(bot, top)
        drawn += _clip_marks(ax, t_bin, lo_k, hi_k, bot, top, UNITS[rk])
        ax.yaxis.set_major_locator(MaxNLocator(5))
        drawn += _inset(cv.insets[k], diag, b, w_idx, k, alarms, truth)
    for fname, onset in truth:
        drawn.append(axs[0].annotate(f"{fname} onset", (onset, 1.0), xycoords=("data", "axes fraction"),
                                     xytext=(2, 2), textcoords="offset points", fontsize=7, color=C_TRUTH))
    if t.size:
        axs[-1].set_xlim(float(t[0]), t_end if t_end > t[0] else float(t[0]) + 1.0)
    else:
        axs[-1].set_xlim(0.0, 1.0)
    for with_truth, legend in cv.legends.items():
        legend.set_visible(with_truth == bool(truth))
    return fig


def _envelope(ax: Any, t_bin: np.ndarray, t_end: float, env: np.ndarray) -> list[Any]:
    """The band −a…+a, shaded, with its two edges drawn; the artists made.

    One polygon, filled and stroked (+a forward to ``t_end``, −a back): a third of the cost of
    a band and two lines. Its vertical ends lie on the axes' left and right edges (the x-limits
    are the log's span). With NaN or inf in ``env`` (a gap in the threshold), a band and two lines,
    which break there.
    """
    from matplotlib.patches import Polygon

    if not np.isfinite(env).all():
        return [ax.fill_between(t_bin, -env, env, color=C_ENV, alpha=0.18, linewidth=0),
                *ax.plot(t_bin, env, color=C_ENV, linewidth=0.7),
                *ax.plot(t_bin, -env, color=C_ENV, linewidth=0.7)]
    x = np.append(t_bin, t_end if t_end > t_bin[-1] else t_bin[-1])  # the last column to the end
    top = np.append(env, env[-1])
    xy = np.column_stack([np.concatenate([x, x[::-1]]), np.concatenate([top, -top[::-1]])])
    band = Polygon(xy, closed=True, facecolor=(*to_rgb(C_ENV), 0.18), edgecolor=C_ENV, linewidth=0.7,
                   joinstyle="round")  # as a Line2D's: miter joins would spike on the zig-zag
    ax.add_artist(band)  # not add_patch: its data-limit update walks every segment in Python
    return [band]


#: the residual is shown up to this many times the largest envelope; beyond it is clipped and marked
CLIP_FACTOR = 2.5


def _ylim(lo: np.ndarray, hi: np.ndarray, env: np.ndarray, masked: np.ndarray) -> tuple[float, float]:
    """y-limits from the columns without masked samples (edge transients of the differentiator
    must not flatten the plot), covering ±a and the residual up to :data:`CLIP_FACTOR` times the
    largest a there (beyond it the residual is clipped, see :func:`_clip_marks`), 5 % margin."""
    keep = ~masked & ~np.isnan(lo)
    if not keep.any():
        keep = ~np.isnan(lo)
    # finite values only: an overflowing signal (|x| ~ 1e308) gives inf residuals and envelopes,
    # which matplotlib cannot use as limits; they are drawn clipped at the plot's edge
    ups = np.concatenate([hi[keep], env[keep]])
    downs = np.concatenate([lo[keep], -env[keep]])
    ups, downs = ups[np.isfinite(ups)], downs[np.isfinite(downs)]
    if ups.size == 0 or downs.size == 0:
        return -1.0, 1.0
    a_top = float(np.nanmax(env[keep][np.isfinite(env[keep])], initial=0.0))
    cap = CLIP_FACTOR * a_top if a_top > 0 else np.inf
    top = min(float(ups.max()), cap, 1e300)
    bot = max(float(downs.min()), -cap, -1e300)
    span = top - bot if top > bot else max(abs(top), 1.0)
    return bot - 0.1 * span, top + 0.05 * span  # room below for the alarm bands


def _hold_unmasked(env: np.ndarray, masked: np.ndarray) -> np.ndarray:
    """``env`` with each masked column given the value of the nearest unmasked column before it
    (after it at the start): the differentiator's edge transients in a would spike at the edges."""
    ok = ~masked
    if ok.all() or not ok.any():
        return env
    idx = np.where(ok, np.arange(env.size), -1)
    idx = np.maximum.accumulate(idx)
    idx[idx < 0] = int(np.argmax(ok))
    return env[idx]


def _clip_marks(ax: Any, t_bin: np.ndarray, lo: np.ndarray, hi: np.ndarray, bot: float, top: float,
                unit: str) -> list[Any]:
    """Markers on the plot's edge where the residual runs beyond the y-limits, and a note of how
    far it goes; the artists made."""
    with np.errstate(invalid="ignore"):
        over, under = hi > top, lo < bot
    if not (over.any() or under.any()):
        return []
    made: list[Any] = []
    if over.any():
        made += ax.plot(t_bin[over], np.full(int(over.sum()), top), linestyle="none", marker="^", ms=3,
                        color=C_ALARM, clip_on=False)
    if under.any():
        made += ax.plot(t_bin[under], np.full(int(under.sum()), bot), linestyle="none", marker="v", ms=3,
                        color=C_ALARM, clip_on=False)
    ext = [f"{float(np.nanmax(hi[over])):.3g}"] if over.any() else []
    ext += [f"{float(np.nanmin(lo[under])):.3g}"] if under.any() else []
    made.append(ax.text(0.995, 0.97, f"clipped (markers): r reaches {' and '.join(ext)} {unit}",
                        transform=ax.transAxes, ha="right", va="top", fontsize=7, color=C_ALARM,
                        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1}))
    return made


#: columns of an inset's min/max envelope: its ~2.3 in at the main plots' density (1200 over ~8 in)
INSET_BINS = 400


def _inset(ax: Any, diag: Diagnosis, b: Binned, w_idx: int, k: int, alarms: list[Any],
           truth: list[tuple[str, float]]) -> list[Any]:
    """The residual around its first alarm (onset, persistence, raised), or without alarm around
    its largest |r|/a outside masked samples, as a min/max envelope of :data:`INSET_BINS`
    columns (every sample's extreme on screen); the artists made."""
    t = diag.time
    if t.size < 2 or np.isnan(diag.residuals[:, k, w_idx]).all():
        ax.set_axis_off()
        return []
    r, a = diag.residuals[:, k, w_idx], diag.thresholds[:, k, w_idx]
    if alarms:
        first = min(alarms, key=lambda e: e.start_s)
        pers = first.start_s - first.onset_s
        pad = max(0.5, 2.0 * pers)
        t0, t1 = first.onset_s - pad, first.start_s + pad
        title = f"first alarm: onset {first.onset_s:.2f} s,\nraised {first.start_s:.2f} s ({pers:.2f} s persistence)"
    else:
        i = int(b.peak_at[k, w_idx])  # the first sample of the largest |r|/a outside masked samples
        if i < 0:
            ax.set_axis_off()
            return []
        t0, t1 = float(t[i]) - 1.0, float(t[i]) + 1.0
        title = f"no alarm; closest approach:\n|r| = {b.peak[k, w_idx]:.2f}·a at {t[i]:.2f} s"
    i0, i1 = int(np.searchsorted(t, t0)), int(np.searchsorted(t, t1, side="right"))
    made: list[Any] = []
    if i1 > i0:
        ts, rs, as_ = t[i0:i1], r[i0:i1], a[i0:i1]
        t_bin, r_lo, r_hi = minmax_downsample(ts, rs, INSET_BINS)
        a_hi = max_downsample(as_, INSET_BINS)
        made += _envelope(ax, t_bin, float(ts[-1]), a_hi)
        made += ax.plot(*interleave(t_bin, r_lo, r_hi, float(ts[-1])), color=C_RES, linewidth=0.7)
        x_lim = (float(ts[0]), float(ts[-1]))
        fin = np.concatenate([r_lo[np.isfinite(r_lo)], r_hi[np.isfinite(r_hi)], a_hi[np.isfinite(a_hi)],
                              -a_hi[np.isfinite(a_hi)]])
    else:
        x_lim, fin = (t0, t1), np.empty(0)
    if alarms:
        made.append(ax.axvspan(first.onset_s, first.start_s, color=C_ALARM, alpha=0.15, linewidth=0))
        made.append(ax.axvline(first.onset_s, color=C_ALARM, linestyle=":", linewidth=0.9))
        made.append(ax.axvline(first.start_s, color=C_ALARM, linewidth=1.0))
    for _fname, onset in truth:
        if t0 <= onset <= t1:
            made.append(ax.axvline(onset, color=C_TRUTH, linestyle="--", linewidth=0.9))
    ax.set_xlim(*x_lim)
    if fin.size:
        lo, hi = float(fin.min()), float(fin.max())
        span = hi - lo if hi > lo else 1.0
        ax.set_ylim(lo - 0.08 * span, hi + 0.08 * span)
    else:
        ax.set_ylim(-1.0, 1.0)
    ax.set_title(title, fontsize=6.5, loc="left")
    return made


def _legend_handles(truth: bool) -> list[Any]:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    h: list[Any] = [Line2D([], [], color=C_RES, linewidth=0.8, label="residual r (min/max per column)"),
                    Patch(facecolor=C_ENV, alpha=0.35, edgecolor=C_ENV, label="envelope ±a"),
                    Patch(facecolor=C_ALARM, alpha=0.85, label="alarm (band on the time axis)"),
                    Line2D([], [], color=C_ALARM, marker="^", linestyle="none", ms=3, label="clipped"),
                    Patch(facecolor="none", edgecolor=C_MASK, hatch="///", label="masked")]
    if truth:
        h.append(Line2D([], [], color=C_TRUTH, linestyle="--", label="fault onset (truth)"))
    return h

"""Page 6 of the report: the alarm episodes of all twelve residuals on one time axis."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from bgfdi_cli import WHEELS
from bgfdi_cli.model import RESIDUALS
from bgfdi_cli.report._binning import Binned, alarm_spans, mask_spans, pixel
from bgfdi_cli.report._draw import axes, rectangles
from bgfdi_cli.report._marks import truth_in_log, truth_intervals
from bgfdi_cli.report._stagger import levels, text_width_pt
from bgfdi_cli.report._style import C_ALARM, C_MASK, C_TRUTH, NICE_STEPS, PAGE_SIZE

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import Diagnosis


_AX = (0.08, 0.1, 0.88, 0.8)  # the axes (left, bottom, width, height) as fractions of the page
_LABEL_PT = 7.0  # font size of the ground-truth labels
_LEVEL_PT = 9.0  # vertical step between staggered onset labels


def page_timeline(diag: Diagnosis, b: Binned) -> Figure:
    """Alarm episodes of all twelve residuals on one time axis, masked spans grey."""
    fig = Figure(figsize=PAGE_SIZE)
    fig.suptitle("Alarm timeline of the twelve residuals", fontsize=13, weight="bold", x=0.04, ha="left")
    t = diag.time
    t0 = float(t[0]) if t.size else 0.0
    t_end = b.t_end if t.size else 1.0
    t1 = t_end if t_end > t0 else t0 + 1.0
    width_pt = _AX[2] * PAGE_SIZE[0] * 72.0
    # fault onsets above the axes, staggered upwards when their labels would touch
    onsets = [(f"{fname} onset", onset) for fname, onset, _w in truth_in_log(diag)]
    on_x, on_lev = _placed([name for name, _ in onsets], [on for _, on in onsets], t0, t1, width_pt, 2.0)
    spare = max(0, max(on_lev, default=0) - 2) * _LEVEL_PT / (PAGE_SIZE[1] * 72.0)
    ax = axes(lambda: fig.add_axes((_AX[0], _AX[1], _AX[2], _AX[3] - spare)))
    names = [f"{rk}_{w}" for w in WHEELS for rk in RESIDUALS]
    unavailable = {u.residual for u in diag.unavailable}
    # rectangles (x, width, y, height) of each kind, one collection per kind (as many
    # broken_barh calls cost ~0.5 ms each); kinds drawn in this order, as the rows' layers were
    kinds: dict[str, list[tuple[float, float, float, float]]] = {
        "unavailable": [], "masked": [], "pre": [], "raised": [], "truth": []}
    for row, name in enumerate(names):
        y = len(names) - 1 - row
        rk, w = name.split("_")
        k, wi = RESIDUALS.index(rk), WHEELS.index(w)
        if name in unavailable or np.isnan(b.r_min[:, k, wi]).all():
            kinds["unavailable"].append((t0, t_end - t0, y - 0.4, 0.8))
            ax.text(t0, y, "  unavailable", va="center", fontsize=7, color=C_MASK)
            continue
        kinds["masked"] += [(a, wd, y - 0.4, 0.8) for a, wd in mask_spans(b.t_bin, t_end, b.masked[:, k, wi])]
        alarms = [e for e in diag.alarms if e.wheel == w and e.residual == rk]
        if alarms:
            px = pixel(b, t0)
            pre = alarm_spans(alarms, t_end, px, from_onset=True)  # persistence: onset → raised
            kinds["pre"] += [(a, wd, y - 0.35, 0.7) for a, wd in pre]
            kinds["raised"] += [(a, wd, y - 0.35, 0.7) for a, wd in alarm_spans(alarms, t_end, px)]
    active = truth_intervals(diag.ground_truth, t_end)
    # the ground truth on as many lanes as needed for no two bars or labels to overlap (faults
    # active together, or starting close together)
    tr_x, tr_lev = _placed([f" {name}" for name, _, _ in active], [max(a, t0) for _, a, _ in active],
                           t0, t1, width_pt, 0.0, ends=[e for _, _, e in active])
    n_truth = max(tr_lev, default=-1) + 1
    kinds["truth"] = [(a, e - a, len(names) + lev - 0.4, 0.8) for (_, a, e), lev in zip(active, tr_lev, strict=True)]
    styles: dict[str, dict[str, Any]] = {
        "unavailable": {"facecolor": "#eeeeee", "edgecolor": "none"},
        "masked": {"facecolor": C_MASK, "alpha": 0.35, "edgecolor": "none"},
        "pre": {"facecolor": C_ALARM, "alpha": 0.3, "edgecolor": "none"},
        "raised": {"facecolor": C_ALARM, "edgecolor": C_ALARM, "linewidth": 0.5},
        "truth": {"facecolor": C_TRUTH, "alpha": 0.6, "edgecolor": "none"}}
    for kind, rects in kinds.items():
        if rects:
            ax.add_collection(rectangles(rects, **styles[kind]), autolim=False)
    for (name, _a, _e), x, lev in zip(active, tr_x, tr_lev, strict=True):
        ax.text(x, len(names) + lev, f" {name}", va="center", fontsize=_LABEL_PT, gid="truth label")
    for (label, onset), x, lev in zip(onsets, on_x, on_lev, strict=True):
        ax.axvline(onset, color=C_TRUTH, linestyle="--", linewidth=1.0)
        ax.annotate(label, (x, 1.0), xycoords=("data", "axes fraction"), xytext=(2, 2 + _LEVEL_PT * lev),
                    textcoords="offset points", fontsize=_LABEL_PT, color=C_TRUTH, gid="onset label")
    labels = names[::-1] + ["truth" if lev == 0 else "" for lev in range(n_truth)]
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    ax.set_ylim(-0.7, len(labels) - 0.3)
    ax.set_xlim(t0, t1)
    ax.set_xlabel("time [s]")
    ax.xaxis.set_major_locator(MaxNLocator(8, steps=NICE_STEPS))
    for j in range(1, len(WHEELS) + (1 if n_truth else 0)):
        ax.axhline(j * len(RESIDUALS) - 0.5, color="#cccccc", linewidth=0.6)
    ax.set_axisbelow(True)
    ax.grid(axis="x", color="#eeeeee", linewidth=0.5)
    fig.text(0.08, 0.03, "red: alarm (light: from the excursion's onset until raised after persistence; "
             "dark: raised until cleared after hold); grey: masked; green: fault active (ground truth)",
             fontsize=8)
    return fig


def _placed(texts: list[str], xs: list[float], t0: float, t1: float, width_pt: float, pad_pt: float,
            ends: list[float] | None = None) -> tuple[list[float], list[int]]:
    """Where (time [s]) and on which level each label starts: at its time, or moved left so it
    ends inside the axes; levels so that labels on one level do not overlap, nor the intervals
    ``[x, end]`` (bars) that come with them."""
    scale = width_pt / (t1 - t0)
    widths = [text_width_pt(s, _LABEL_PT) + pad_pt for s in texts]
    start = [min(max((x - t0) * scale, 0.0), max(width_pt - w, 0.0)) for x, w in zip(xs, widths, strict=True)]
    spans = widths if ends is None else [max(w, (e - t0) * scale - p) for w, e, p in zip(widths, ends, start, strict=True)]
    return [t0 + p / scale for p in start], levels(start, spans)

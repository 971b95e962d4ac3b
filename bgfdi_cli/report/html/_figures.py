"""The wheel figures of the HTML report: r1, r2, r3 of one wheel inside their ±a envelopes.

One plotly figure per wheel, three rows on one shared time axis. Per available residual three
traces drawn from the overview level (:mod:`._levels`): the envelope's edges +a and −a (the band
between them filled) and the residual as a min/max polyline, plus, when the residual raised
alarms, one trace of markers at their onsets (hover: onset, raise, clear, peak, candidates).
Alarm spans, the persistence before each raise, masked spans and ground-truth onsets are layout
shapes. Every trace carries ``meta = {"series": "r1_fl", "role": ...}``, which the page's zoom
script reads to swap a finer level in. Figures are plain dicts (no validation pass), numbers as
typed arrays (base64 of float64 times and float32 values) or rounded floats, so the JSON is deterministic.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.model import RESIDUALS
from bgfdi_cli.report._binning import mask_spans, merge_spans
from bgfdi_cli.report._downsample import interleave
from bgfdi_cli.report._marks import truth_in_log
from bgfdi_cli.report._style import C_ALARM, C_ENV, C_MASK, C_RES, C_TRUTH
from bgfdi_cli.report.html._levels import typed

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import AlarmEpisode, Diagnosis
    from bgfdi_cli.report.html._levels import Level

UNITS = {"r1": "V", "r2": "N·m", "r3": "N·m"}
TITLES = {"r1": "r1 — electrical part (ARR1)", "r2": "r2 — motor mechanics (ARR2)",
          "r3": "r3 — wheel side (ARR3)"}
#: a residual beyond this many envelope heights is clipped in the first view (hover and
#: double-click still reach it)
CLIP = 4.0
#: above this many alarm rectangles on one axis, spans closer than one overview bin are merged
MAX_SPANS = 400
HEIGHT_PX = 760
_DOMAINS = ((0.70, 0.98), (0.37, 0.65), (0.04, 0.32))


def _f(x: float, nd: int = 9) -> float:
    """``x`` rounded to ``nd`` significant digits (stable JSON text)."""
    if not math.isfinite(x) or x == 0.0:
        return float(x)
    return float(f"{x:.{nd}g}")


def envelope_xy(t: np.ndarray, t_end: float, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The step line of +a: each bin's max from its first time to the next bin's (``hv``),
    the last one to ``t_end``."""
    end = t_end if t_end > t[-1] else t[-1]
    return np.append(t, end), np.append(a, a[-1])


def residual_xy(lv: Level, j: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """The residual's polyline at ``lv``: min/max per bin interleaved, or the samples (k = 1)."""
    if lv.k == 1:
        return lv.t, lv.lo[:, j, w]
    return interleave(lv.t, lv.lo[:, j, w], lv.hi[:, j, w], lv.t_end)


def trace_count(diag: Diagnosis, wheel: str, level0: Level) -> int:
    """Traces of one wheel's figure: 3 per available residual, 1 more per residual with alarms."""
    w = WHEELS.index(wheel)
    n = 0
    for j, rk in enumerate(RESIDUALS):
        if np.isnan(level0.lo[:, j, w]).all():
            continue
        n += 3 + any(a.wheel == wheel and a.residual == rk for a in diag.alarms)
    return n


def wheel_figure(diag: Diagnosis, wheel: str, level0: Level) -> dict[str, Any]:
    """The figure (plotly dict) of one wheel from the overview level ``level0``."""
    w = WHEELS.index(wheel)
    unavailable = {u.residual: u.reason for u in diag.unavailable}
    masked0 = level0.masked[:, :, w]
    truth = [(name, onset) for name, onset, fw in truth_in_log(diag) if fw in (wheel, None)]
    t0 = float(level0.t[0])
    t_end = level0.t_end if level0.t_end > t0 else t0 + 1.0
    data: list[dict[str, Any]] = []
    shapes: list[dict[str, Any]] = []
    notes: list[dict[str, Any]] = []
    layout: dict[str, Any] = {
        "height": HEIGHT_PX, "margin": {"l": 70, "r": 20, "t": 40, "b": 40},
        "hovermode": "x unified", "showlegend": False, "dragmode": "zoom",
        "plot_bgcolor": "#ffffff", "paper_bgcolor": "#ffffff",
        "font": {"family": "Helvetica, Arial, sans-serif", "size": 12},
    }
    for j, rk in enumerate(RESIDUALS):
        ax = "" if j == 0 else str(j + 1)
        xref, yref = f"x{ax}", f"y{ax}"
        name = f"{rk}_{wheel}"
        layout[f"xaxis{ax}"] = {
            "domain": [0.0, 1.0], "anchor": yref, "range": [_f(t0), _f(t_end)], "autorange": False,
            "showticklabels": j == 2, "showgrid": True, "gridcolor": "#e6e6e6", "zeroline": False,
            **({"matches": "x"} if j else {}), **({"title": {"text": "time [s]"}} if j == 2 else {}),
        }
        yaxis: dict[str, Any] = {"domain": list(_DOMAINS[j]), "anchor": xref, "showgrid": True,
                                 "gridcolor": "#e6e6e6", "zeroline": True, "zerolinecolor": "#bbbbbb",
                                 "title": {"text": f"{rk} [{UNITS[rk]}]"}}
        layout[f"yaxis{ax}"] = yaxis
        notes.append({"text": f"<b>{TITLES[rk]}</b>", "xref": "paper", "yref": "paper", "x": 0.0,
                      "y": _DOMAINS[j][1], "xanchor": "left", "yanchor": "bottom", "showarrow": False})
        if np.isnan(level0.lo[:, j, w]).all():
            notes.append({"text": f"{name} unavailable: {unavailable.get(name, 'not computed')}",
                          "xref": f"{xref} domain", "yref": f"{yref} domain", "x": 0.5, "y": 0.5,
                          "showarrow": False, "font": {"color": C_MASK, "size": 14}})
            yaxis.update({"range": [0.0, 1.0], "showticklabels": False})
            continue
        a = level0.a[:, j, w]
        ex, ey = envelope_xy(level0.t, level0.t_end, a)
        rx, ry = residual_xy(level0, j, w)
        common = {"type": "scatter", "mode": "lines", "xaxis": xref, "yaxis": yref}
        data.append({**common, "name": "+a", "x": typed(ex, "f8"), "y": typed(ey, "f4"), "meta": _meta(name, "pos"),
                     "line": {"color": C_ENV, "width": 1, "shape": "hv"},
                     "hovertemplate": "+a %{y:.4g} " + UNITS[rk] + "<extra></extra>"})
        data.append({**common, "name": "−a", "x": typed(ex, "f8"), "y": typed(-ey, "f4"), "meta": _meta(name, "neg"),
                     "line": {"color": C_ENV, "width": 1, "shape": "hv"}, "fill": "tonexty",
                     "fillcolor": "rgba(217,140,31,0.18)", "hoverinfo": "skip"})
        data.append({**common, "name": name, "x": typed(rx, "f8"), "y": typed(ry, "f4"), "meta": _meta(name, "r"),
                     "line": {"color": C_RES, "width": 1},
                     "hovertemplate": name + " %{y:.4g} " + UNITS[rk] + "<extra></extra>"})
        mine = sorted((e for e in diag.alarms if e.wheel == wheel and e.residual == rk),
                      key=lambda e: (e.onset_s, e.start_s))
        if mine:
            data.append(_onset_markers(mine, name, xref, yref))
            shapes += _alarm_shapes(mine, level0, xref, yref)
        for s0, width in mask_spans(level0.t, level0.t_end, masked0[:, j]):
            shapes.append(_band(s0, s0 + width, xref, yref, C_MASK, 0.16))
        for _fname, onset in truth:
            shapes.append({"type": "line", "xref": xref, "yref": f"{yref} domain", "x0": _f(onset),
                           "x1": _f(onset), "y0": 0, "y1": 1, "line": {"color": C_TRUTH, "width": 1.5,
                                                                       "dash": "dash"}})
        rng, clipped = y_range(level0.lo[:, j, w], level0.hi[:, j, w], a, masked0[:, j])
        if rng is not None:
            yaxis.update({"range": [_f(rng[0], 6), _f(rng[1], 6)], "autorange": False})
        if clipped:
            # inside the plot's top right corner, on white: above it the ground-truth labels go
            notes.append({"text": clipped + f" {UNITS[rk]}: clipped here (double-click to autoscale)",
                          "xref": f"{xref} domain", "yref": f"{yref} domain", "x": 1.0, "y": 1.0,
                          "xanchor": "right", "yanchor": "top", "showarrow": False,
                          "bgcolor": "rgba(255,255,255,0.85)", "font": {"color": C_ALARM, "size": 11}})
    for fname, onset in truth:
        notes.append({"text": f"{fname} onset (truth)", "x": _f(onset), "xref": "x", "yref": "paper",
                      "y": _DOMAINS[0][1], "yanchor": "bottom", "xanchor": "left", "showarrow": False,
                      "font": {"color": C_TRUTH, "size": 11}})
    layout["shapes"] = shapes
    layout["annotations"] = notes
    return {"data": data, "layout": layout}


def _meta(series: str, role: str) -> dict[str, str]:
    return {"series": series, "role": role}


def _band(x0: float, x1: float, xref: str, yref: str, colour: str, opacity: float) -> dict[str, Any]:
    return {"type": "rect", "xref": xref, "yref": f"{yref} domain", "x0": _f(x0), "x1": _f(x1), "y0": 0,
            "y1": 1, "fillcolor": colour, "opacity": opacity, "line": {"width": 0}, "layer": "below"}


def _alarm_shapes(alarms: list[AlarmEpisode], lv: Level, xref: str, yref: str) -> list[dict[str, Any]]:
    """Alarm spans (raise → clear, or to the end) and, darker, the persistence (onset → raise)."""
    t_end = lv.t_end
    start = np.array([a.start_s for a in alarms], dtype=float)
    end = np.array([t_end if a.end_s is None else a.end_s for a in alarms], dtype=float)
    onset = np.array([a.onset_s for a in alarms], dtype=float)
    gap = 0.0
    spans = merge_spans(start, end, gap)
    pers = merge_spans(onset, start, gap)
    if len(spans) + len(pers) > MAX_SPANS:  # thousands of short episodes: at the overview's resolution
        gap = (t_end - float(lv.t[0])) / max(len(lv.t), 1)
        spans, pers = merge_spans(start, end, gap), merge_spans(onset, start, gap)
    out = [_band(s, s + wd, xref, yref, C_ALARM, 0.16) for s, wd in spans]
    out += [_band(s, s + wd, xref, yref, C_ALARM, 0.38) for s, wd in pers]
    return out


def _onset_markers(alarms: list[AlarmEpisode], name: str, xref: str, yref: str) -> dict[str, Any]:
    text = []
    for a in alarms:
        end = "still active at the end" if a.end_s is None else f"cleared {a.end_s:.3f} s"
        cands = " ".join(a.candidates) or "no single fault explains it"
        text.append(f"alarm {name}: onset {a.onset_s:.3f} s, raised {a.start_s:.3f} s, {end}, "
                    f"peak |r|/a {a.peak_ratio:.2f}<br>candidates: {cands}")
    return {"type": "scatter", "mode": "markers", "name": f"alarms {name}", "xaxis": xref, "yaxis": yref,
            "x": [_f(a.onset_s) for a in alarms], "y": [0.0] * len(alarms), "text": text,
            "hovertemplate": "%{text}<extra></extra>", "meta": _meta(name, "alarms"),
            "marker": {"symbol": "triangle-up", "size": 10, "color": C_ALARM,
                       "line": {"color": "#ffffff", "width": 1}}}


def y_range(lo: np.ndarray, hi: np.ndarray, a: np.ndarray, masked: np.ndarray
            ) -> tuple[tuple[float, float] | None, str]:
    """The first view's y-range of one residual: the envelope and the residual outside masked
    bins, the residual clipped at :data:`CLIP` envelope heights. Returns (range or None for
    plotly's autorange, the text naming a clipped extreme or "")."""
    keep = ~masked & np.isfinite(lo) & np.isfinite(hi)
    if not keep.any():
        keep = np.isfinite(lo) & np.isfinite(hi)
    if not keep.any():
        return None, ""
    env = a[keep]
    env = env[np.isfinite(env)]
    env_max = float(env.max()) if env.size else 0.0
    r_lo, r_hi = float(lo[keep].min()), float(hi[keep].max())
    if env_max <= 0.0:
        span = max(r_hi - r_lo, 1e-12)
        return (r_lo - 0.05 * span, r_hi + 0.05 * span), ""
    top = max(env_max, min(r_hi, CLIP * env_max))
    bot = min(-env_max, max(r_lo, -CLIP * env_max))
    span = top - bot
    clipped = []
    if r_hi > top:
        clipped.append(f"max {r_hi:.4g}")
    if r_lo < bot:
        clipped.append(f"min {r_lo:.4g}")
    return (bot - 0.06 * span, top + 0.06 * span), ("r reaches " + " and ".join(clipped)) if clipped else ""

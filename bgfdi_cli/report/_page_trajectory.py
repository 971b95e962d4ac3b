"""Page 8 of the report: the vehicle's path with alarms and fault onsets marked, and against time
its lateral deviation, heading and speed.

With a ground truth whose first fault begins inside the log, the path before that onset is the
healthy drive and after it the faulty one; the lateral deviation is then measured from the
healthy course (the straight line fitted to the path before the onset, extended), so a fault's
drift reads directly in metres. Without one it is measured from the path's principal axis (its
mean course). The path's axes are not equal: a 4 m drift over 360 m stays visible, and the page
says by how much y is stretched.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from bgfdi_cli.report._downsample import DEFAULT_BINS, decimate_path, interleave, minmax_downsample
from bgfdi_cli.report._draw import axes, text_block
from bgfdi_cli.report._marks import truth_in_log
from bgfdi_cli.report._style import C_ALARM, C_MASK, C_RES, C_TRUTH, NICE_STEPS, PAGE_SIZE

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import Diagnosis


def trajectory(diag: Diagnosis) -> tuple[np.ndarray, np.ndarray, str] | None:
    """Vehicle path x, y [m], shape (n,) each, and how it was obtained; None when impossible.

    From the logged pose ``x``, ``y`` when present; else dead reckoning
    ``ψ = heading`` or ``ψ = ∫ r dt`` and ``x = ∫ v·cos ψ dt``, ``y = ∫ v·sin ψ dt``
    (docs/design.md §2, trapezoidal rule) from ``speed`` and ``heading``/``yaw_rate``. Speed
    alone: None.
    """
    veh = diag.log.vehicle
    t = diag.time
    if "x" in veh and "y" in veh:
        return np.asarray(veh["x"], float), np.asarray(veh["y"], float), "logged pose x, y"
    if "speed" not in veh or t.size < 2:
        return None
    v = np.nan_to_num(np.asarray(veh["speed"], float))
    dt = np.diff(t)
    if "heading" in veh:
        psi = np.nan_to_num(np.asarray(veh["heading"], float))
        how = "dead reckoning from speed and heading"
    elif "yaw_rate" in veh:
        rate = np.nan_to_num(np.asarray(veh["yaw_rate"], float))
        psi = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)])  # dψ/dt = r
        how = "dead reckoning from speed and yaw rate"
    else:
        return None
    vx, vy = v * np.cos(psi), v * np.sin(psi)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (vx[1:] + vx[:-1]) * dt)])  # dx/dt = v·cos ψ
    y = np.concatenate([[0.0], np.cumsum(0.5 * (vy[1:] + vy[:-1]) * dt)])  # dy/dt = v·sin ψ
    return x, y, how


_HEADING_BASE_M = 1.0  # path length over which the direction of travel is taken


def heading(diag: Diagnosis, path: tuple[np.ndarray, np.ndarray, str] | None) -> tuple[np.ndarray, str] | None:
    """Heading ψ [rad], shape (n,), unwrapped, and where it came from; None when impossible.

    The logged ``heading``; else ``∫ r dt`` of the logged ``yaw_rate`` (from 0); else the
    direction of travel along the path (``atan2`` of its displacement between points at least
    1 m apart along it, held in between)."""
    veh = diag.log.vehicle
    t = diag.time
    if "heading" in veh:
        return np.unwrap(np.nan_to_num(np.asarray(veh["heading"], float))), "logged heading"
    if "yaw_rate" in veh and t.size >= 2:
        rate = np.nan_to_num(np.asarray(veh["yaw_rate"], float))
        return (np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))]),
                "integrated yaw rate (from 0)")
    if path is None or t.size < 2:
        return None
    x, y, _ = path
    # direction of travel: along about 2000 points of the path (position noise does not add up
    # into the distance), from each kept point to the next one at least 1 m further along
    sub = np.unique(np.r_[np.arange(0, x.size, max(1, x.size // 2000)), x.size - 1])
    xs, ys = np.nan_to_num(x[sub]), np.nan_to_num(y[sub])
    dist = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xs), np.diff(ys)))])
    nxt = np.searchsorted(dist, dist + _HEADING_BASE_M)
    pos = [0]
    while nxt[pos[-1]] < sub.size:
        pos.append(int(nxt[pos[-1]]))
    keep = sub[pos]
    if len(keep) < 2:
        return None
    k = np.asarray(keep)
    psi_k = np.unwrap(np.arctan2(np.diff(y[k]), np.diff(x[k])))
    idx = np.clip(np.searchsorted(k, np.arange(x.size), side="right") - 1, 0, psi_k.size - 1)
    return psi_k[idx], "direction of travel along the path"


def lateral_deviation(x: np.ndarray, y: np.ndarray, t: np.ndarray, onset: float | None
                      ) -> tuple[np.ndarray, str]:
    """Signed distance [m] (left of the direction of travel positive) of each point from a
    reference line, and what that line is.

    The principal axis of the path before ``onset`` (the healthy course) when at least ten
    points spanning at least 1 m lie there; else the principal axis of the whole path."""
    ok = np.isfinite(x) & np.isfinite(y)
    pre = ok & (t < onset) if onset is not None else np.zeros_like(ok)
    use_pre = bool(pre.sum() >= 10 and np.hypot(np.ptp(x[pre]), np.ptp(y[pre])) >= 1.0)
    sel = pre if use_pre else ok
    if sel.sum() < 2:
        return np.zeros_like(x), "(no path)"
    px, py = x[sel], y[sel]
    cx, cy = float(px.mean()), float(py.mean())
    _, _, vt = np.linalg.svd(np.column_stack([px - cx, py - cy]), full_matrices=False)
    ux, uy = float(vt[0, 0]), float(vt[0, 1])
    if ux * (px[-1] - px[0]) + uy * (py[-1] - py[0]) < 0:  # along the direction of travel
        ux, uy = -ux, -uy
    dev = ux * (y - cy) - uy * (x - cx)
    how = ("from the healthy course (line fitted to the path before the onset)" if use_pre
           else "from the path's mean course (its principal axis)")
    return dev, how


def _events(diag: Diagnosis) -> list[tuple[float, str, str]]:
    """(time [s], label, kind) of each fault onset in the log and each residual's first alarm."""
    out = [(onset, f"{fname} onset", "onset") for fname, onset, _w in truth_in_log(diag)]
    first: dict[str, float] = {}
    for a in diag.alarms:  # first raise of each residual
        key = f"{a.residual}_{a.wheel}"
        first[key] = min(first.get(key, math.inf), a.start_s)
    out += [(ts, f"{key} alarm", "alarm") for key, ts in first.items()]
    return sorted(out)


def _clusters(pts: np.ndarray, min_pt: float) -> list[list[int]]:
    """Indices of ``pts`` (points [pt], shape (k, 2), in time order) in groups whose first points
    are at least ``min_pt`` apart; a point nearer than that to a group's first joins it."""
    groups: list[list[int]] = []
    for i, p in enumerate(pts):
        near = next((g for g in groups if math.hypot(*(p - pts[g[0]])) < min_pt), None)
        if near is None:
            groups.append([i])
        else:
            near.append(i)
    return groups


_PATH_AX = (0.06, 0.27, 0.42, 0.62)  # path axes (left, bottom, width, height), page fractions
_RIGHT = (0.57, 0.96)  # the time panels' left and right edges
_MIN_PT = 12.0  # markers nearer than this on the page share one number


def page_trajectory(diag: Diagnosis, path: tuple[np.ndarray, np.ndarray, str] | None,
                    n_bins: int = DEFAULT_BINS) -> Figure:
    """The x–y path (healthy and faulty parts, numbered markers for onsets and first alarms),
    and lateral deviation, heading and speed against time."""
    fig = Figure(figsize=PAGE_SIZE)
    fig.suptitle("Vehicle trajectory", fontsize=13, weight="bold", x=0.04, ha="left")
    t = diag.time
    onsets = truth_in_log(diag)
    onset = onsets[0][1] if onsets else None
    events = _events(diag) if t.size else []
    ax = axes(lambda: fig.add_axes(_PATH_AX))
    dev: tuple[np.ndarray, str] | None = None
    if path is not None and t.size:
        x, y, how = path
        dev = lateral_deviation(x, y, t, onset)
        _draw_path(fig, ax, path, t, (onsets[0][0], onset) if onset is not None else None, events)
    else:
        ax.set_axis_off()
        ax.text(0.5, 0.5, "no pose, and no heading or yaw rate to integrate", ha="center",
                transform=ax.transAxes, color=C_MASK)
    psi = heading(diag, path) if t.size else None
    speed = diag.log.vehicle.get("speed")
    series: list[tuple[str, str, np.ndarray | None]] = [
        ("lateral deviation [m]", "lateral deviation " + (dev[1] if dev else ""), dev[0] if dev else None),
        ("heading [°]", "heading: " + (psi[1] if psi else "none in the log"),
         np.degrees(psi[0]) if psi else None),
        ("speed [m/s]", "vehicle speed", None if speed is None else np.asarray(speed, float))]
    h, gap, bottom = 0.235, 0.06, 0.08
    shared: Any = None
    for k, (ylabel, title, yv) in enumerate(series):
        rect = (_RIGHT[0], bottom + (2 - k) * (h + gap), _RIGHT[1] - _RIGHT[0], h)
        axk = axes(lambda rect=rect, shared=shared: fig.add_axes(rect, sharex=shared))
        shared = shared if shared is not None else axk
        axk.set_title(title, fontsize=8, loc="left")
        axk.set_ylabel(ylabel)
        if k < 2:
            axk.tick_params(labelbottom=False)
        else:
            axk.set_xlabel("time [s]")
        if yv is None or not t.size:
            axk.text(0.5, 0.5, "not available", ha="center", va="center", transform=axk.transAxes,
                     color=C_MASK)
            continue
        tb, lo, hi = minmax_downsample(t, yv, n_bins)
        xs, ys = interleave(tb, lo, hi, float(t[-1]))
        axk.plot(xs, ys, color=C_RES, linewidth=0.7)
        for ts, _label, kind in events:
            axk.axvline(ts, color=C_TRUTH if kind == "onset" else C_ALARM,
                        linestyle="--" if kind == "onset" else ":", linewidth=0.8)
        axk.yaxis.set_major_locator(MaxNLocator(5, steps=NICE_STEPS))
        axk.xaxis.set_major_locator(MaxNLocator(6, steps=NICE_STEPS))
        axk.grid(color="#eeeeee", linewidth=0.5)
    if events:
        fig.text(_RIGHT[0], 0.015, "green dashed: fault onset (ground truth); red dotted: first alarm of a residual",
                 fontsize=7)
    return fig


def _draw_path(fig: Figure, ax: Any, path: tuple[np.ndarray, np.ndarray, str], t: np.ndarray,
               first_onset: tuple[str, float] | None, events: list[tuple[float, str, str]]) -> None:
    """The path, healthy before the first onset and faulty after it, one numbered marker per
    group of events that would overlap on the page, and their key below the axes."""
    x, y, how = path
    i_on = int(np.searchsorted(t, first_onset[1])) if first_onset is not None else x.size
    if first_onset is not None and 0 < i_on < x.size:
        hx, hy = decimate_path(x[: i_on + 1], y[: i_on + 1])
        fx, fy = decimate_path(x[i_on:], y[i_on:])
        ax.plot(hx, hy, color=C_RES, linewidth=1.2, label=f"healthy (before the {first_onset[0]} onset)")
        ax.plot(fx, fy, color=C_ALARM, linewidth=1.2, label="faulty (after it)")
    else:
        px, py = decimate_path(x, y)
        ax.plot(px, py, color=C_RES, linewidth=1.0, label=how)
    ax.plot(x[:1], y[:1], "o", color="k", markersize=4, label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.xaxis.set_major_locator(MaxNLocator(6, steps=NICE_STEPS))
    ax.yaxis.set_major_locator(MaxNLocator(6, steps=NICE_STEPS))
    ax.grid(color="#eeeeee", linewidth=0.5)
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, fontsize=7, frameon=False, borderaxespad=0.2)
    ok = np.isfinite(x) & np.isfinite(y)
    if not ok.any():
        return
    x0, x1, y0, y1 = float(x[ok].min()), float(x[ok].max()), float(y[ok].min()), float(y[ok].max())
    mx, my = 0.05 * max(x1 - x0, 1e-3), 0.05 * max(y1 - y0, 1e-3)
    ax.set_xlim(x0 - mx, x1 + mx)
    ax.set_ylim(y0 - my, y1 + my)
    w_pt, h_pt = _PATH_AX[2] * PAGE_SIZE[0] * 72.0, _PATH_AX[3] * PAGE_SIZE[1] * 72.0
    stretch = ((x1 - x0 + 2 * mx) / w_pt) / ((y1 - y0 + 2 * my) / h_pt)  # metres per point, x over y
    if not 0.8 < stretch < 1.25:
        ax.text(1.0, -0.09, f"axes not to scale: y stretched ×{stretch:.3g} against x", transform=ax.transAxes,
                ha="right", va="top", fontsize=7, color=C_MASK)
    if not events:
        return
    idx = np.clip(np.searchsorted(t, [e[0] for e in events]), 0, t.size - 1)
    pts = np.column_stack([(x[idx] - x0 + mx) / (x1 - x0 + 2 * mx) * w_pt,
                           (y[idx] - y0 + my) / (y1 - y0 + 2 * my) * h_pt])
    key: list[str] = []
    for n, g in enumerate(_clusters(np.nan_to_num(pts), _MIN_PT), start=1):
        i = int(idx[g[0]])
        onset_here = any(events[j][2] == "onset" for j in g)
        ax.plot(x[i], y[i], "D" if onset_here else "X", color=C_TRUTH if onset_here else C_ALARM,
                markersize=5, gid="event marker")
        ax.annotate(str(n), (x[i], y[i]), xytext=(4, 3), textcoords="offset points", fontsize=7, weight="bold")
        key.append(f"{n}: " + ", ".join(f"{events[j][1]} {events[j][0]:.2f} s" for j in g))
    lines = key[:_MAX_KEY] + ([f"+{len(key) - _MAX_KEY} more"] if len(key) > _MAX_KEY else [])
    text_block(fig, _PATH_AX[0], 0.165, [s if len(s) <= 100 else s[:99] + "…" for s in lines],
               font={"size": 7})


_MAX_KEY = 9  # marker keys listed below the path

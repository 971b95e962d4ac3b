"""Trajectory what-if of ``bgfdi inject --trajectory-plot`` (paper Figs. 10, 12, 14): the vehicle's
path healthy and faulty, plotted together, and their deviation."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from bgfdi_cli._atomic import atomic_path
from bgfdi_cli.report._fonts import lean_font_subsets
from bgfdi_cli.report._style import (
    PDF_METADATA,
    PNG_METADATA,
    SVG_METADATA,
    TRAJECTORY_DPI,
    TRAJECTORY_RC,
    TRAJECTORY_SIZE,
)


def _xy(obj: Any) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(obj, tuple | list):
        x, y = obj
    elif isinstance(obj, dict):
        x, y = obj["x"], obj["y"]
    else:
        x, y = obj.x, obj.y
    return np.asarray(x, dtype=float), np.asarray(y, dtype=float)


def _thin(x: np.ndarray, y: np.ndarray, n: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    step = max(1, x.shape[0] // n)
    idx = np.unique(np.r_[np.arange(0, x.shape[0], step), x.shape[0] - 1]) if x.shape[0] else np.arange(0)
    return x[idx], y[idx]


def write_trajectory_plot(healthy: Any, faulty: Any, path: str | os.PathLike[str], *,
                          title: str = "", onset: tuple[float, float] | None = None,
                          logged: Any = None) -> Path:
    """Draw the healthy and faulty vehicle paths (y against x, m) into ``path`` (.pdf, .png or .svg).

    Parameters
    ----------
    healthy, faulty : SimResult, (x, y) arrays of shape (n,) [m], or a mapping with ``x``, ``y``
    title : str — figure title (the scenario name)
    onset : (x, y) of the vehicle when the first fault begins, marked on the plot
    logged : optional logged pose (same forms), drawn thin grey

    The file is written atomically with fixed metadata (no dates), so identical inputs give
    identical bytes.
    """
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(path)
    fmt = out.suffix.lower().lstrip(".") or "pdf"
    if fmt not in ("pdf", "png", "svg"):
        from bgfdi_cli.errors import BgfdiError

        raise BgfdiError("trajectory plot must be a .pdf, .png or .svg file", out)
    with matplotlib.rc_context(TRAJECTORY_RC):
        fig = Figure(figsize=TRAJECTORY_SIZE)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 2, 1)  # landscape: the path left, the deviation right
        if logged is not None:
            ax.plot(*_thin(*_xy(logged)), color="0.7", lw=0.8, label="logged")
        ax.plot(*_thin(*_xy(healthy)), color="tab:blue", lw=1.4, label="healthy (model)")
        ax.plot(*_thin(*_xy(faulty)), color="tab:red", lw=1.4, ls="--", label="faulty (model)")
        if onset is not None:
            ax.plot([onset[0]], [onset[1]], "k^", ms=6, label="fault onset")
        hx, hy = _xy(healthy)
        if hx.size:
            ax.plot([hx[0]], [hy[0]], "ko", ms=4, label="start")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.3)
        ax.legend(loc="best")
        ax.set_title(title or "vehicle trajectory, healthy and faulty")
        # The deviation at a readable scale: over a few hundred metres a fault moves the vehicle
        # by metres, invisible on equal axes.
        fx, fy = _xy(faulty)
        ax2 = fig.add_subplot(1, 2, 2)
        if hx.size and fx.shape == hx.shape:
            dx, dy = fx - hx, fy - hy
            ax2.plot(*_thin(hx, np.hypot(dx, dy)), color="tab:red", lw=1.2,
                     label="|faulty − healthy| position")
            ax2.plot(*_thin(hx, dy), color="tab:purple", lw=1.0, ls=":", label="lateral Δy")
            if onset is not None:
                ax2.axvline(onset[0], color="k", lw=0.8, ls="--", label="fault onset")
            ax2.legend(loc="best")
            if np.array_equal(fx, hx) and np.array_equal(fy, hy):
                # a sensor fault changes what is measured, not how the vehicle moves
                ax2.text(0.5, 0.5, "faulty path = healthy path:\nsensor faults change the measurements,\n"
                         "they do not move the vehicle", transform=ax2.transAxes, ha="center",
                         va="center", fontsize=9, bbox={"facecolor": "white", "edgecolor": "0.6"})
        ax2.set_xlabel("x of the healthy path [m]")
        ax2.set_ylabel("deviation [m]")
        ax2.grid(True, lw=0.3)
        fig.tight_layout()
        meta = PDF_METADATA if fmt == "pdf" else PNG_METADATA if fmt == "png" else SVG_METADATA
        with atomic_path(out) as tmp, lean_font_subsets():
            fig.savefig(tmp, format=fmt, metadata=meta, dpi=TRAJECTORY_DPI)
    return out

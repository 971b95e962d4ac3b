"""The pages of the PDF report, each drawn on a bare ``matplotlib.figure.Figure`` (no pyplot).

Reads only the result objects of :mod:`bgfdi_cli.diagnosis._result` (and the log they carry).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from bgfdi_cli import WHEELS
from bgfdi_cli.isolation import FaultSignatureMatrix, build_fsm, split_fault
from bgfdi_cli.report._downsample import (
    DEFAULT_BINS,
    any_downsample,
    decimate_path,
    interleave,
    max_downsample,
    minmax_downsample,
    runs,
)
from bgfdi_cli.residuals._structure import RESIDUALS

if TYPE_CHECKING:  # no import cycle with bgfdi_cli.diagnosis
    from bgfdi_cli.diagnosis._result import AlarmEpisode, Diagnosis

PAGE_SIZE = (11.69, 8.27)  # A4 landscape [in]
MONO = {"family": "monospace", "size": 7.5}  # Courier (core fonts), else DejaVu Sans Mono
UNITS = {"r1": "V", "r2": "N·m", "r3": "N·m"}
ARR_TITLES = {"r1": "r1 — electrical part (ARR1)", "r2": "r2 — motor mechanics (ARR2)",
              "r3": "r3 — wheel side (ARR3)"}
C_RES, C_ENV, C_ALARM, C_MASK, C_TRUTH = "#1f4e9c", "#d98c1f", "#d62728", "#9a9a9a", "#2ca02c"
MAX_TABLE_ROWS = 34
_NICE = [1, 2, 2.5, 5, 10]  # tick steps (as matplotlib's AutoLocator)
_T = TypeVar("_T")


@dataclass(frozen=True)
class Binned:
    """The time plots' data, min/max-downsampled once for every page.

    t_bin : shape (m,) — first time of each bin [s]; t_end : last sample time [s]
    r_min, r_max : shape (m, 3, 4) — residual min/max per bin; a_max : shape (m, 3, 4) — threshold
    max per bin; masked : shape (m, 3, 4) bool — any masked sample in the bin.
    """

    t_bin: np.ndarray
    t_end: float
    r_min: np.ndarray
    r_max: np.ndarray
    a_max: np.ndarray
    masked: np.ndarray


def bin_diagnosis(diag: Diagnosis, n_bins: int = DEFAULT_BINS) -> Binned:
    """Downsample residuals, thresholds and mask of ``diag`` to at most ``n_bins`` columns."""
    t = diag.time
    t_bin, r_min, r_max = minmax_downsample(t, diag.residuals, n_bins)
    a_max = max_downsample(diag.thresholds, n_bins)  # a ≥ 0: the envelope is ±a
    masked = any_downsample(diag.masked, n_bins)
    return Binned(t_bin, float(t[-1]) if t.size else 0.0, r_min, r_max, a_max, masked)


# -- helpers ----------------------------------------------------------------------------------
#: the encoding matplotlib writes strings of the PDF core fonts in (other characters become "?")
CORE_ENCODING = "cp1252"


def core_encodable(s: str) -> bool:
    """True when the PDF core fonts (Helvetica, Courier) can show every character of ``s``."""
    try:
        s.encode(CORE_ENCODING)
    except UnicodeEncodeError:
        return False
    return True


def core_fonts_suffice(fig: Figure) -> bool:
    """True when every text of ``fig`` is :func:`core_encodable` (the page can use core fonts).

    Walks the artist tree but not into the axes' ticks (made at draw time, and many): of an
    axis, its label, offset text and the tick labels its formatter makes for its locator's ticks.
    """
    return all(core_encodable(s) for s in _strings(fig))


def _strings(artist: Any) -> Iterator[str]:
    from matplotlib.axis import Axis
    from matplotlib.text import Text

    for child in artist.get_children():
        if isinstance(child, Axis):
            yield child.label.get_text()
            yield from child.get_major_formatter().format_ticks(child.get_major_locator()())
            yield from child.get_minor_formatter().format_ticks(child.get_minor_locator()())
            yield child.offsetText.get_text()
            continue
        if isinstance(child, Text):
            yield child.get_text()
        yield from _strings(child)


def _fmt(v: float | None, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{nd}f}"


def truth_faults(ground_truth: Mapping[str, Any] | Sequence[Any] | None) -> list[tuple[str, float]]:
    """(fault name, onset [s]) of each fault in a ground-truth document, read defensively.

    Accepts ``{"faults": [...]}`` or a bare list; each fault has ``name`` (or ``target`` and
    ``wheel``) and ``onset_s`` (or ``start_s`` / ``start``). Entries without a finite onset are
    skipped; the result is sorted by onset then name.
    """
    if ground_truth is None:
        return []
    items: Any = ground_truth.get("faults", []) if isinstance(ground_truth, Mapping) else ground_truth
    out: list[tuple[str, float]] = []
    if not isinstance(items, Sequence) or isinstance(items, str):
        return out
    for f in items:
        if not isinstance(f, Mapping):
            continue
        name = f.get("name")
        if not isinstance(name, str):
            target, wheel = f.get("target"), f.get("wheel")
            if not isinstance(target, str):
                continue
            name = f"{target}_{wheel}" if isinstance(wheel, str) and wheel else target
        onset = next((f[k] for k in ("onset_s", "start_s", "start", "onset") if k in f), None)
        if isinstance(onset, bool) or not isinstance(onset, int | float) or not math.isfinite(onset):
            continue
        out.append((name, float(onset)))
    return sorted(out, key=lambda t: (t[1], t[0]))


def truth_intervals(ground_truth: Mapping[str, Any] | Sequence[Any] | None, t_end: float
                    ) -> list[tuple[str, float, float]]:
    """(fault name, on [s], off [s]) of each interval in which a ground-truth fault is active.

    From each fault's ``active`` list of ``[on_s, off_s]`` (``off_s`` null: to ``t_end``) when
    present, else ``[onset_s, end_s or t_end]``. Malformed entries are skipped.
    """
    if ground_truth is None:
        return []
    items: Any = ground_truth.get("faults", []) if isinstance(ground_truth, Mapping) else ground_truth
    if not isinstance(items, Sequence) or isinstance(items, str):
        return []
    named = dict(truth_faults(items))
    out: list[tuple[str, float, float]] = []
    for f in items:
        if not isinstance(f, Mapping):
            continue
        one = truth_faults([f])
        if not one:
            continue
        name = one[0][0]
        ivs = f.get("active")
        if not isinstance(ivs, Sequence) or isinstance(ivs, str):
            end = f.get("end_s")
            ivs = [[named[name], end]]
        for iv in ivs:
            if not isinstance(iv, Sequence) or len(iv) != 2 or not isinstance(iv[0], int | float):
                continue
            off = iv[1] if isinstance(iv[1], int | float) and not isinstance(iv[1], bool) else t_end
            if math.isfinite(iv[0]) and math.isfinite(off) and off >= iv[0]:
                out.append((name, float(iv[0]), float(off)))
    return sorted(out, key=lambda x: (x[1], x[0], x[2]))


def truth_outcomes(diag: Diagnosis) -> list[tuple[str, float, str]]:
    """For each ground-truth fault: (name, onset [s], what the diagnosis made of it, in words).

    Detected: the first alarm raised at or after the onset; isolated: the first such alarm
    whose candidates name the fault (with the delay from onset). Alarms raised before the first
    onset are false alarms.
    """
    truth = truth_faults(diag.ground_truth)
    out = []
    for name, onset in truth:
        after = sorted((a for a in diag.alarms if a.start_s >= onset), key=lambda a: a.start_s)
        named = [a for a in after if name in a.candidates]
        if named:
            a = named[0]
            text = (f"isolated at {_fmt(a.start_s, 2)} s (delay {_fmt(a.start_s - onset, 2)} s, "
                    f"{a.residual}_{a.wheel}, among {len(a.candidates)} candidates)")
        elif after:
            a = after[0]
            text = (f"detected at {_fmt(a.start_s, 2)} s by {a.residual}_{a.wheel}, "
                    "but not among the candidates")
        else:
            text = "missed (no alarm after the onset)"
        out.append((name, onset, text))
    if truth:
        first = min(t for _, t in truth)
        early = sum(1 for a in diag.alarms if a.start_s < first)
        if early:
            out.append(("(false alarms)", first, f"{early} alarm(s) raised before the first onset"))
    return out


def _truth_in_log(diag: Diagnosis) -> list[tuple[str, float]]:
    """Ground-truth onsets that fall inside the log's time span."""
    t = diag.time
    if t.size == 0:
        return []
    return [(n, s) for n, s in truth_faults(diag.ground_truth) if t[0] <= s <= t[-1]]


def _fault_wheel(name: str) -> str | None:
    try:
        return split_fault(name)[1]
    except ValueError:
        tail = name.rsplit("_", 1)[-1]
        return tail if tail in WHEELS else None


def _fsm_of(diag: Diagnosis) -> FaultSignatureMatrix:
    return diag.fsm if isinstance(diag.fsm, FaultSignatureMatrix) else build_fsm()


def merge_spans(start: np.ndarray, end: np.ndarray, gap: float) -> list[tuple[float, float]]:
    """(start, width) of the union of intervals [start, end], merging those closer than ``gap``.

    At pixel resolution thousands of short alarm episodes become a few rectangles (vectorized).
    """
    start = np.asarray(start, dtype=float)
    end = np.maximum(np.asarray(end, dtype=float), start)
    if start.size == 0:
        return []
    order = np.argsort(start, kind="stable")
    s, e = start[order], end[order]
    reach = np.maximum.accumulate(e)  # furthest end so far
    new = np.concatenate([[True], s[1:] > reach[:-1] + gap])
    first = np.flatnonzero(new)
    s_out = s[first]
    e_out = np.maximum.reduceat(e, first)
    return [(float(a), float(b - a)) for a, b in zip(s_out, e_out, strict=True)]


def _spans(alarms: Sequence[AlarmEpisode], t_end: float, gap: float = 0.0,
           *, from_onset: bool = False) -> list[tuple[float, float]]:
    """Alarm rectangles: [start_s, end_s] (or [onset_s, start_s] with ``from_onset``), merged."""
    if from_onset:
        lo = np.array([a.onset_s for a in alarms], dtype=float)
        hi = np.array([a.start_s for a in alarms], dtype=float)
    else:
        lo = np.array([a.start_s for a in alarms], dtype=float)
        hi = np.array([t_end if a.end_s is None else a.end_s for a in alarms], dtype=float)
    return merge_spans(lo, hi, gap)


def _pixel(b: Binned, t0: float) -> float:
    """Time width of one plot column [s]."""
    return (b.t_end - t0) / max(len(b.t_bin), 1)


def _mask_spans(t_bin: np.ndarray, t_end: float, mask_bins: np.ndarray) -> list[tuple[float, float]]:
    lo, hi = runs(mask_bins)
    edges = np.append(t_bin, t_end)
    return [(float(edges[a]), float(edges[b] - edges[a])) for a, b in zip(lo, hi, strict=True)]


def _axes(make: Callable[[], _T]) -> _T:
    """Axes made by ``make()`` with the font weight "normal", their offset and tick label texts
    then given the page's weight.

    A new axis's ScalarFormatter looks up a TrueType font with the current weight (a check for
    cmr10); DejaVu has no "medium", the core fonts' regular weight (see ``bgfdi_cli.report._RC``),
    and matplotlib would log a warning for it.
    """
    import matplotlib

    weight = matplotlib.rcParams["font.weight"]
    with matplotlib.rc_context({"font.weight": "normal"}):
        made = make()
    for ax in np.atleast_1d(made).ravel():
        for axis in (ax.xaxis, ax.yaxis):
            axis.offsetText.set_fontweight(weight)
            # ticks made so far (sharex made some); later ones copy the first one's label font
            for tick in (*vars(axis).get("majorTicks", ()), *vars(axis).get("minorTicks", ())):
                tick.label1.set_fontweight(weight)
                tick.label2.set_fontweight(weight)
    return made


def _rectangles(rects: Sequence[tuple[float, float, float, float]], **style: Any) -> Any:
    """One PolyCollection of the rectangles (x, width, y, height), in data coordinates."""
    from matplotlib.collections import PolyCollection

    verts = [((x, y), (x, y + h), (x + w, y + h), (x + w, y)) for x, w, y, h in rects]
    return PolyCollection(verts, **style)


def _text_block(fig: Figure, x: float, y: float, lines: Sequence[str], **kw: Any) -> None:
    """Monospaced lines, the first one's top at (x, y), one text per line on baselines 1.2 em
    apart: the same baselines in Courier (core fonts, 0.786 em high) as in DejaVu Sans Mono
    (0.76 em ascent plus half its 0.2 em line gap above the first baseline, 1.2 em pitch)."""
    font = {**MONO, **kw.pop("font", {})}
    em = font["size"] / (72.0 * fig.get_figheight())  # one em as a fraction of the page height
    for i, line in enumerate(lines):
        if line:
            fig.text(x, y - (0.86 + 1.2 * i) * em, line, va="baseline", ha="left", fontdict=font, **kw)


# -- page 1: summary ---------------------------------------------------------------------------
def page_summary(diag: Diagnosis) -> Figure:
    """Log, verdict, alarm table with candidates, unavailable residuals, masks, parameter source."""
    fig = Figure(figsize=PAGE_SIZE)
    log = diag.log
    prov = log.provenance
    fig.text(0.04, 0.95, "bgfdi — fault detection and isolation report", fontsize=15, weight="bold")
    verdict = diag.verdict.upper()
    fig.text(0.96, 0.95, f"verdict: {verdict}", fontsize=15, weight="bold", ha="right",
             color=C_ALARM if diag.alarms else C_TRUTH)
    dt = log.dt if log.n > 1 else 0.0  # a median over the whole log: once
    rate = 1.0 / dt if dt > 0 else float("nan")
    meta = diag.params.meta
    psource = meta.get("source") or ", ".join(
        str(s) for s in (meta.get("method"), meta.get("created_utc")) if s) or "parameter file"
    st = diag.settings
    lines = [
        # a file name that is not UTF-8 (lone surrogates in Python) is drawn escaped
        f"log        {prov.path.encode('utf-8', 'backslashreplace').decode('utf-8')}",
        f"format     {prov.format}   sha256 {prov.sha256[:16]}",
        f"samples    {log.n}   duration {_fmt(log.duration if log.n else 0.0, 2)} s   "
        f"rate {_fmt(rate, 1)} Hz   vehicle signals: {', '.join(sorted(log.vehicle)) or 'none'}",
        f"parameters {psource}",
        f"settings   persistence {st.persistence_s} s, hold {st.hold_s} s, "
        f"differentiator {st.differentiator}, filter {st.filter_s if st.filter_s is not None else 'auto'}",
    ]
    for note in (*prov.notes, *prov.warnings):
        lines.append(f"loader     {note}")
    for name, onset, outcome in truth_outcomes(diag):
        lines.append(f"truth      {name} from {_fmt(onset, 2)} s: {outcome}")
    _text_block(fig, 0.04, 0.91, lines[:12])

    y0 = 0.91 - 0.022 * (min(len(lines), 12) + 1)
    alarms = sorted(diag.alarms, key=lambda a: (a.start_s, WHEELS.index(a.wheel) if a.wheel in WHEELS
                                                else 9, a.residual))
    rows = [f"{'wheel':<6}{'res':<5}{'onset_s':>10}{'start_s':>10}{'end_s':>10}{'peak':>8}  candidates"]
    for a in alarms[:MAX_TABLE_ROWS]:
        rows.append(f"{a.wheel:<6}{a.residual:<5}{_fmt(a.onset_s, 2):>10}{_fmt(a.start_s, 2):>10}"
                    f"{_fmt(a.end_s, 2):>10}{_fmt(a.peak_ratio, 2):>8}  {';'.join(a.candidates) or '—'}")
    if len(alarms) > MAX_TABLE_ROWS:
        rows.append(f"… and {len(alarms) - MAX_TABLE_ROWS} more alarm episodes (alarms.csv has them all)")
    if not alarms:
        rows.append("no alarm: every residual stayed inside its envelope")
    fig.text(0.04, y0, f"Alarms ({len(alarms)})", fontsize=11, weight="bold")
    _text_block(fig, 0.04, y0 - 0.025, rows)

    side = ["Unavailable residuals"]
    side += [f"  {u.residual}: {u.reason}" for u in diag.unavailable[:20]] or ["  none"]
    if len(diag.unavailable) > 20:
        side.append(f"  … and {len(diag.unavailable) - 20} more")
    side += ["", "Masked intervals"]
    grouped: dict[tuple[float, float, str], list[str]] = {}
    for name, a, b, reason in diag.mask_intervals:  # one line per interval, its residuals listed
        grouped.setdefault((float(a), float(b), str(reason)), []).append(str(name))
    items = sorted(grouped.items())
    for (a, b, reason), names in items[:20]:
        who = "all residuals" if len(names) >= 12 else " ".join(names)
        side.append(f"  {_fmt(a, 2)}–{_fmt(b, 2)} s  {reason}: {who}")
    side += [] if items else ["  none"]
    if len(items) > 20:
        side.append(f"  … and {len(items) - 20} more")
    _text_block(fig, 0.58, y0 + 0.01, side, font={"size": 7})
    return fig


# -- pages 2–5: per wheel ----------------------------------------------------------------------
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
        self.note = fig.text(0.04, 0.925, "", fontsize=7.5)
        self.axes = _axes(lambda: fig.subplots(3, 1, sharex=True, gridspec_kw={"hspace": 0.25}))
        for ax, rk in zip(self.axes, RESIDUALS, strict=True):
            ax.set_ylabel(f"{rk} [{UNITS[rk]}]")
            ax.set_title(ARR_TITLES[rk], fontsize=9, loc="left")
        self.axes[-1].set_xlabel("time [s]")
        self.axes[-1].xaxis.set_major_locator(MaxNLocator(8, steps=_NICE))
        # one legend with and one without the fault-onset entry; the page shows one of them
        self.legends = {truth: fig.legend(handles=_legend_handles(truth), loc="upper right", ncol=5,
                                          frameon=False, fontsize=7, bbox_to_anchor=(0.9, 0.955))
                        for truth in (False, True)}
        self.drawn: list[Any] = []  # the data artists of the current page

    def clear(self) -> None:
        """Remove the previous page's data artists."""
        for artist in self.drawn:
            artist.remove()
        self.drawn.clear()


def page_wheel(diag: Diagnosis, w_idx: int, b: Binned, canvas: WheelCanvas | None = None) -> Figure:
    """r1, r2, r3 of one wheel inside their ±a envelopes (paper Figs. 8–13), alarms shaded.

    ``canvas``: a :class:`WheelCanvas` to draw on (its previous page is cleared); a new one
    when None. Returns the canvas's Figure.
    """
    wheel = WHEELS[w_idx]
    cv = WheelCanvas() if canvas is None else canvas
    cv.clear()
    fig, axes, drawn = cv.fig, cv.axes, cv.drawn
    cv.title.set_text(f"Wheel {wheel}: residuals inside their adaptive envelopes ±a")
    mine = [a for a in diag.alarms if a.wheel == wheel]
    if mine:
        n_ep = {rk: sum(1 for a in mine if a.residual == rk) for rk in RESIDUALS}
        firsts = [min((a for a in mine if a.residual == rk), key=lambda a: a.start_s)
                  for rk in RESIDUALS if n_ep[rk]]
        note = "   ".join(f"{a.residual}: {n_ep[a.residual]} alarm(s), first at {_fmt(a.start_s, 2)} s -> "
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
    truth = [(n, s) for n, s in _truth_in_log(diag) if _fault_wheel(n) in (wheel, None)]
    for k, (ax, rk) in enumerate(zip(axes, RESIDUALS, strict=True)):
        name = f"{rk}_{wheel}"
        if t.size == 0 or np.isnan(r_min[:, k]).all():
            drawn.append(ax.text(0.5, 0.5, f"{name} unavailable: {unavailable.get(name, 'not computed')}",
                                 transform=ax.transAxes, ha="center", va="center", color=C_MASK))
            ax.set_yticks([])
            ax.set_ylim(0.0, 1.0)
            continue
        env = a_max[:, k]  # a ≥ 0, the max of a over each column
        drawn += _envelope(ax, t_bin, t_end, env)
        x, y = interleave(t_bin, r_min[:, k], r_max[:, k], t_end)
        drawn += ax.plot(x, y, color=C_RES, linewidth=0.6)
        alarms = [e for e in diag.alarms if e.wheel == wheel and e.residual == rk]
        if alarms:
            drawn.append(ax.broken_barh(_spans(alarms, t_end, _pixel(b, float(t[0]))), (0, 1),
                                        transform=ax.get_xaxis_transform(), facecolor=C_ALARM, alpha=0.25))
        spans = _mask_spans(t_bin, t_end, m_bins[:, k])
        if spans:
            drawn.append(ax.broken_barh(spans, (0, 1), transform=ax.get_xaxis_transform(), facecolor="none",
                                        edgecolor=C_MASK, hatch="///", linewidth=0))
        for _fname, onset in truth:
            drawn.append(ax.axvline(onset, color=C_TRUTH, linestyle="--", linewidth=1.0))
        ax.set_ylim(*_ylim(r_min[:, k], r_max[:, k], env, m_bins[:, k]))
        ax.yaxis.set_major_locator(MaxNLocator(5))
    for fname, onset in truth:
        drawn.append(axes[0].annotate(f"{fname} onset", (onset, 1.0), xycoords=("data", "axes fraction"),
                                      xytext=(2, 2), textcoords="offset points", fontsize=7, color=C_TRUTH))
    if t.size:
        axes[-1].set_xlim(float(t[0]), t_end if t_end > t[0] else float(t[0]) + 1.0)
    else:
        axes[-1].set_xlim(0.0, 1.0)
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


def _ylim(lo: np.ndarray, hi: np.ndarray, env: np.ndarray, masked: np.ndarray) -> tuple[float, float]:
    """y-limits from the columns without masked samples (edge transients of the differentiator
    must not flatten the plot), covering the residual and ±a there, with a 5 % margin."""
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
    top = min(float(ups.max()), 1e300)
    bot = max(float(downs.min()), -1e300)
    span = top - bot if top > bot else max(abs(top), 1.0)
    return bot - 0.05 * span, top + 0.05 * span


def _legend_handles(truth: bool) -> list[Any]:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    h: list[Any] = [Line2D([], [], color=C_RES, linewidth=0.8, label="residual r (min/max per column)"),
                    Patch(facecolor=C_ENV, alpha=0.35, edgecolor=C_ENV, label="envelope ±a"),
                    Patch(facecolor=C_ALARM, alpha=0.25, label="alarm"),
                    Patch(facecolor="none", edgecolor=C_MASK, hatch="///", label="masked")]
    if truth:
        h.append(Line2D([], [], color=C_TRUTH, linestyle="--", label="fault onset (truth)"))
    return h


# -- page 6: alarm timeline --------------------------------------------------------------------
def page_timeline(diag: Diagnosis, b: Binned) -> Figure:
    """Alarm episodes of all twelve residuals on one time axis, masked spans grey."""
    fig = Figure(figsize=PAGE_SIZE)
    fig.suptitle("Alarm timeline of the twelve residuals", fontsize=13, weight="bold", x=0.04, ha="left")
    ax = _axes(lambda: fig.add_axes((0.08, 0.1, 0.88, 0.8)))
    t = diag.time
    t0 = float(t[0]) if t.size else 0.0
    t_end = b.t_end if t.size else 1.0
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
        kinds["masked"] += [(a, wd, y - 0.4, 0.8) for a, wd in _mask_spans(b.t_bin, t_end, b.masked[:, k, wi])]
        alarms = [e for e in diag.alarms if e.wheel == w and e.residual == rk]
        if alarms:
            px = _pixel(b, t0)
            pre = _spans(alarms, t_end, px, from_onset=True)  # persistence: onset → raised
            kinds["pre"] += [(a, wd, y - 0.35, 0.7) for a, wd in pre]
            kinds["raised"] += [(a, wd, y - 0.35, 0.7) for a, wd in _spans(alarms, t_end, px)]
    active = truth_intervals(diag.ground_truth, t_end)
    kinds["truth"] = [(a, e - a, len(names) - 0.4, 0.8) for _, a, e in active]
    styles: dict[str, dict[str, Any]] = {
        "unavailable": {"facecolor": "#eeeeee", "edgecolor": "none"},
        "masked": {"facecolor": C_MASK, "alpha": 0.35, "edgecolor": "none"},
        "pre": {"facecolor": C_ALARM, "alpha": 0.3, "edgecolor": "none"},
        "raised": {"facecolor": C_ALARM, "edgecolor": C_ALARM, "linewidth": 0.5},
        "truth": {"facecolor": C_TRUTH, "alpha": 0.6, "edgecolor": "none"}}
    for kind, rects in kinds.items():
        if rects:
            ax.add_collection(_rectangles(rects, **styles[kind]), autolim=False)
    for name, a, _e in active:
        ax.text(max(a, t0), len(names), f" {name}", va="center", fontsize=7)
    for fname, onset in _truth_in_log(diag):
        ax.axvline(onset, color=C_TRUTH, linestyle="--", linewidth=1.0)
        ax.annotate(f"{fname} onset", (onset, 1.0), xycoords=("data", "axes fraction"), xytext=(2, 2),
                    textcoords="offset points", fontsize=7, color=C_TRUTH)
    labels = names[::-1] + (["truth"] if active else [])
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    ax.set_ylim(-0.7, len(labels) - 0.3)
    ax.set_xlim(t0, t_end if t_end > t0 else t0 + 1.0)
    ax.set_xlabel("time [s]")
    ax.xaxis.set_major_locator(MaxNLocator(8, steps=_NICE))
    for j in range(1, len(WHEELS) + (1 if active else 0)):
        ax.axhline(j * len(RESIDUALS) - 0.5, color="#cccccc", linewidth=0.6)
    ax.set_axisbelow(True)
    ax.grid(axis="x", color="#eeeeee", linewidth=0.5)
    fig.text(0.08, 0.03, "red: alarm (light: from the excursion's onset until raised after persistence; "
             "dark: raised until cleared after hold); grey: masked; green: fault active (ground truth)",
             fontsize=8)
    return fig


# -- page 7: FSM and candidates ----------------------------------------------------------------
def alarm_patterns(diag: Diagnosis) -> list[tuple[tuple[str, ...], tuple[str, ...], int, float]]:
    """Alarm episodes grouped by their candidate faults (as the diagnosis named them).

    Returns (residuals in alarm, candidates, number of episodes, first raise time [s]) per
    distinct candidate set, ordered by first raise time; residuals in wheel-major order.
    """
    groups: dict[tuple[str, ...], list[AlarmEpisode]] = {}
    for a in diag.alarms:
        groups.setdefault(tuple(a.candidates), []).append(a)
    order = {f"{rk}_{w}": i for i, (w, rk) in enumerate((w, rk) for w in WHEELS for rk in RESIDUALS)}
    out = []
    for cands, eps in groups.items():
        res = tuple(sorted({f"{e.residual}_{e.wheel}" for e in eps}, key=lambda n: order.get(n, 99)))
        out.append((res, cands, len(eps), min(e.start_s for e in eps)))
    return sorted(out, key=lambda g: (g[3], g[0], g[1]))


def page_fsm(diag: Diagnosis) -> Figure:
    """The fault signature matrix (per wheel) and the candidate faults of each alarm."""
    fsm = _fsm_of(diag)
    fig = Figure(figsize=PAGE_SIZE)
    fig.suptitle("Fault signature matrix and isolation", fontsize=13, weight="bold", x=0.04, ha="left")
    head = f"{'fault':<14}" + "".join(f"{w:^12}" for w in WHEELS)
    sub = f"{'':<14}" + "".join(f"{'r1 r2 r3':^12}" for _ in WHEELS)
    views = [fsm.wheel_view(w) for w in WHEELS]
    labels = views[0][0]
    lines = [head, sub]
    for i, lab in enumerate(labels):
        cells = []
        for _, _, m in views:
            cells.append(" ".join(" -" if v < 0 else f"{int(v):>2}" for v in m[i]).center(12))
        lines.append(f"{lab:<14}" + "".join(cells))
    lines += ["", "1 = the fault moves the residual, - = residual unavailable;",
              "vehicle-level faults (speed, yaw_rate) move that residual on every wheel."]
    _text_block(fig, 0.04, 0.9, lines, font={"size": 8})
    groups = [g for g in fsm.isolability() if len(g) > 1]
    iso = ["Not isolable from each other (same signature):"]
    same_everywhere = len(fsm.residuals) == len(WHEELS) * len(RESIDUALS)
    iso += ["  " + " ".join(g) for g in groups
            if not same_everywhere or _fault_wheel(g[0]) in ("fl", None)]
    iso += ["  (same groups on fr, rl, rr)"] if same_everywhere else []
    iso += ["", "Undetectable with the available residuals:"]
    und = fsm.undetectable()
    iso += ["  " + " ".join(und[i:i + 6]) for i in range(0, len(und), 6)] if und else ["  none"]
    _text_block(fig, 0.58, 0.9, iso, font={"size": 7.5})

    rows = ["Alarms grouped by their candidate faults"]
    pats = alarm_patterns(diag)
    for res, cands, count, first in pats:
        rows.append(f"  {' '.join(res):<30} {count:>4} episode{'s' if count > 1 else ' '} from "
                    f"{_fmt(first, 2):>9} s -> {' '.join(cands) or 'no fault explains it'}")
    if not pats:
        rows.append("  no alarm")
    rows += ["", "Alarm episodes (first ones) and their candidates"]
    for a in sorted(diag.alarms, key=lambda e: (e.start_s, e.wheel, e.residual))[:12]:
        rows.append(f"  {a.residual}_{a.wheel:<4} from {_fmt(a.start_s, 2):>9} s -> "
                    f"{' '.join(a.candidates) or '—'}")
    _text_block(fig, 0.04, 0.36, rows, font={"size": 8})
    return fig


# -- page 8: trajectory ------------------------------------------------------------------------
def trajectory(diag: Diagnosis) -> tuple[np.ndarray, np.ndarray, str] | None:
    """Vehicle path x, y [m], shape (n,) each, and how it was obtained; None when impossible.

    From the logged pose ``x``, ``y`` when present; else dead reckoning
    ``ψ = heading`` or ``ψ = ∫ r dt`` and ``x = ∫ v·cos ψ dt``, ``y = ∫ v·sin ψ dt`` (DESIGN §2,
    trapezoidal rule) from ``speed`` and ``heading``/``yaw_rate``. Speed alone: None.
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


def page_trajectory(diag: Diagnosis, path: tuple[np.ndarray, np.ndarray, str] | None,
                    n_bins: int = DEFAULT_BINS) -> Figure:
    """x–y path with alarm starts and fault onsets marked, and speed against time."""
    fig = Figure(figsize=PAGE_SIZE)
    fig.suptitle("Vehicle trajectory", fontsize=13, weight="bold", x=0.04, ha="left")
    t = diag.time
    ax = _axes(lambda: fig.add_axes((0.06, 0.1, 0.5, 0.8)))
    if path is not None:
        x, y, how = path
        px, py = decimate_path(x, y)
        ax.plot(px, py, color=C_RES, linewidth=1.0, label=how)
        ax.plot(px[:1], py[:1], "o", color="k", markersize=4, label="start")
        if diag.alarms and t.size:
            first: dict[str, float] = {}
            for a in diag.alarms:  # first raise of each residual
                key = f"{a.residual}_{a.wheel}"
                first[key] = min(first.get(key, math.inf), a.start_s)
            ts = np.array(sorted(first.values()))
            idx = np.clip(np.searchsorted(t, ts), 0, t.size - 1)
            ax.plot(x[idx], y[idx], "x", color=C_ALARM, markersize=6, label="first alarm of a residual")
        for fname, onset in _truth_in_log(diag):
            i = int(np.clip(np.searchsorted(t, onset), 0, t.size - 1))
            ax.plot(x[i], y[i], "D", color=C_TRUTH, markersize=5)
            ax.annotate(f"{fname} onset", (x[i], y[i]), xytext=(4, 4), textcoords="offset points",
                        fontsize=7, color=C_TRUTH)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.xaxis.set_major_locator(MaxNLocator(6, steps=_NICE))
        ax.yaxis.set_major_locator(MaxNLocator(6, steps=_NICE))
        # above the axes, never over the path ("best" inside would search the path's vertices)
        ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, fontsize=7, frameon=False,
                  borderaxespad=0.2)
    else:
        ax.set_axis_off()
        ax.text(0.5, 0.5, "no pose, and no heading or yaw rate to integrate", ha="center",
                transform=ax.transAxes, color=C_MASK)
    ax2 = _axes(lambda: fig.add_axes((0.64, 0.1, 0.32, 0.8)))
    speed = diag.log.vehicle.get("speed")
    if speed is not None and t.size:
        tb, s_min, s_max = minmax_downsample(t, np.asarray(speed, float), n_bins)
        xs, ys = interleave(tb, s_min, s_max, float(t[-1]))
        ax2.plot(xs, ys, color=C_RES, linewidth=0.7)
        ax2.set_xlabel("time [s]")
        ax2.set_ylabel("speed [m/s]")
        ax2.set_title("vehicle speed", fontsize=9, loc="left")
        ax2.xaxis.set_major_locator(MaxNLocator(5, steps=_NICE))
        ax2.yaxis.set_major_locator(MaxNLocator(6, steps=_NICE))
    else:
        ax2.set_axis_off()
    return fig

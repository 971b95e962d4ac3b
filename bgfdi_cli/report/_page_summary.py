"""Page 1 of the report: the verdict, a conclusion in words per alarm, the score against the
ground truth, provenance (log, parameter file and sha256, or the warning that nominal values were
used), the alarm table, the peak |r|/a of each residual, unavailable residuals, masked intervals."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from bgfdi_cli import WHEELS
from bgfdi_cli.report._draw import fmt, text_block
from bgfdi_cli.report._style import C_ALARM, C_TRUTH, PAGE_SIZE

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import DetectionScore, Diagnosis, FaultScore

MAX_TABLE_ROWS = 34


def outcome(s: FaultScore) -> str:
    """What the diagnosis made of one ground-truth fault, in words."""
    if s.isolating is not None:
        a = s.isolating
        return (f"isolated at {fmt(a.start_s, 2)} s (delay {fmt(s.isolation_delay_s, 2)} s, "
                f"{a.residual}_{a.wheel}, among {len(a.candidates)} candidates)")
    if s.detecting is not None:
        a = s.detecting
        return f"detected at {fmt(a.start_s, 2)} s by {a.residual}_{a.wheel}, but not among the candidates"
    return "missed (no alarm after the onset)"


def truth_outcomes(score: DetectionScore | None) -> list[tuple[str, float, str]]:
    """(fault name, onset [s], :func:`outcome`) for each ground-truth fault, then the false alarms
    raised before the first onset (when the truth has a fault and there are any)."""
    if score is None:
        return []
    out = [(s.fault, s.onset_s, outcome(s)) for s in score.faults]
    first = score.first_onset_s
    if first is not None and score.false_alarms:
        out.append(("(false alarms)", first, f"{len(score.false_alarms)} alarm(s) raised before the first onset"))
    return out


PART_WORDS = {"r1": "electrical part (ARR1)", "r2": "motor mechanics (ARR2)", "r3": "wheel side (ARR3)"}
MAX_CONCLUSIONS = 8


def conclusions(diag: Diagnosis) -> list[str]:
    """One sentence per alarm episode, in time order (at most :data:`MAX_CONCLUSIONS`, then
    "+N more"): the residual and wheel in words, when, how far outside its threshold, and the
    most likely fault with its size estimate; or a sentence saying that nothing was raised."""
    from bgfdi_cli.isolation import WHEEL_WORDS, describe

    alarms = sorted(diag.alarms, key=lambda a: (a.start_s, a.wheel, a.residual))
    if not alarms:
        dur = diag.log.duration if diag.log.n else 0.0
        return [f"No alarm: every available residual stayed inside its adaptive envelope over the "
                f"{fmt(dur, 1)} s log."]
    out = []
    for a in alarms[:MAX_CONCLUSIONS]:
        wheel = WHEEL_WORDS.get(a.wheel, a.wheel)
        head = (f"{a.residual}_{a.wheel} ({wheel} wheel, {PART_WORDS.get(a.residual, a.residual)}) "
                f"left its envelope at {fmt(a.onset_s, 2)} s, alarm at {fmt(a.start_s, 2)} s"
                + ("" if a.end_s is None else f" until {fmt(a.end_s, 2)} s")
                + f", peak {fmt(a.peak_ratio, 1)}× its threshold")
        if a.candidates and a.magnitude is not None:
            lo = a.magnitude_low if a.magnitude_low is not None else float("nan")
            hi = a.magnitude_high if a.magnitude_high is not None else float("nan")
            why = f"most likely {describe(a.candidates[0], a.magnitude, lo, hi)}"
            if a.explained is not None:
                why += f" (explains {100 * a.explained:.0f} %)"
            if len(a.candidates) > 1:
                why += f"; also consistent: {', '.join(a.candidates[1:4])}" + (
                    " …" if len(a.candidates) > 4 else "")
        elif a.candidates:
            why = f"consistent with {', '.join(a.candidates[:4])}" + (" …" if len(a.candidates) > 4 else "")
        else:
            why = "no single fault of the signature matrix explains it"
        out.append(f"{head}: {why}" + ("" if why.endswith("…") else "."))
    if len(alarms) > MAX_CONCLUSIONS:
        out.append(f"+{len(alarms) - MAX_CONCLUSIONS} more alarm episodes (the table below, alarms.csv)")
    return out


def peak_ratios(diag: Diagnosis) -> np.ndarray:
    """max |r|/a of each residual (3, 4) over its unmasked samples; NaN when none."""
    if hasattr(diag, "peak_ratios"):  # the same maxima, a chunk of rows at a time (memory maps)
        return diag.peak_ratios()
    r, a = diag.residuals, diag.thresholds
    out = np.full((3, 4), np.nan)
    if r.size == 0:
        return out
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.abs(r) / a
    q[diag.masked | ~np.isfinite(q)] = np.nan
    ok = ~np.isnan(q).all(axis=0)
    out[ok] = np.nanmax(q[:, ok], axis=0)
    return out


def _fit(line: str, width: int = 178) -> str:
    """``line`` shortened in its middle to ``width`` characters (a long path keeps both ends)."""
    return line if len(line) <= width else line[:60] + "…" + line[-(width - 61):]


def _wrap(lines: list[str], width: int) -> list[str]:
    import textwrap

    return [w for line in lines for w in (textwrap.wrap(line, width, subsequent_indent="    ") or [""])]


def page_summary(diag: Diagnosis, peaks: np.ndarray | None = None) -> Figure:
    """Verdict, conclusions in words, the score against the ground truth, provenance, the alarm
    table with candidates, the peak |r|/a of every residual (``peaks``, shape (3, 4), when
    already computed: :attr:`._binning.Binned.peak`), unavailable residuals, masks."""
    from bgfdi_cli.diagnosis import score

    fig = Figure(figsize=PAGE_SIZE)
    log = diag.log
    prov = log.provenance
    fig.text(0.04, 0.95, "bgfdi — fault detection and isolation report", fontsize=15, weight="bold")
    verdict = diag.verdict.upper()
    fig.text(0.96, 0.95, f"verdict: {verdict}", fontsize=15, weight="bold", ha="right",
             color=C_ALARM if diag.alarms else C_TRUTH)
    # -- conclusions, in words
    y = 0.905
    fig.text(0.04, y, "Conclusion", fontsize=11, weight="bold")
    y -= 0.03
    for line in _wrap(conclusions(diag), 185):
        fig.text(0.04 if not line.startswith("    ") else 0.055, y, line.strip(), fontsize=8.5,
                 color=C_ALARM if diag.alarms else "k", va="baseline")
        y -= 0.021
    from bgfdi_cli.isolation import estimate_lines

    several = [s for s in estimate_lines(diag.alarms, diag.diagnoses) if s.startswith("several faults")]
    for line in _wrap(several[:2], 185):
        fig.text(0.04, y, line.strip(), fontsize=8.5, color=C_ALARM, va="baseline")
        y -= 0.021
    # -- the score against the ground truth
    scored = None if diag.ground_truth is None else score(diag, diag.ground_truth)
    y -= 0.012
    fig.text(0.04, y, "Against the ground truth", fontsize=11, weight="bold")
    y -= 0.028
    if scored is None:
        truth_lines = ["no ground truth (no <log>.truth.json beside the log): detection not scored"]
    else:
        truth_lines = [f"{name} from {fmt(onset, 2)} s: {said}" for name, onset, said in truth_outcomes(scored)]
        n_f = len(scored.faults)
        found = sum(1 for f in scored.faults if f.detecting is not None)
        isolated = sum(1 for f in scored.faults if f.isolating is not None)
        truth_lines.insert(0, f"{found}/{n_f} faults detected, {isolated}/{n_f} isolated, "
                              f"{len(scored.false_alarms)} false alarm(s)" if n_f else
                           f"healthy truth: {len(scored.false_alarms)} false alarm(s)")
    for line in _wrap(truth_lines[:6], 185):
        fig.text(0.04, y, line.strip(), fontsize=8.5, va="baseline")
        y -= 0.021
    # -- provenance
    dt = log.dt if log.n > 1 else 0.0  # a median over the whole log: once
    rate = 1.0 / dt if dt > 0 else float("nan")
    meta = diag.params.meta
    origin = diag.params.origin
    warn = False
    if origin.get("source") == "file":
        psource = f"{origin['path']}   sha256 {origin['sha256']}" + "".join(
            f", {s}" for s in (meta.get("method"), meta.get("created_utc")) if s)
    elif origin.get("source") == "reference":
        warn = True
        psource = (f"NOMINAL REFERENCE VALUES of configuration {origin.get('configuration')} "
                   "(no parameter file given: identify the vehicle and pass -p)")
    else:
        psource = meta.get("source") or ", ".join(
            str(s) for s in (meta.get("method"), meta.get("created_utc")) if s) or "in memory"
    st = diag.settings
    lines = [
        # a file name that is not UTF-8 (lone surrogates in Python) is drawn escaped
        f"log        {prov.path.encode('utf-8', 'backslashreplace').decode('utf-8')}",
        f"format     {prov.format}   sha256 {prov.sha256}",
        f"samples    {log.n}   duration {fmt(log.duration if log.n else 0.0, 2)} s   "
        f"rate {fmt(rate, 1)} Hz   vehicle signals: {', '.join(sorted(log.vehicle)) or 'none'}",
        f"parameters {psource}",
        f"settings   persistence {st.persistence_s} s, hold {st.hold_s} s, "
        f"differentiator {st.differentiator}, filter {st.filter_s if st.filter_s is not None else 'auto'}",
    ]
    for note in (*prov.notes, *prov.warnings):
        lines.append(f"loader     {note}")
    y -= 0.012
    fig.text(0.04, y, "Provenance", fontsize=11, weight="bold")
    y -= 0.012
    lines = [_fit(line) for line in lines[:9]]
    text_block(fig, 0.04, y, lines)
    if warn:
        fig.texts[-(len(lines) - 3)].set_color(C_ALARM)  # the parameters line
    y -= 0.0181 * (len(lines) + 1)

    # -- the alarm table, and beside it the peak |r|/a of each residual, unavailable, masks
    y0 = y - 0.01
    alarms = sorted(diag.alarms, key=lambda a: (a.start_s, WHEELS.index(a.wheel) if a.wheel in WHEELS
                                                else 9, a.residual))
    room = max(3, int((y0 - 0.06) / 0.0181) - 1)
    rows = [f"{'wheel':<6}{'res':<5}{'onset_s':>10}{'start_s':>10}{'end_s':>10}{'peak':>8}  candidates"]
    for a in alarms[:room]:
        rows.append(f"{a.wheel:<6}{a.residual:<5}{fmt(a.onset_s, 2):>10}{fmt(a.start_s, 2):>10}"
                    f"{fmt(a.end_s, 2):>10}{fmt(a.peak_ratio, 2):>8}  {';'.join(a.candidates[:4]) or '—'}")
    if len(alarms) > room:
        rows.append(f"+{len(alarms) - room} more alarm episodes (alarms.csv has them all)")
    if not alarms:
        rows.append("no alarm: every residual stayed inside its envelope")
    fig.text(0.04, y0, f"Alarms ({len(alarms)})", fontsize=11, weight="bold")
    text_block(fig, 0.04, y0 - 0.012, rows)

    _peak_map(fig, peak_ratios(diag) if peaks is None else peaks)
    side = ["Unavailable residuals"]
    side += [f"  {u.residual}: {u.reason}" for u in diag.unavailable[:6]] or ["  none"]
    if len(diag.unavailable) > 6:
        side.append(f"  +{len(diag.unavailable) - 6} more")
    side += ["", "Masked intervals"]
    grouped: dict[tuple[float, float, str], list[str]] = {}
    for name, a, b, reason in diag.mask_intervals:  # one line per interval, its residuals listed
        grouped.setdefault((float(a), float(b), str(reason)), []).append(str(name))
    items = sorted(grouped.items())
    for (a, b, reason), names in items[:8]:
        who = "all residuals" if len(names) >= 12 else " ".join(names)
        side.append(f"  {fmt(a, 2)}–{fmt(b, 2)} s  {reason}: {who}"[:70])
    side += [] if items else ["  none"]
    if len(items) > 8:
        side.append(f"  +{len(items) - 8} more")
    fits = max(4, int((y0 - 0.012 - 0.33) / (1.2 * 7 / (72 * PAGE_SIZE[1]))))  # above the heat map
    text_block(fig, 0.6, y0 - 0.012, side if len(side) <= fits else [*side[:fits - 1], "  …"],
               font={"size": 7})
    return fig


def _peak_map(fig: Figure, q: np.ndarray) -> None:
    """The peak |r|/a of the twelve residuals as a 3 × 4 heat map, each cell with its value."""
    from matplotlib.colors import LinearSegmentedColormap

    ax = fig.add_axes((0.64, 0.07, 0.3, 0.22))
    cmap = LinearSegmentedColormap.from_list("peak", ["#f4f7fb", "#fbe3c2", C_ALARM])
    top = max(2.0, float(np.nanmax(q))) if np.isfinite(q).any() else 2.0
    ax.imshow(np.nan_to_num(q, nan=0.0), cmap=cmap, vmin=0.0, vmax=top, aspect="auto")
    for k in range(3):
        for w in range(4):
            v = q[k, w]
            ax.text(w, k, "n/a" if not np.isfinite(v) else f"{v:.2f}", ha="center", va="center", fontsize=8,
                    color="white" if np.isfinite(v) and v > 0.6 * top else "k",
                    weight="bold" if np.isfinite(v) and v > 1 else "normal")
    ax.set_xticks(range(4), list(WHEELS))
    ax.set_yticks(range(3), ["r1", "r2", "r3"])
    ax.tick_params(length=0)
    ax.set_title("peak |r|/a outside masked spans (> 1: outside the envelope)", loc="left", fontsize=8)

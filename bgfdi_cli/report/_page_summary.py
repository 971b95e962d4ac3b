"""Page 1 of the report: log, verdict, what became of the ground truth, the alarm table,
unavailable residuals, masked intervals, parameter source."""

from __future__ import annotations

from typing import TYPE_CHECKING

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


def page_summary(diag: Diagnosis) -> Figure:
    """Log, verdict, alarm table with candidates, unavailable residuals, masks, parameter source."""
    from bgfdi_cli.diagnosis import score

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
    origin = diag.params.origin
    if origin.get("source") == "file":
        psource = f"{origin['path']}   sha256 {origin['sha256'][:16]}" + "".join(
            f", {s}" for s in (meta.get("method"), meta.get("created_utc")) if s)
    elif origin.get("source") == "reference":
        psource = (f"NOMINAL REFERENCE VALUES of configuration {origin.get('configuration')} "
                   "(no parameter file given: identify the vehicle and pass -p)")
    else:
        psource = meta.get("source") or ", ".join(
            str(s) for s in (meta.get("method"), meta.get("created_utc")) if s) or "in memory"
    st = diag.settings
    lines = [
        # a file name that is not UTF-8 (lone surrogates in Python) is drawn escaped
        f"log        {prov.path.encode('utf-8', 'backslashreplace').decode('utf-8')}",
        f"format     {prov.format}   sha256 {prov.sha256[:16]}",
        f"samples    {log.n}   duration {fmt(log.duration if log.n else 0.0, 2)} s   "
        f"rate {fmt(rate, 1)} Hz   vehicle signals: {', '.join(sorted(log.vehicle)) or 'none'}",
        f"parameters {psource}",
        f"settings   persistence {st.persistence_s} s, hold {st.hold_s} s, "
        f"differentiator {st.differentiator}, filter {st.filter_s if st.filter_s is not None else 'auto'}",
    ]
    from bgfdi_cli.isolation import estimate_lines

    lines += [f"fault      {said}" for said in estimate_lines(diag.alarms, diag.diagnoses)[:4]]
    for note in (*prov.notes, *prov.warnings):
        lines.append(f"loader     {note}")
    scored = None if diag.ground_truth is None else score(diag, diag.ground_truth)
    for name, onset, said in truth_outcomes(scored):
        lines.append(f"truth      {name} from {fmt(onset, 2)} s: {said}")
    text_block(fig, 0.04, 0.91, lines[:12])

    y0 = 0.91 - 0.022 * (min(len(lines), 12) + 1)
    alarms = sorted(diag.alarms, key=lambda a: (a.start_s, WHEELS.index(a.wheel) if a.wheel in WHEELS
                                                else 9, a.residual))
    rows = [f"{'wheel':<6}{'res':<5}{'onset_s':>10}{'start_s':>10}{'end_s':>10}{'peak':>8}  candidates"]
    for a in alarms[:MAX_TABLE_ROWS]:
        rows.append(f"{a.wheel:<6}{a.residual:<5}{fmt(a.onset_s, 2):>10}{fmt(a.start_s, 2):>10}"
                    f"{fmt(a.end_s, 2):>10}{fmt(a.peak_ratio, 2):>8}  {';'.join(a.candidates) or '—'}")
    if len(alarms) > MAX_TABLE_ROWS:
        rows.append(f"… and {len(alarms) - MAX_TABLE_ROWS} more alarm episodes (alarms.csv has them all)")
    if not alarms:
        rows.append("no alarm: every residual stayed inside its envelope")
    fig.text(0.04, y0, f"Alarms ({len(alarms)})", fontsize=11, weight="bold")
    text_block(fig, 0.04, y0 - 0.025, rows)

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
        side.append(f"  {fmt(a, 2)}–{fmt(b, 2)} s  {reason}: {who}")
    side += [] if items else ["  none"]
    if len(items) > 20:
        side.append(f"  … and {len(items) - 20} more")
    text_block(fig, 0.58, y0 + 0.01, side, font={"size": 7})
    return fig

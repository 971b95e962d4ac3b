"""The HTML report's text parts: verdict and conclusions, provenance, the ground truth scored,
the alarm table, unavailable residuals and masked intervals, and the fault signature matrix with
the observed signature highlighted. Every string from the inputs is HTML-escaped."""

from __future__ import annotations

import html
import math
from typing import TYPE_CHECKING

from bgfdi_cli import WHEELS
from bgfdi_cli.isolation import split_fault
from bgfdi_cli.model import RESIDUALS

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import AlarmEpisode, Diagnosis, FaultScore

#: rows of the alarm table (alarms.csv has them all)
MAX_ALARM_ROWS = 500
WORDS = {"r1": "the electrical part (r1)", "r2": "the motor mechanics (r2)", "r3": "the wheel side (r3)"}


def esc(s: object) -> str:
    """``s`` as HTML text (a file name that is not UTF-8 shown with escapes)."""
    return html.escape(str(s).encode("utf-8", "backslashreplace").decode("utf-8"))


def fmt(v: float | None, nd: int = 3) -> str:
    """``v`` with ``nd`` decimals; ``—`` for None or a non-finite value."""
    if v is None or not math.isfinite(v):
        return "—"
    return f"{v:.{nd}f}"


def _order(a: AlarmEpisode) -> tuple[float, int, str]:
    return (a.start_s, WHEELS.index(a.wheel) if a.wheel in WHEELS else 9, a.residual)


def conclusions(diag: Diagnosis) -> list[str]:
    """One sentence per residual that raised alarms (its first alarm), in order of raise time."""
    firsts: dict[tuple[str, str], AlarmEpisode] = {}
    counts: dict[tuple[str, str], int] = {}
    for a in sorted(diag.alarms, key=_order):
        key = (a.wheel, a.residual)
        firsts.setdefault(key, a)
        counts[key] = counts.get(key, 0) + 1
    out = []
    for key, a in firsts.items():
        cands = ", ".join(a.candidates) or "no single fault explains it"
        more = f" ({counts[key]} alarm episodes in all)" if counts[key] > 1 else ""
        out.append(f"Wheel {esc(a.wheel)}: {WORDS.get(a.residual, esc(a.residual))} left its envelope at "
                   f"{fmt(a.onset_s)} s and raised an alarm at {fmt(a.start_s)} s, peaking at "
                   f"{fmt(a.peak_ratio, 2)}× its threshold{more}. Candidates: {esc(cands)}.")
    return out


def _outcome(s: FaultScore) -> str:
    if s.isolating is not None:
        a = s.isolating
        return (f"isolated at {fmt(a.start_s)} s (delay {fmt(a.start_s - s.onset_s)} s, "
                f"{a.residual}_{a.wheel}, among {len(a.candidates)} candidates)")
    if s.detecting is not None:
        a = s.detecting
        return (f"detected at {fmt(a.start_s)} s (delay {fmt(a.start_s - s.onset_s)} s) by "
                f"{a.residual}_{a.wheel}, but not among its candidates")
    return "missed (no alarm after the onset)"


def summary_html(diag: Diagnosis) -> str:
    """The summary section: verdict, conclusions, provenance, truth, alarms, unavailable, masks."""
    from bgfdi_cli.diagnosis import score

    log, prov, st = diag.log, diag.log.provenance, diag.settings
    fault = bool(diag.alarms)
    dt = log.dt if log.n > 1 else 0.0
    rate = 1.0 / dt if dt > 0 else float("nan")
    meta, origin = diag.params.meta, diag.params.origin
    reference = origin.get("source") == "reference"
    if origin.get("source") == "file":
        psource = f"{origin['path']} (sha256 {origin['sha256'][:16]})" + "".join(
            f", {s}" for s in (meta.get("method"), meta.get("created_utc")) if s)
    elif reference:
        psource = (f"nominal reference values of configuration {origin.get('configuration')}: no parameter "
                   "file was given, and a vehicle that differs from them can read healthy; identify it "
                   "(bgfdi identify) and pass -p")
    else:
        psource = meta.get("source") or ", ".join(
            str(s) for s in (meta.get("method"), meta.get("created_utc")) if s) or "in memory"
    parts = [f'<section id="summary"><h1>bgfdi — fault detection and isolation report'
             f'<span class="verdict {"fault" if fault else "healthy"}" id="verdict">'
             f'{esc(diag.verdict.upper())}</span></h1>']
    said = conclusions(diag)
    if said:
        parts.append('<ul class="conclusions">' + "".join(f"<li>{s}</li>" for s in said) + "</ul>")
    else:
        parts.append('<p class="conclusions">No alarm: every residual stayed inside its envelope.</p>')
    rows = [
        ("log", esc(prov.path)), ("format", esc(prov.format)), ("sha256", f"<code>{esc(prov.sha256)}</code>"),
        ("samples", f"{log.n} over {fmt(log.duration if log.n else 0.0, 2)} s at {fmt(rate, 1)} Hz"),
        ("vehicle signals", esc(", ".join(sorted(log.vehicle)) or "none")),
        ("parameters", f'<strong class="warning">{esc(psource)}</strong>' if reference else esc(psource)),
        ("settings", esc(f"persistence {st.persistence_s} s, hold {st.hold_s} s, differentiator "
                         f"{diag.differentiator}, filter σ {fmt(diag.filter_s * 1e3, 2)} ms")),
    ]
    rows += [("loader", esc(n)) for n in prov.notes]
    rows += [("warning", esc(n)) for n in prov.warnings]
    if diag.ground_truth is not None:
        sc = score(diag, diag.ground_truth)
        rows += [("truth", esc(f"{s.fault} from {fmt(s.onset_s, 2)} s: {_outcome(s)}")) for s in sc.faults]
        if sc.first_onset_s is not None and sc.false_alarms:
            rows.append(("truth", esc(f"{len(sc.false_alarms)} alarm(s) raised before the first onset "
                                      f"({fmt(sc.first_onset_s, 2)} s)")))
        if not sc.faults:
            rows.append(("truth", esc(f"no fault in the ground truth ({diag.ground_truth.scenario})")))
    parts.append('<table class="kv" id="provenance">' + "".join(
        f"<tr><th>{k}</th><td>{v}</td></tr>" for k, v in rows) + "</table>")
    parts.append(_alarm_table(diag))
    parts.append(_unavailable_and_masks(diag))
    parts.append("</section>")
    return "\n".join(parts)


def _alarm_table(diag: Diagnosis) -> str:
    alarms = sorted(diag.alarms, key=_order)
    head = ("<tr><th>wheel</th><th>residual</th><th>onset [s]</th><th>raised [s]</th><th>cleared [s]</th>"
            "<th>peak |r|/a</th><th>candidates</th></tr>")
    body = [f"<tr><td>{esc(a.wheel)}</td><td>{esc(a.residual)}</td><td>{fmt(a.onset_s)}</td>"
            f"<td>{fmt(a.start_s)}</td><td>{fmt(a.end_s) if a.end_s is not None else 'active at end'}</td>"
            f"<td>{fmt(a.peak_ratio, 2)}</td><td>{esc(' '.join(a.candidates) or '—')}</td></tr>"
            for a in alarms[:MAX_ALARM_ROWS]]
    if len(alarms) > MAX_ALARM_ROWS:
        body.append(f'<tr><td colspan="7">+{len(alarms) - MAX_ALARM_ROWS} more alarm episodes '
                    "(alarms.csv has them all)</td></tr>")
    if not alarms:
        body.append('<tr><td colspan="7">no alarm</td></tr>')
    return (f'<h2>Alarms ({len(alarms)})</h2><table class="grid" id="alarms">{head}'
            + "".join(body) + "</table>")


def _unavailable_and_masks(diag: Diagnosis) -> str:
    un = "".join(f"<li>{esc(u.residual)}: {esc(u.reason)}</li>" for u in diag.unavailable) or "<li>none</li>"
    grouped: dict[tuple[float, float, str], list[str]] = {}
    for name, a, b, reason in diag.mask_intervals:
        grouped.setdefault((float(a), float(b), str(reason)), []).append(str(name))
    items = sorted(grouped.items())
    masks = "".join(f"<li>{fmt(a, 2)}–{fmt(b, 2)} s, {esc(reason)}: "
                    f"{'all residuals' if len(names) >= 12 else esc(' '.join(names))}</li>"
                    for (a, b, reason), names in items[:100])
    if len(items) > 100:
        masks += f"<li>+{len(items) - 100} more</li>"
    return (f'<div class="cols"><div><h3>Unavailable residuals</h3><ul>{un}</ul></div>'
            f'<div><h3>Masked intervals</h3><ul>{masks or "<li>none</li>"}</ul></div></div>')


def observed(diag: Diagnosis) -> tuple[set[str], set[tuple[str, str | None]]]:
    """The observed signature: residual names that raised alarms; and the candidate faults of
    those alarms as (target, wheel or None)."""
    res = {f"{a.residual}_{a.wheel}" for a in diag.alarms}
    cands: set[tuple[str, str | None]] = set()
    for a in diag.alarms:
        for c in a.candidates:
            try:
                cands.add(split_fault(c))
            except ValueError:
                continue
    return res, cands


def fsm_html(diag: Diagnosis) -> str:
    """The fault signature matrix, per wheel r1 r2 r3, as a table: the columns of the residuals in
    alarm (the observed signature) and the cells of the candidate faults highlighted."""
    fsm = diag.fsm
    views = [fsm.wheel_view(w) for w in WHEELS]
    labels = views[0][0]
    obs, cands = observed(diag)
    head1 = '<tr><th rowspan="2">fault</th>' + "".join(
        f'<th colspan="{len(RESIDUALS)}">{w}</th>' for w in WHEELS) + "</tr>"
    head2 = "<tr>" + "".join(
        f'<th class="{"obs" if f"{rk}_{w}" in obs else ""}">{rk}</th>' for w in WHEELS for rk in RESIDUALS) + "</tr>"
    body = []
    for i, lab in enumerate(labels):
        cells = []
        for w, (_, _, m) in zip(WHEELS, views, strict=True):
            cand = (lab, w) in cands or (lab, None) in cands
            for j, rk in enumerate(RESIDUALS):
                v = int(m[i, j])
                cls = ["on" if v == 1 else "na" if v < 0 else "off"]
                if f"{rk}_{w}" in obs:
                    cls.append("obs")
                if cand:
                    cls.append("cand")
                cells.append(f'<td class="{" ".join(cls)}">{"1" if v == 1 else "–" if v < 0 else ""}</td>')
        name_cls = ' class="cand"' if any((lab, w) in cands for w in (*WHEELS, None)) else ""
        body.append(f"<tr><th{name_cls}>{esc(lab)}</th>" + "".join(cells) + "</tr>")
    sig = ", ".join(sorted(obs, key=lambda n: (WHEELS.index(n[3:]) if n[3:] in WHEELS else 9, n))) or "none"
    cand_names = sorted({c for a in diag.alarms for c in a.candidates})
    legend = ('<p class="legend"><span class="sw on">1</span> the fault moves the residual '
              '<span class="sw na">–</span> residual unavailable '
              '<span class="sw obs">&nbsp;</span> residual in alarm (observed signature) '
              '<span class="sw cand">&nbsp;</span> candidate fault of an alarm. Vehicle-level faults '
              "(speed, yaw_rate) move that residual on every wheel.</p>")
    return (f'<section id="fsm"><h2>Fault signature matrix</h2><p>Observed signature: <b id="signature">'
            f"{esc(sig)}</b>; candidates: <b>{esc(' '.join(cand_names) or 'none')}</b></p>{legend}"
            f'<table class="fsm" id="fsm-table">{head1}{head2}' + "".join(body) + "</table></section>")

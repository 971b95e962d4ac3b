"""Page 7 of the report: the fault signature matrix as a heat map with the observed signature and
the candidates' signatures framed, isolability, and every alarm with its candidates."""

from __future__ import annotations

from typing import TYPE_CHECKING

from matplotlib.figure import Figure

from bgfdi_cli import WHEELS
from bgfdi_cli.isolation import split_fault
from bgfdi_cli.model import RESIDUALS
from bgfdi_cli.report._draw import fmt, text_block
from bgfdi_cli.report._style import PAGE_SIZE

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import AlarmEpisode, Diagnosis


def fault_wheel(name: str) -> str | None:
    """The wheel of a fault name (``R_rl`` → ``rl``), None for a vehicle-level one (``speed``)."""
    try:
        return split_fault(name)[1]
    except ValueError:
        tail = name.rsplit("_", 1)[-1]
        return tail if tail in WHEELS else None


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


MAX_EPISODES = 22


def page_fsm(diag: Diagnosis) -> Figure:
    """The fault signature matrix as a heat map (faults × the twelve residuals), the observed
    signature below it, the signatures of the candidates framed; isolability; every alarm."""
    import numpy as np
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Rectangle

    from bgfdi_cli.report._style import C_ALARM, C_RES

    fsm = diag.fsm
    fig = Figure(figsize=PAGE_SIZE)
    fig.suptitle("Fault signature matrix and isolation", fontsize=13, weight="bold", x=0.04, ha="left")
    views = [fsm.wheel_view(w) for w in WHEELS]
    labels = list(views[0][0])
    mat = np.concatenate([np.asarray(m, dtype=float) for _, _, m in views], axis=1)  # (faults, 12)
    observed = np.zeros(mat.shape[1])
    alarmed = {(a.wheel, a.residual) for a in diag.alarms}
    for j, (w, rk) in enumerate((w, rk) for w in WHEELS for rk in RESIDUALS):
        observed[j] = 1.0 if (w, rk) in alarmed else 0.0
    grid = np.vstack([mat, np.full((1, mat.shape[1]), np.nan), observed[None, :]])
    ax = fig.add_axes((0.1, 0.1, 0.42, 0.78))
    codes = np.where(np.isnan(grid), 3, np.where(grid < 0, 2, grid))  # 0, 1, 2 unavailable, 3 gap
    cmap = ListedColormap(["#f4f7fb", C_RES, "#d0d0d0", "white"])
    ax.imshow(codes, cmap=cmap, vmin=-0.5, vmax=3.5, aspect="auto", interpolation="nearest")
    n_f = len(labels)
    obs_row = n_f + 1
    for j in range(mat.shape[1]):  # the observed signature in the alarm colour
        if observed[j]:
            ax.add_patch(Rectangle((j - 0.5, obs_row - 0.5), 1, 1, facecolor=C_ALARM, edgecolor="none"))
    for x in (2.5, 5.5, 8.5):
        ax.axvline(x, color="k", linewidth=0.8)
    ax.set_xticks(range(12), [rk for _ in WHEELS for rk in RESIDUALS], fontsize=7)
    ax.set_yticks([*range(n_f), obs_row], [*labels, "observed"], fontsize=7)
    ax.tick_params(length=0)
    for k, w in enumerate(WHEELS):
        ax.text(3 * k + 1, -0.9, w, ha="center", va="bottom", fontsize=9, weight="bold")
    # the candidates' signatures, framed on their wheel: what matches the observed pattern
    cand = {c for a in diag.alarms for c in a.candidates}
    framed = set()
    for c in sorted(cand):
        w = fault_wheel(c)
        target = c.rsplit("_", 1)[0] if w is not None and c.endswith("_" + w) else c
        if target not in labels:
            continue
        i = labels.index(target)
        for k, ww in enumerate(WHEELS):
            if w in (ww, None) and any(wh == ww for wh, _ in alarmed) and (i, k) not in framed:
                framed.add((i, k))
                ax.add_patch(Rectangle((3 * k - 0.45, i - 0.45), 2.9, 0.9, facecolor="none",
                                       edgecolor=C_ALARM, linewidth=1.4))
    for i in sorted({i for i, _ in framed}):
        ax.get_yticklabels()[i].set_color(C_ALARM)
    ax.set_xlim(-0.5, 11.5)
    ax.set_ylim(obs_row + 0.5, -0.5)
    legend = ["dark: the fault moves the residual;  grey: residual unavailable;  red frame: a candidate's",
              "signature on the alarmed wheel;  bottom row: residuals in alarm (observed signature)"]
    for i, line in enumerate(legend):
        fig.text(0.1, 0.06 - 0.018 * i, line, fontsize=7)
    if not diag.alarms:
        fig.text(0.1, 0.025, "no alarm: the observed signature is all zeros (no fault detected)", fontsize=7.5)

    groups = [g for g in fsm.isolability() if len(g) > 1]
    iso = ["Not isolable from each other (same signature):"]
    same_everywhere = len(fsm.residuals) == len(WHEELS) * len(RESIDUALS)
    iso += ["  " + " ".join(g) for g in groups
            if not same_everywhere or fault_wheel(g[0]) in ("fl", None)]
    iso += ["  (same groups on fr, rl, rr)"] if same_everywhere else []
    iso += ["", "Undetectable with the available residuals:"]
    und = fsm.undetectable()
    iso += ["  " + " ".join(und[i:i + 6]) for i in range(0, len(und), 6)] if und else ["  none"]
    iso = iso[:12]
    text_block(fig, 0.56, 0.9, iso, font={"size": 7.5})

    rows = ["Alarms grouped by their candidate faults"]
    pats = alarm_patterns(diag)
    for res, cands, count, first in pats[:6]:
        rows.append(f"  {' '.join(res)[:26]:<26} {count:>3} ep. from {fmt(first, 2):>7} s -> "
                    f"{' '.join(cands[:4]) or 'no fault explains it'}"[:88])
    if len(pats) > 6:
        rows.append(f"  +{len(pats) - 6} more groups")
    if not pats:
        rows.append("  no alarm: every residual stayed inside its envelope")
    alarms = sorted(diag.alarms, key=lambda e: (e.start_s, e.wheel, e.residual))
    rows += ["", f"Alarm episodes ({len(alarms)}) and their candidates"]
    for a in alarms[:MAX_EPISODES]:
        rows.append(f"  {a.residual}_{a.wheel:<4} {fmt(a.onset_s, 2):>8}–{fmt(a.end_s, 2):>8} s -> "
                    f"{' '.join(a.candidates[:5]) or '—'}"[:88])
    if len(alarms) > MAX_EPISODES:
        rows.append(f"  +{len(alarms) - MAX_EPISODES} more (alarms.csv has them all)")
    if not alarms:
        rows.append("  none")
    text_block(fig, 0.56, 0.9 - 0.0181 * (len(iso) + 1.5), rows, font={"size": 7.5})
    return fig

"""``bgfdi fsm``: print the ARRs, the structural fault signature matrix, isolability and detectability.

The ARRs and their thresholds are printed from the model the residual engine evaluates
(``bgfdi_cli.model``), and the matrix is derived from the same term lists, so what is printed is
what is computed."""

from __future__ import annotations

import json
import unicodedata

import click

from bgfdi_cli import WHEELS, model
from bgfdi_cli.isolation import FaultSignatureMatrix, all_residual_names, build_fsm, split_fault


def _parse_available(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [t.strip() for t in text.split(",") if t.strip()]
    known = set(all_residual_names())
    for n in names:
        if n not in known:
            raise click.BadParameter(f"unknown residual {n!r} (expected e.g. r1_fl, r3_rr)",
                                     param_hint="'--available'")
    return names


def _arrs_doc() -> list[dict[str, str]]:
    """The three ARRs of one wheel and their thresholds, as the engine evaluates them."""
    return [{"name": a.name, "title": a.title, "unit": a.unit, "equation": model.equation(a),
             "threshold": model.threshold_equation(a)} for a in model.ARRS]


def _width(text: str) -> int:
    """Columns ``text`` takes on a terminal (combining marks, as in θ̇, take none)."""
    return sum(1 for ch in text if not unicodedata.combining(ch))


def _arr_lines() -> list[str]:
    docs = _arrs_doc()
    width = max(_width(d["equation"]) for d in docs)
    lines = ["ARRs of each wheel and their adaptive thresholds (docs/design.md §3):"]
    for d in docs:
        pad = " " * (width - _width(d["equation"]))
        lines.append(f"  {d['equation']}{pad}   [{d['unit']}] {d['title']}")
        lines.append(f"  {' ' * len(d['name'])}   {d['threshold']}")
    lines.append("")
    return lines


def _bit(v: int) -> str:
    return "-" if v < 0 else str(int(v))


def _wheel_table(fsm: FaultSignatureMatrix, wheel: str, generic: bool) -> list[str]:
    labels, cols, m = fsm.wheel_view(wheel)
    lines = []
    width = max(len(lab) for lab in labels) + 4
    lines.append("fault".ljust(width) + "  ".join(cols))
    for lab, row in zip(labels, m, strict=True):
        vehicle = lab in fsm.faults  # vehicle-level faults carry no wheel suffix
        name = lab if vehicle else (f"{lab}_<w>" if generic else f"{lab}_{wheel}")
        line = name.ljust(width) + "  ".join(_bit(v).rjust(len(c)) for v, c in zip(row, cols, strict=True))
        if vehicle:
            sig = fsm.signature(lab)
            kinds = sorted({r.split("_")[0] for r in sig})
            if not sig:
                line += "   (undetectable)"
            elif sig == {f"{k}_{w}" for k in kinds for w in WHEELS}:
                line += f"   ({', '.join(kinds)} of every wheel)"
            else:
                line += "   (" + " ".join(r for r in fsm.residuals if r in sig) + ")"
        lines.append(line)
    return lines


def _full_table(fsm: FaultSignatureMatrix) -> list[str]:
    width = max(len(f) for f in fsm.faults) + 2
    cols = [r.ljust(5) for r in fsm.residuals]
    lines = [("fault".ljust(width) + " ".join(cols)).rstrip()]
    for f, row in zip(fsm.faults, fsm.matrix, strict=True):
        lines.append((f.ljust(width) + " ".join(str(int(v)).ljust(5) for v in row)).rstrip())
    return lines


def _in_scope(fault: str, wheel: str | None) -> bool:
    fw = split_fault(fault)[1]
    return wheel is None or fw is None or fw == wheel


@click.command("fsm", short_help="Print the ARRs and the fault signature matrix.")
@click.option("--json", "as_json", is_flag=True, help="Print a stable JSON document instead of text.")
@click.option("--wheel", type=click.Choice([*WHEELS, "all"]), default=None,
              help="One wheel's faults × r1 r2 r3, or `all` for the 12-residual matrix "
                   "(default: the per-wheel structure, faults named <target>_<w>; with --available: all).")
@click.option("--available", default=None, metavar="r1_fl,...",
              help="Comma-separated residuals that are available (the others are dropped, "
                   "e.g. all r3 when a log has no speed).")
def command(as_json: bool, wheel: str | None, available: str | None) -> None:
    """Print the ARRs and the fault signature matrix derived from them (docs/design.md §4).

    First the three ARRs of a wheel and their thresholds, as the residual engine evaluates them.
    Then the matrix: rows are faults named <target>_<wheel> (L R ke Je fe K Js fs rho Fx voltage current
    motor_angle wheel_angle) plus the vehicle-level `speed` and `yaw_rate`; columns are the
    residuals r1 r2 r3 of each wheel. Then the isolability groups (faults that share a
    signature and cannot be told apart) and the undetectable faults.

    \b
    Example:
      bgfdi fsm
      bgfdi fsm --json > fsm.json
    """
    names = _parse_available(available)
    fsm = build_fsm(names)
    scope_wheel = None if wheel in (None, "all") else wheel
    if as_json:
        doc = fsm.to_json()
        doc["wheel"] = wheel or "all"
        doc["arrs"] = _arrs_doc()
        if scope_wheel is not None:
            keep = [i for i, f in enumerate(fsm.faults) if _in_scope(f, scope_wheel)]
            doc["faults"] = [doc["faults"][i] for i in keep]
            doc["matrix"] = [doc["matrix"][i] for i in keep]
            doc["isolability"] = [g for g in doc["isolability"] if _in_scope(g[0], scope_wheel)]
            doc["detectable"] = [f for f in doc["detectable"] if _in_scope(f, scope_wheel)]
            doc["undetectable"] = [f for f in doc["undetectable"] if _in_scope(f, scope_wheel)]
        click.echo(json.dumps(doc, indent=2, sort_keys=True))
        return
    generic = wheel is None and names is None
    lines = _arr_lines()
    if wheel == "all" or (wheel is None and names is not None):
        lines.append("Fault signature matrix (docs/design.md §4): 1 = the fault moves the residual")
        lines += _full_table(fsm)
        groups = fsm.isolability()
        undetectable = list(fsm.undetectable())
    else:
        w = wheel or "fl"
        head = ("per wheel <w> in fl fr rl rr" if generic else f"wheel {w}")
        lines.append(f"Fault signature matrix (docs/design.md §4), {head}: 1 = the fault moves the residual"
                     + ("" if names is None else ", - = unavailable"))
        lines += _wheel_table(fsm, w, generic)
        groups = [g for g in fsm.isolability() if _in_scope(g[0], w)]
        undetectable = [f for f in fsm.undetectable() if _in_scope(f, w)]
        if generic:
            groups = [tuple(f[: -len("_fl")] + "_<w>" if split_fault(f)[1] else f for f in g)
                      for g in groups]
            undetectable = [f[: -len("_fl")] + "_<w>" if split_fault(f)[1] else f for f in undetectable]
    lines.append("")
    lines.append("Isolability (faults sharing a signature cannot be told apart):")
    for g in groups:
        lines.append(("  isolable:     " if len(g) == 1 else "  not isolable: ") + " ".join(g))
    n_det = sum(len(g) for g in groups)
    lines.append(f"Detectable: {n_det} of {n_det + len(undetectable)} faults; "
                 f"isolable: {sum(1 for g in groups if len(g) == 1)}")
    lines.append("Undetectable: " + (" ".join(undetectable) if undetectable else "none"))
    click.echo("\n".join(lines))
